"""The bridge from a replay to its records: each frame's state is copied into arrays, and the
records of a block of frames are computed from them at once and fanned out to MCAP and Rerun."""

from __future__ import annotations

import contextlib
import itertools
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from phr_sim.errors import RecordError
from phr_sim.records.common import body_local_poses, critical, times_ns

#: Simulation time a block of frames spans before it goes to the logs (s).
BLOCK_S = 1.0


@dataclass(frozen=True, eq=False)
class _Layout:
    """Where a replay's records sit in the state of its twin and its chambers."""

    model: object
    joints: list[str]
    chambers: list[str]
    hinge_qpos: np.ndarray
    hinge_qvel: np.ndarray
    stroke_qpos: np.ndarray
    stroke_qvel: np.ndarray
    length_min_m: float
    root_qpos: int | None
    root_qvel: int | None
    predicted: list[str]


class _Frames:
    """Rows of saved state, one per frame, side by side in one array that doubles as it fills:
    a frame is one copy, of the parts in the order of ``widths`` (key: shape of its part)."""

    def __init__(self, widths: dict[str, tuple[int, ...]], capacity: int = 128):
        self.n = 0
        self.parts, start = {}, 0
        for key, shape in widths.items():
            size = int(np.prod(shape, dtype=int))
            self.parts[key] = (start, start + size, shape)
            start += size
        self.rows = np.empty((capacity, start))

    def append(self, parts: Sequence) -> None:
        """One frame: ``parts`` (arrays or sequences of floats, of the sizes of ``widths``, in its order)."""
        if self.n == len(self.rows):
            # a new array at once: an interrupted growth leaves the old one whole
            self.rows = np.concatenate([self.rows, np.empty_like(self.rows)])
        np.concatenate(parts, out=self.rows[self.n])
        self.n += 1  # last: a frame cut off half-way is not there

    def take(self) -> dict[str, np.ndarray]:
        """The frames so far (copies), by key in their shapes, the buffer emptied."""
        rows, n = self.rows[:self.n], self.n
        self.n = 0
        return {key: rows[:, a:b].reshape(n, *shape).copy() for key, (a, b, shape) in self.parts.items()}


#: How a frame's prediction is kept: none, its values, or its time (evaluated with its block).
_NONE, _GIVEN, _LATER = 0.0, 1.0, 2.0


def _check_names(prediction, lay: _Layout) -> None:
    """A prediction must name the joints of the first frame's, in the twin's order."""
    if [n for n in lay.joints if n in prediction] != lay.predicted:
        raise RecordError("/phr/prediction: names must stay the same for the whole file",
                          value=sorted(prediction), allowed=lay.predicted)


