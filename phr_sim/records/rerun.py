"""Rerun recording (``.rrd``) of a run: the robot in 3D and the time series beside it.

Written to a file only (no viewer is spawned, nothing goes over the network); open it with
``rerun run.rrd``. Layout of the entity tree:

- ``world``: right-handed, z up (MuJoCo's world); under it the body tree, each body an entity
  below its parent body (``world/trunk/lf_thigh/lf_shank``) carrying a ``Transform3D``
  relative to the parent, and its geoms below it (``.../geoms/<geom>``, static);
- ``plots/joint_rad/<joint>/twin`` and ``.../prediction``: joint angles [rad];
- ``plots/pressure_Pa/<chamber>/measured`` and ``.../command``: chamber pressures [Pa];
- ``plots/length_m/<chamber>``: cylinder lengths [m];
- ``plots/trunk/position_m``: trunk x, y, z [m].

Everything runs on the ``sim_time`` timeline (a duration, nanosecond exact). Time series and
body transforms are buffered and sent with ``send_columns`` every ``flush_every_s`` of
simulation time (much faster than one ``log`` per value); a default blueprint (3D view, a tab
of joint plots per leg, pressures, lengths, trunk) is sent with the first flush. Method names
match :class:`phr_sim.records.McapLog`, so a caller can fan out to both.

We write our own geom logging instead of using ``rerun-loader-mjcf``: see docs/records.md.
"""

from __future__ import annotations

import os
from collections import defaultdict
from typing import Iterable, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from phr_sim.errors import RecordError
from phr_sim.records.mcap import (
    _critical,
    _moving_bodies,
    body_local_poses,
    body_names,
    check_writable,
    checked_time_ns,
    geoms_of,
    quat_wxyz_to_xyzw,
    time_ns,
)

__all__ = ["RerunLog", "TIMELINE", "body_paths"]

TIMELINE = "sim_time"


def _esc(name: str) -> str:
    return rr.escape_entity_path_part(name)


def body_paths(model, root: str = "world") -> list[str]:
    """Entity path of every body: its chain of ancestors below ``root`` (body 0 is ``root``)."""
    names = body_names(model)
    parent = np.asarray(model.body_parentid)
    paths = [root]
    for b in range(1, model.nbody):
        paths.append(f"{paths[parent[b]]}/{_esc(names[b])}")
    return paths


def _rgba8(rgba) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba, dtype=float) * 255.0), 0, 255).astype(np.uint8)


def _group_of(name: str) -> str:
    """Plot group of a joint: its leg prefix (``lf_thigh`` -> ``lf``)."""
    return name.split("_", 1)[0] if "_" in name else "joints"


class _Series:
    """Buffered scalar time series: one row of k values per call, k entities."""

    def __init__(self, entities: list[str]):
        self.entities = entities
        self.t: list[int] = []
        self.rows: list[np.ndarray] = []


