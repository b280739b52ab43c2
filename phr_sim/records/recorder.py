"""The bridge from a replay to its records: one call per frame fans out to MCAP and Rerun."""

from __future__ import annotations

from typing import Sequence

import numpy as np


class TwinRecorder:
    """Writes each replay frame of a :class:`phr_sim.twin.Twin` to any of ``logs``.

    ``logs`` are :class:`McapLog` / :class:`RerunLog` objects (same method names). ``effort`` of
    a joint is the constraint torque on its hinge: what the cylinder's pin and the stops apply.
    ``offset_s`` shifts the time axis, so several replays can share one log.

    Events: ``stages`` are ``(label, start_s, end_s)`` windows on the replay's own time axis
    (e.g. :func:`phr_sim.gait.layout.action_windows`); each start and end is logged at its own
    time, at the first frame that reaches it. A change of a chamber's valve command is logged at
    the first frame that sees it (frames every :data:`phr_sim.gait.layout.FRAME_S`), with the new
    level; the first frame reports every chamber whose command is not exhaust.
    """

    def __init__(self, *logs, offset_s: float = 0.0, stages: Sequence[tuple[str, float, float]] = ()):
        self.logs = [log for log in logs if log is not None]
        self.offset_s = offset_s
        edges = [(start, label, "start") for label, start, _ in stages] + [(end, label, "end") for label, _, end in stages]
        self._edges = sorted(edges, key=lambda e: (e[0], e[2] == "start"))  # an end before a start at one instant
        self._next_edge = 0
        self._commands: np.ndarray | None = None
        self._scene_done = False
        self.last_t = -np.inf

    def _events(self, t_local: float, t: float, chambers: list[str], commands: np.ndarray) -> None:
        """The stage edges up to this frame (``t_local`` on the replay's axis, rounding aside) and
        the chambers whose command differs from the last frame's, to every log."""
        while self._next_edge < len(self._edges) and self._edges[self._next_edge][0] <= t_local + 1e-12:
            at, label, edge = self._edges[self._next_edge]
            self._next_edge += 1
            for log in self.logs:
                log.stage(max(at, 0.0) + self.offset_s, label, edge)
        if self._commands is None:
            self._commands = np.zeros_like(commands)
        changed = commands != self._commands
        if changed.any():
            for j in np.flatnonzero(changed).tolist():
                for log in self.logs:
                    log.valve(t, chambers[j], float(commands[j]))
            self._commands[:] = commands

    def frame(self, t, twin, pneumatics, prediction) -> None:
        t_local, t = t, t + self.offset_s
        if t <= self.last_t:
            return
        self.last_t = t
        d = twin.data
        if not self._scene_done:
            for log in self.logs:
                log.scene(twin.model, t)
            self._scene_done = True
        names = list(twin.joints)
        pos = d.qpos[twin.hinge_qpos]
        vel = d.qvel[twin.hinge_qvel]
        effort = d.qfrc_constraint[twin.hinge_qvel]
        chambers = list(pneumatics.names)
        ext = d.qpos[pneumatics.stroke_qpos] + twin.params.cylinder.length_min_m
        rate = d.qvel[pneumatics.stroke_qvel]
        mujoco_force = d.actuator_force
        pressure = pneumatics.gauge()
        gas = pneumatics.drawn_kg()
        root = twin.root_qpos
        if root is None:
            tpos, tquat = twin.trunk_pose()
        else:  # the free joint's coordinates are the trunk's pose: no extra mj_forward per frame
            tpos, tquat = d.qpos[root:root + 3].copy(), d.qpos[root + 3:root + 7].copy()
        linvel, angvel = twin.trunk_velocity()
        predicted = [n for n in names if n in prediction]
        self._events(t_local, t, chambers, pneumatics.commands)
        for log in self.logs:
            log.joints(t, names, pos, vel, effort)
            log.cylinders(t, chambers, ext, rate, mujoco_force, pneumatics.commands, pressure, gas)
            log.trunk(t, tpos, tquat, linvel, angvel)
            if predicted:
                log.prediction(t, predicted, [prediction[n][0] for n in predicted], [prediction[n][1] for n in predicted])
            log.transforms(t, twin.model, d)