class TwinRecorder:
    """Writes each replay frame of a :class:`phr_sim.twin.Twin` to any of ``logs``.

    ``logs`` are :class:`McapLog` / :class:`RerunLog` objects (same method names). ``effort`` of
    a joint is the constraint torque on its hinge: what the cylinder's pin and the stops apply.
    ``offset_s`` shifts the time axis, so several replays can share one log.

    A frame only copies the state it needs into arrays; every ``block_s`` of simulation time the
    frames so far are turned into records at once (joint and chamber arrays indexed, the relative
    body poses, the events) and go to the logs, a block of rows per topic. The logs empty the
    recorder before they flush or close (their ``sources``), so a file is complete when it is
    closed; a process killed without closing loses the last block as well. A frame's prediction
    that can wait (a :class:`phr_sim.twin.loop.Prediction` whose predictor has ``many``, as the
    gait's has) is not read: its time is kept and the block's predictions are evaluated at once
    (the same values to round-off, some 1e-15 rad).

    Events: ``stages`` are ``(label, start_s, end_s)`` windows on the replay's own time axis
    (e.g. :func:`phr_sim.gait.layout.action_windows`); each start and end is logged at its own
    time, once a frame reaches it. A change of a chamber's valve command is logged at the first
    frame that sees it (frames every :data:`phr_sim.gait.layout.FRAME_S`), with the new level; the
    first frame reports every chamber whose command is not exhaust.
    """

    def __init__(self, *logs, offset_s: float = 0.0, stages: Sequence[tuple[str, float, float]] = (),
                 block_s: float = BLOCK_S):
        self.logs = [log for log in logs if log is not None]
        self.offset_s = offset_s
        self.block_s = block_s
        edges = [(start, label, "start") for label, start, _ in stages] + [(end, label, "end") for label, _, end in stages]
        self._edges = sorted(edges, key=lambda e: (e[0], e[2] == "start"))  # an end before a start at one instant
        self._next_edge = 0
        self._commands: np.ndarray | None = None
        self._scene_t: float | None = None
        self._layout: _Layout | None = None
        self._frames: _Frames | None = None
        self._block_end = -np.inf
        self.last_t = -np.inf
        for log in self.logs:
            log.sources.attach(self)

    def _start(self, t: float, twin, pneumatics, prediction) -> None:
        """The layout of the state and the arrays that keep it, on the first frame."""
        model = twin.model
        joints = list(twin.joints)
        self._layout = _Layout(
            model=model, joints=joints, chambers=list(pneumatics.names),
            hinge_qpos=twin.hinge_qpos, hinge_qvel=twin.hinge_qvel,
            stroke_qpos=pneumatics.stroke_qpos, stroke_qvel=pneumatics.stroke_qvel,
            length_min_m=twin.params.cylinder.length_min_m, root_qpos=twin.root_qpos, root_qvel=twin.root_qvel,
            predicted=[n for n in joints if n in prediction])
        m = len(self._layout.chambers)
        widths = {"t": (), "t_local": (), "predicted": (), "qpos": (model.nq,), "qvel": (model.nv,), "qfrc": (model.nv,),
                  "force": (model.nu,), "pressure": (m,), "gas": (m,), "command": (m,),
                  "xpos": (model.nbody, 3), "xquat": (model.nbody, 4), "prediction": (len(self._layout.predicted), 2)}
        if twin.root_qpos is None:
            widths["trunk"] = (13,)
        self._frames = _Frames(widths)
        self._prediction_keys = set(prediction)
        self._many = None
        self._scene_t = t

    def frame(self, t, twin, pneumatics, prediction) -> None:
        """Keep frame ``t`` (the replay's time; ``offset_s`` is added) of ``twin`` and its chambers,
        and ``prediction`` (joint: (angle, rate)); a frame at or before the last is ignored."""
        t_local, t = t, t + self.offset_s
        if t <= self.last_t:
            return
        self.last_t = t
        if self._layout is None:
            self._start(t, twin, pneumatics, prediction)
        lay, d = self._layout, twin.data
        many = getattr(prediction, "many", None)
        if many is not None:  # evaluated with the block, at once (_LATER)
            if self._many is not None and many != self._many:
                self.flush()  # a block's predictions come from one predictor
            self._many = many
            predicted, values = _LATER, np.zeros(2 * len(lay.predicted))
        elif prediction:
            if prediction.keys() != self._prediction_keys:  # the same names as the last frame's pass
                _check_names(prediction, lay)
                self._prediction_keys = set(prediction)
            predicted, values = _GIVEN, [v for n in lay.predicted for v in prediction[n]]
        else:
            predicted, values = _NONE, np.zeros(2 * len(lay.predicted))
        parts = [(t, t_local, predicted), d.qpos, d.qvel, d.qfrc_constraint, d.actuator_force,
                 pneumatics.gauge(), pneumatics.drawn_kg(), pneumatics.commands, d.xpos.reshape(-1), d.xquat.reshape(-1),
                 values]
        if lay.root_qpos is None:  # a fixed rig: the trunk's pose from the model
            parts += [*twin.trunk_pose(), *twin.trunk_velocity()]
        self._frames.append(parts)
        if t >= self._block_end:
            if np.isfinite(self._block_end):
                self.flush()
            self._block_end = t + self.block_s

    def flush(self) -> None:
        """Turn the frames so far into records and write them to every log, one block each."""
        if self._frames is None or not self._frames.n:
            return
        with critical(), contextlib.ExitStack() as blocks:
            for log in self.logs:
                blocks.enter_context(log.block())
            self._write(self._frames.take())

    def _write(self, f: dict[str, np.ndarray]) -> None:
        lay = self._layout
        t = f["t"]
        if self._scene_t is not None:
            for log in self.logs:
                log.scene(lay.model, self._scene_t)
            self._scene_t = None
        self._events(f["t_local"][-1], t, lay.chambers, f["command"])
        qpos, qvel = f["qpos"], f["qvel"]
        if lay.root_qpos is None:
            trunk = f["trunk"]
            tpos, tquat, linvel, angvel = trunk[:, :3], trunk[:, 3:7], trunk[:, 7:10], trunk[:, 10:]
        else:  # the free joint's coordinates are the trunk's pose and twist
            r, v = lay.root_qpos, lay.root_qvel
            tpos, tquat, linvel, angvel = qpos[:, r:r + 3], qpos[:, r + 3:r + 7], qvel[:, v:v + 3], qvel[:, v + 3:v + 6]
        ext = qpos[:, lay.stroke_qpos] + lay.length_min_m
        later = f["predicted"] == _LATER
        if later.any():
            prediction = self._many(f["t_local"][later])
            _check_names(prediction, lay)
            f["prediction"][later] = np.stack([prediction[n] for n in lay.predicted], axis=1)
        predicted = f["predicted"] != _NONE
        local_pos, local_quat = body_local_poses(lay.model, f["xpos"], f["xquat"])  # once for every log
        for log in self.logs:
            log.joints(t, lay.joints, qpos[:, lay.hinge_qpos], qvel[:, lay.hinge_qvel], f["qfrc"][:, lay.hinge_qvel])
            log.cylinders(t, lay.chambers, ext, qvel[:, lay.stroke_qvel], f["force"], f["command"], f["pressure"], f["gas"])
            log.trunk(t, tpos, tquat, linvel, angvel)
            if predicted.any():
                log.prediction(t[predicted], lay.predicted, f["prediction"][predicted, :, 0], f["prediction"][predicted, :, 1])
            log.local_poses(t, lay.model, local_pos, local_quat)

    def _events(self, t_local: float, t: np.ndarray, chambers: list[str], commands: np.ndarray) -> None:
        """The stage edges up to the block's last frame (``t_local`` on the replay's axis, rounding
        aside) and, frame by frame, the chambers whose command differs from the frame before, to
        every log in time order (a stage edge before a valve at one instant)."""
        stages = []
        while self._next_edge < len(self._edges) and self._edges[self._next_edge][0] <= t_local + 1e-12:
            at, label, edge = self._edges[self._next_edge]
            self._next_edge += 1
            stages.append((max(at, 0.0) + self.offset_s, "stage", label, edge))
        before = np.zeros_like(commands[0]) if self._commands is None else self._commands
        changed = np.diff(commands, axis=0, prepend=before[None]) != 0
        rows, columns = np.nonzero(changed)  # in time order, and by chamber at one time
        valves = list(zip(t[rows].tolist(), itertools.repeat("valve"), [chambers[j] for j in columns.tolist()],
                          commands[rows, columns].tolist()))
        self._commands = commands[-1].copy()
        if not stages and not valves:
            return
        # Both lists are in time order: a stable sort by (time in ns, valve after stage) merges them.
        key = 2 * np.concatenate([times_ns([e[0] for e in stages]), times_ns(t[rows])]) + (np.arange(len(stages) + len(valves)) >= len(stages))
        events = stages + valves
        events = [events[i] for i in np.argsort(key, kind="stable").tolist()]
        for log in self.logs:
            log.events(events)