class RerunLog:
    """Writes one run to a Rerun ``.rrd`` file; use it as a context manager.

    ``model`` (an ``mujoco.MjModel``), when given, logs the scene at once. ``recording_id``
    fixes the recording's id (default: a random one, Rerun's choice). Times ``t`` are
    simulation seconds. What is buffered goes to the file every ``flush_every_s`` of
    simulation time and on :meth:`close`; a killed process loses the rest.
    """

    def __init__(self, path: str | os.PathLike, model=None, *, application_id: str = "phr_sim",
                 recording_id: str | None = None, flush_every_s: float = 0.5, blueprint: bool = True):
        self.path = check_writable(path)
        self.closed = False
        self._flush_every_ns = max(1, time_ns(flush_every_s))
        self._next_flush_ns: int | None = None
        self._pending = 0
        self._blueprint = blueprint
        self._blueprint_sent = False
        self._series: dict[tuple, _Series] = {}
        self._static_series: set[str] = set()
        self._joint_names: list[str] = []
        self._tree_model = None
        self._tf_t: list[int] = []
        self._tf_pos: list[np.ndarray] = []
        self._tf_quat: list[np.ndarray] = []
        self._last_ns: dict[str, int] = {}
        with _critical():
            self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
            # No wall clock and no log counter on our static rows: the only timeline is sim_time.
            self.rec.set_log_time_enabled(False)
            self.rec.set_log_tick_enabled(False)
            try:
                self.rec.save(str(self.path))
            except Exception as exc:  # the SDK raises its own types for I/O failures
                raise RecordError(f"cannot write {self.path}", hint=str(exc)) from None
            self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if model is not None:
            self.scene(model)

    # -- context manager --------------------------------------------------------------------
    def __enter__(self) -> RerunLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- plumbing ---------------------------------------------------------------------------
    def _check_time(self, what: str, t: float) -> int:
        ns = checked_time_ns(self, what, t)
        self._last_ns[what] = ns
        return ns

    def _push(self, key: tuple, make, ns: int, values) -> None:
        """Buffer one row of series ``key``; ``make()`` gives (entities, labels) on first use."""
        s = self._series.get(key)
        if s is None:
            entities, labels = make()
            s = self._series[key] = _Series(entities)
            for ent, label in zip(entities, labels):
                if ent not in self._static_series:
                    self.rec.log(ent, rr.SeriesLines(names=[label]), static=True)
                    self._static_series.add(ent)
        row = np.asarray(values, dtype=float).reshape(-1)
        if row.shape[0] != len(s.entities):
            raise RecordError(f"{key[0]} has the wrong length", value=row.shape[0], allowed=len(s.entities))
        s.t.append(ns)
        s.rows.append(row)

    _MAX_PENDING = 20_000  # calls: bounds the buffer whatever the time step

    def _tick(self, ns: int) -> None:
        self._pending += 1
        if self._next_flush_ns is None:
            self._next_flush_ns = ns + self._flush_every_ns
        elif ns >= self._next_flush_ns or self._pending >= self._MAX_PENDING:
            self._flush()
            self._next_flush_ns = ns + self._flush_every_ns

    @staticmethod
    def _time_column(t: list[int]) -> rr.TimeColumn:
        return rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=np.int64).astype("timedelta64[ns]"))

    def _flush(self) -> None:
        for s in self._series.values():
            if not s.t:
                continue
            tc = self._time_column(s.t)
            values = np.vstack(s.rows)
            for j, ent in enumerate(s.entities):
                self.rec.send_columns(ent, indexes=[tc], columns=rr.Scalars.columns(scalars=values[:, j]))
            s.t.clear()
            s.rows.clear()
        if self._tf_t:
            model = self._tree_model
            pos, quat = body_local_poses(model, np.stack(self._tf_pos), np.stack(self._tf_quat))
            xyzw = quat_wxyz_to_xyzw(quat)
            tc = self._time_column(self._tf_t)
            for b in self._moving:
                self.rec.send_columns(self._paths[b], indexes=[tc], columns=rr.Transform3D.columns(
                    translation=pos[:, b], quaternion=xyzw[:, b]))
            self._tf_t.clear()
            self._tf_pos.clear()
            self._tf_quat.clear()
        if self._blueprint and not self._blueprint_sent:
            self.rec.send_blueprint(self.default_blueprint(), make_active=True, make_default=True)
            self._blueprint_sent = True
        self._pending = 0

    def _ensure_tree(self, model) -> None:
        """Body entity paths; the fixed bodies' transforms logged once, static."""
        if self._tree_model is model:
            return
        if self._tree_model is not None:
            raise RecordError("a RerunLog records one model", hint="open another recording for another model")
        self._tree_model = model
        self._paths = body_paths(model)
        moving = _moving_bodies(model)
        self._moving = [b for b in range(1, model.nbody) if moving[b]]
        for b in range(1, model.nbody):
            if not moving[b]:
                self.rec.log(self._paths[b], rr.Transform3D(
                    translation=model.body_pos[b], quaternion=quat_wxyz_to_xyzw(model.body_quat[b])),
                    static=True)

    def _joint_series(self, names, which: str) -> tuple[list[str], list[str]]:
        for n in names:
            if str(n) not in self._joint_names:
                self._joint_names.append(str(n))
        return ([f"plots/joint_rad/{_esc(str(n))}/{which}" for n in names], [f"{n} {which}" for n in names])

    # -- topics -----------------------------------------------------------------------------
    def joints(self, t: float, names: Sequence[str], position, velocity=None, effort=None) -> None:
        """Twin joint angles [rad] (velocity and effort are accepted and go to the MCAP only)."""
        with _critical():
            ns = self._check_time("joints", t)
            self._push(("joints", tuple(names)), lambda: self._joint_series(names, "twin"), ns, position)
            self._tick(ns)

    def prediction(self, t: float, names: Sequence[str], position, velocity=None) -> None:
        """The optimiser's predicted joint angles [rad], plotted beside the twin's."""
        with _critical():
            ns = self._check_time("prediction", t)
            self._push(("prediction", tuple(names)), lambda: self._joint_series(names, "prediction"),
                       ns, position)
            self._tick(ns)

    def cylinders(self, t: float, names: Sequence[str], length, velocity=None, force=None,
                  command_Pa=None, pressure_Pa=None, gas_kg=None) -> None:  # noqa: N803
        """Chamber pressures (measured and commanded) [Pa] and cylinder lengths [m]."""
        with _critical():
            ns = self._check_time("cylinders", t)
            key = tuple(names)
            self._push(("length", key), lambda: (
                [f"plots/length_m/{_esc(str(n))}" for n in names], [str(n) for n in names]), ns, length)
            if pressure_Pa is not None:
                self._push(("pressure", key), lambda: (
                    [f"plots/pressure_Pa/{_esc(str(n))}/measured" for n in names],
                    [f"{n} measured" for n in names]), ns, pressure_Pa)
            if command_Pa is not None:
                self._push(("command", key), lambda: (
                    [f"plots/pressure_Pa/{_esc(str(n))}/command" for n in names],
                    [f"{n} command" for n in names]), ns, command_Pa)
            self._tick(ns)

    def trunk(self, t: float, position, quat_wxyz=None, linvel=None, angvel=None) -> None:
        """Trunk position x, y, z [m] as time series (its pose is in the body transforms)."""
        with _critical():
            ns = self._check_time("trunk", t)
            self._push(("trunk",), lambda: ([f"plots/trunk/position_m/{a}" for a in "xyz"], list("xyz")),
                       ns, position)
            self._tick(ns)

    def transforms(self, t: float, model, data) -> None:
        """Body poses relative to their parents, for the bodies that can move."""
        with _critical():
            ns = self._check_time("transforms", t)
            self._ensure_tree(model)
            self._tf_t.append(ns)
            self._tf_pos.append(np.array(data.xpos, dtype=float))
            self._tf_quat.append(np.array(data.xquat, dtype=float))
            self._tick(ns)

    def scene(self, model, t: float = 0.0, groups: Iterable[int] = (0, 1, 2)) -> None:
        """The model's geoms as static shapes under their bodies (``t`` is ignored: static)."""
        with _critical():
            if self.closed:
                raise RecordError(f"{self.path} is closed; cannot log the scene")
            self._ensure_tree(model)
            names = {}
            for g in geoms_of(model, groups):
                base = f"{self._paths[g.body]}/geoms/{_esc(g.name)}"
                # Unnamed or duplicate names stay apart.
                ent = base if base not in names else f"{base}_{len(names)}"
                names[ent] = g
                self._log_geom(ent, g)

    def _log_geom(self, ent: str, g) -> None:
        color = _rgba8(g.rgba)
        sx, sy, sz = g.size
        pose = {"translation": g.pos, "quaternion": quat_wxyz_to_xyzw(g.quat)}
        solid = rr.components.FillMode.Solid
        if g.kind == "box":
            shape = rr.Boxes3D(half_sizes=[g.size], colors=[color], fill_mode=solid)
        elif g.kind == "plane":
            if not (sx > 0 and sy > 0):
                return  # infinite plane: the 3D view's grid stands in for it
            shape = rr.Boxes3D(half_sizes=[[sx, sy, 5e-4]], centers=[[0, 0, -5e-4]], colors=[color],
                               fill_mode=solid)
        elif g.kind == "sphere":
            shape = rr.Ellipsoids3D(half_sizes=[[sx, sx, sx]], colors=[color], fill_mode=solid)
        elif g.kind == "ellipsoid":
            shape = rr.Ellipsoids3D(half_sizes=[g.size], colors=[color], fill_mode=solid)
        elif g.kind == "cylinder":
            shape = rr.Cylinders3D(lengths=[2 * sy], radii=[sx], colors=[color], fill_mode=solid)
        elif g.kind == "capsule":
            # Rerun's capsule runs from its origin along +z; MuJoCo's is centred on the geom.
            shape = rr.Capsules3D(lengths=[2 * sy], radii=[sx], translations=[[0, 0, -sy]],
                                  colors=[color], fill_mode=solid)
        elif g.kind == "mesh":
            shape = rr.Mesh3D(vertex_positions=g.vertices, triangle_indices=g.faces,
                              albedo_factor=color)
        else:  # pragma: no cover - geoms_of returns only the kinds above
            return
        self.rec.log(ent, rr.Transform3D(**pose), static=True)
        self.rec.log(ent, shape, static=True)

    # -- blueprint --------------------------------------------------------------------------
    def default_blueprint(self) -> rrb.Blueprint:
        """3D view on the left; joint plots (a tab per leg), pressures, lengths on the right."""
        groups: dict[str, list[str]] = defaultdict(list)
        for n in self._joint_names:
            groups[_group_of(n)].append(n)
        joint_views = [
            rrb.TimeSeriesView(name=f"{g} joints [rad]", origin="/plots/joint_rad",
                               contents=[f"+ /plots/joint_rad/{_esc(n)}/**" for n in names])
            for g, names in groups.items()
        ] or [rrb.TimeSeriesView(name="joints [rad]", origin="/plots/joint_rad")]
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(name="robot", origin="/world"),
                rrb.Vertical(
                    rrb.Tabs(*joint_views, name="joints"),
                    rrb.Tabs(
                        rrb.TimeSeriesView(name="chamber pressure [Pa]", origin="/plots/pressure_Pa"),
                        rrb.TimeSeriesView(name="cylinder length [m]", origin="/plots/length_m"),
                        rrb.TimeSeriesView(name="trunk position [m]", origin="/plots/trunk"),
                        name="cylinders",
                    ),
                ),
                column_shares=[3, 2],
            ),
            collapse_panels=False,
        )

    # -- end --------------------------------------------------------------------------------
    def flush(self) -> None:
        """Send what is buffered to the file now."""
        if not self.closed:
            with _critical():
                self._flush()
                self.rec.flush()

    def close(self) -> None:
        """Send what is buffered, write the file's footer and close it; idempotent."""
        if self.closed:
            return
        with _critical():
            self.closed = True
            try:
                self._flush()
                self.rec.flush()
            finally:
                self.rec.disconnect()

