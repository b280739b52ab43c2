"""Rerun recording (``.rrd``) of a run: the robot in 3D and the time series beside it.

Written to a file only (no viewer is spawned, nothing goes over the network); open it with
``rerun run.rrd``. Layout of the entity tree:

- ``world``: right-handed, z up (MuJoCo's world); under it the body tree, each body an entity
  below its parent body (``world/trunk/lf_thigh/lf_shank``) carrying a ``Transform3D``
  relative to the parent, and its geoms below it (``.../geoms/<geom>``, static), feet included;
- per leg (``<leg>`` = ``lf``, ``lm``, ... the names' prefix), one entity per quantity whose
  ``Scalars`` hold that leg's series side by side, named by a static ``SeriesLines``:
  ``plots/joint_rad/<leg>/twin`` and ``.../prediction`` (joint angles), ``plots/joint_rate_rad_s/<leg>``,
  ``plots/pressure_Pa/<leg>/measured`` and ``.../command``, ``plots/force_N/<leg>`` (actuator
  force of each chamber), ``plots/length_m/<leg>``, ``plots/gas_kg/<leg>`` (gas drawn, cumulative);
- ``plots/gas_kg/total``, ``plots/trunk/position_m`` (x, y, z), ``plots/trunk/speed_m_s`` (the
  trunk's speed, and its horizontal part);
- ``events/stages`` and ``events/valves``: ``TextLog`` of each stage's start and end and of
  every valve command change.

Everything runs on the ``sim_time`` timeline (a duration, nanosecond exact). Time series, events,
body transforms and the static rows (geoms, fixed bodies, series names) are buffered and sent
every ``flush_every_s`` of simulation time and on close as Arrow record batches, one for the
static rows and one per time axis (:mod:`phr_sim.records.arrow`: a chunk per entity, as
``send_columns`` makes them, without a call per entity); a default blueprint (3D view and events, a tab per leg, trunk and gas) is sent with the first
flush. Method names match :class:`phr_sim.records.McapLog`, so a caller can fan out to both.

We write our own geom logging instead of using ``rerun-loader-mjcf``: see docs/records.md.
"""

from __future__ import annotations

import contextlib
import os
from typing import Iterable, Iterator, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from phr_sim.errors import RecordError
from phr_sim.outputs import check_writable
from phr_sim.records import arrow
from phr_sim.records.common import (
    Sources,
    body_local_poses,
    body_names,
    checked_times_ns,
    critical,
    moving_bodies,
    pose_rows,
    quat_wxyz_to_xyzw,
    rows_of,
    time_ns,
    times_ns,
)
from phr_sim.records.scene import geoms_of

__all__ = ["RerunLog", "TIMELINE", "body_paths"]

TIMELINE = "sim_time"
_SCALARS = rr.Scalars.descriptor_scalars()
_TRANSLATION = rr.Transform3D.descriptor_translation()
_QUATERNION = rr.Transform3D.descriptor_quaternion()
_SOLID = rr.components.FillModeBatch(rr.components.FillMode.Solid).as_arrow_array()[0].as_py()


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


def _geom_rows(entity: str, g) -> list[tuple[str, object, list]]:
    """One geom's static rows ``(entity, descriptor, instances)``: its pose (``Transform3D``) and its
    shape, as the archetype of its kind writes them (an infinite plane has none: the 3D view's grid
    stands in for it)."""
    sx, sy, sz = g.size
    color = [int.from_bytes(_rgba8(g.rgba).tobytes(), "big")]  # Rerun's colour: 0xRRGGBBAA
    style = {"colors": color, "fill_mode": [_SOLID]}
    if g.kind == "plane" and not (sx > 0 and sy > 0):
        return []
    shapes = {
        "box": (rr.Boxes3D, {"half_sizes": [g.size], **style}),
        "plane": (rr.Boxes3D, {"half_sizes": [[sx, sy, 5e-4]], "centers": [[0, 0, -5e-4]], **style}),
        "sphere": (rr.Ellipsoids3D, {"half_sizes": [[sx, sx, sx]], **style}),
        "ellipsoid": (rr.Ellipsoids3D, {"half_sizes": [g.size], **style}),
        "cylinder": (rr.Cylinders3D, {"lengths": [2 * sy], "radii": [sx], **style}),
        # Rerun's capsule runs from its origin along +z; MuJoCo's is centred on the geom.
        "capsule": (rr.Capsules3D, {"lengths": [2 * sy], "radii": [sx], "translations": [[0, 0, -sy]], **style}),
        "mesh": (rr.Mesh3D, {"vertex_positions": g.vertices, "triangle_indices": g.faces, "albedo_factor": color}),
    }
    archetype, fields = shapes[g.kind]
    pose = [(entity, _TRANSLATION, [g.pos]), (entity, _QUATERNION, [quat_wxyz_to_xyzw(g.quat)])]
    return pose + [(entity, getattr(archetype, f"descriptor_{name}")(), values) for name, values in fields.items()]


def _group_of(name: str) -> str:
    """Plot group of a joint or chamber: its leg prefix (``lf_thigh_cap`` -> ``lf``)."""
    return name.split("_", 1)[0] if "_" in name else "other"


class _Series:
    """A buffered scalar time series: a block of rows per call, plotted as one entity per group of
    columns."""

    def __init__(self, groups: list[tuple[str, list[int]]]):
        self.groups = groups        # (entity, the columns of the row it plots)
        self.width = sum(len(c) for _, c in groups)
        self.t: list[np.ndarray] = []
        self.rows: list[np.ndarray] = []


class RerunLog:
    """Writes one run to a Rerun ``.rrd`` file; use it as a context manager.

    ``model`` (an ``mujoco.MjModel``), when given, logs the scene at once. ``recording_id``
    fixes the recording's id (default: a random one, Rerun's choice). Times ``t`` are
    simulation seconds; the per-frame topics take one time or a strictly increasing 1-D array of
    times with one row of each array per time, as :class:`phr_sim.records.McapLog` does. What is
    buffered goes to the file every ``flush_every_s`` of simulation time and on :meth:`close`
    (first what its :attr:`sources` hold); a killed process loses the rest.
    """

    def __init__(self, path: str | os.PathLike, model=None, *, application_id: str = "phr_sim",
                 recording_id: str | None = None, flush_every_s: float = 10.0, blueprint: bool = True):
        self.path = check_writable(path)
        self.closed = False
        self._flush_every_ns = max(1, time_ns(flush_every_s))
        self._next_flush_ns: int | None = None
        self._last_tick_ns: int | None = None
        self._pending = 0
        self._blueprint = blueprint
        self._blueprint_sent = False
        self._series: dict[tuple, _Series] = {}
        self._legs: list[str] = []
        self._events: dict[str, tuple[list[int], list[str]]] = {"stages": ([], []), "valves": ([], [])}
        self._tree_model = None
        self._tf_t: list[np.ndarray] = []
        self._tf_pos: list[np.ndarray] = []
        self._tf_quat: list[np.ndarray] = []
        self._last_ns: dict[str, int] = {}
        self.sources = Sources()
        self._held = 0
        self._static: list[tuple[str, object, object]] = []  # (entity, descriptor, instances)
        with critical():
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
    def _check_times(self, what: str, t) -> np.ndarray:
        ns = checked_times_ns(self, what, t)
        if ns.size:
            self._last_ns[what] = int(ns[-1])
        return ns

    def _declare(self, base: str, names: Sequence[str], suffix: str = "", per_leg: bool = True) -> _Series:
        """The series of ``names`` under ``base``: one entity per leg (``base/<leg>/suffix``), or
        one for all (``per_leg=False``: ``base/suffix``), each named by a static ``SeriesLines``."""
        names = [str(n) for n in names]
        groups: dict[str, list[int]] = {}
        for j, n in enumerate(names):
            groups.setdefault(_group_of(n) if per_leg else "", []).append(j)
        out = []
        for leg, columns in groups.items():
            if per_leg and leg not in self._legs:
                self._legs.append(leg)
            entity = "/".join(p for p in (base, _esc(leg) if leg else "", suffix) if p)
            self._static.append((entity, rr.SeriesLines.descriptor_names(), [names[j] for j in columns]))
            out.append((entity, columns))
        return _Series(out)

    def _push(self, key: tuple, make, ns: np.ndarray, values) -> None:
        """Buffer rows of the series ``key``, one per time of ``ns``; ``make()`` declares it on first use."""
        series = self._series.get(key)
        if series is None:
            series = self._series[key] = make()
        series.t.append(ns)
        series.rows.append(rows_of(values, len(ns), series.width, key[0]))

    _MAX_PENDING = 20_000  # calls: bounds the buffer whatever the time step

    @contextlib.contextmanager
    def block(self) -> Iterator[None]:
        """Within it, nothing is sent: a flush that falls due waits for its end (the calls of a
        block of frames go out together, as :meth:`phr_sim.records.McapLog.block` writes them)."""
        self._held += 1
        try:
            yield
        finally:
            self._held -= 1
            if not self._held and not self.closed:
                self._tick(np.zeros(0, dtype=np.int64))

    def _tick(self, ns: np.ndarray) -> None:
        self._pending += len(ns)
        if ns.size:
            self._last_tick_ns = int(ns[-1])
        if self._held or self._last_tick_ns is None:
            return
        last = self._last_tick_ns
        if self._next_flush_ns is None:
            self._next_flush_ns = last + self._flush_every_ns
        elif last >= self._next_flush_ns or self._pending >= self._MAX_PENDING:
            self._flush()
            self._next_flush_ns = last + self._flush_every_ns

    def _flush(self) -> None:
        """Everything buffered as record batches (:mod:`phr_sim.records.arrow`): the static rows
        in one, the time series, transforms and events in one per time axis."""
        arrow.send(self.rec, arrow.columns((entity, descriptor, [values]) for entity, descriptor, values in self._static))
        self._static = []
        blocks: dict[bytes, tuple[np.ndarray, list[tuple]]] = {}  # a time axis' rows of arrow.columns

        def add(ns: np.ndarray, entity: str, descriptor, values: np.ndarray) -> None:
            blocks.setdefault(ns.tobytes(), (ns, []))[1].append((entity, descriptor, values))

        for s in self._series.values():
            if s.t:
                ns, values = np.concatenate(s.t), np.vstack(s.rows)
                for entity, columns in s.groups:
                    add(ns, entity, _SCALARS, values[:, columns])
                s.t.clear()
                s.rows.clear()
        for kind, (t, text) in self._events.items():
            if t:
                ns, entity = np.array(t, dtype=np.int64), f"events/{kind}"
                add(ns, entity, rr.TextLog.descriptor_text(), np.array(text)[:, None])
                add(ns, entity, rr.TextLog.descriptor_level(), np.full((len(text), 1), "INFO"))
                t.clear()
                text.clear()
        if self._tf_t:
            ns = np.concatenate(self._tf_t)
            pos, quat = np.concatenate(self._tf_pos), np.concatenate(self._tf_quat)
            xyzw = quat_wxyz_to_xyzw(quat)
            for b in self._moving:
                add(ns, self._paths[b], _TRANSLATION, pos[:, b, None])
                add(ns, self._paths[b], _QUATERNION, xyzw[:, b, None])
            self._tf_t.clear()
            self._tf_pos.clear()
            self._tf_quat.clear()
        for ns, rows in blocks.values():
            arrow.send(self.rec, arrow.columns(rows), ns, TIMELINE)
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
        moving = moving_bodies(model)
        self._moving = [b for b in range(1, model.nbody) if moving[b]]
        for b in range(1, model.nbody):
            if not moving[b]:
                self._static += [(self._paths[b], _TRANSLATION, model.body_pos[None, b]),
                                 (self._paths[b], _QUATERNION, quat_wxyz_to_xyzw(model.body_quat[b])[None])]

    # -- topics -----------------------------------------------------------------------------
    def joints(self, t, names: Sequence[str], position, velocity, effort=None) -> None:
        """Twin joint angles [rad] and rates [rad/s], per leg (the effort goes to the MCAP only)."""
        with critical():
            ns = self._check_times("joints", t)
            key = tuple(names)
            self._push(("joints", key), lambda: self._declare("plots/joint_rad", names, "twin"), ns, position)
            self._push(("joint rates", key), lambda: self._declare("plots/joint_rate_rad_s", names), ns, velocity)
            self._tick(ns)

    def prediction(self, t, names: Sequence[str], position, velocity=None) -> None:
        """The optimiser's predicted joint angles [rad], plotted beside the twin's."""
        with critical():
            ns = self._check_times("prediction", t)
            self._push(("prediction", tuple(names)), lambda: self._declare("plots/joint_rad", names, "prediction"),
                       ns, position)
            self._tick(ns)

    def cylinders(self, t, names: Sequence[str], length, velocity, force,
                  command_Pa, pressure_Pa, gas_kg) -> None:  # noqa: N803
        """Per leg: chamber pressures (measured and commanded) [Pa], actuator forces [N], cylinder
        lengths [m] and gas drawn [kg]; and the gas drawn by all chambers together."""
        with critical():
            ns = self._check_times("cylinders", t)
            key = tuple(names)
            gas = rows_of(gas_kg, len(ns), len(key), "gas")
            self._push(("pressure", key), lambda: self._declare("plots/pressure_Pa", names, "measured"), ns, pressure_Pa)
            self._push(("command", key), lambda: self._declare("plots/pressure_Pa", names, "command"), ns, command_Pa)
            self._push(("force", key), lambda: self._declare("plots/force_N", names), ns, force)
            self._push(("length", key), lambda: self._declare("plots/length_m", names), ns, length)
            self._push(("gas", key), lambda: self._declare("plots/gas_kg", names), ns, gas)
            self._push(("gas total",), lambda: self._declare("plots/gas_kg", ["total"], "total", per_leg=False),
                       ns, gas.sum(axis=1, keepdims=True))
            self._tick(ns)

    def trunk(self, t, position, quat_wxyz=None, linvel=None, angvel=None) -> None:
        """Trunk position x, y, z [m] and speed [m/s] (its pose is in the body transforms)."""
        with critical():
            ns = self._check_times("trunk", t)
            v = rows_of(linvel, len(ns), 3, "trunk linear velocity")
            self._push(("trunk",), lambda: self._declare("plots/trunk/position_m", list("xyz"), per_leg=False),
                       ns, position)
            self._push(("speed",), lambda: self._declare("plots/trunk/speed_m_s", ["speed", "horizontal"], per_leg=False),
                       ns, np.column_stack([np.sqrt(np.vecdot(v, v)), np.hypot(v[:, 0], v[:, 1])]))  # vecdot: as norm of one row
            self._tick(ns)

    def transforms(self, t: float, model, data) -> None:
        """Body poses relative to their parents, for the bodies that can move, from ``data``."""
        self.body_poses(t, model, data.xpos, data.xquat)

    def body_poses(self, t, model, xpos, xquat) -> None:
        """:meth:`transforms` from world poses as ``MjData`` holds them, ``xpos`` (nbody, 3) and
        ``xquat`` (nbody, 4), or (n, nbody, 3) and (n, nbody, 4) for n times."""
        self._local_poses(t, model, xpos, xquat, world=True)

    def local_poses(self, t, model, pos, quat_wxyz) -> None:
        """:meth:`body_poses` from poses already relative to the parent bodies, as
        :func:`phr_sim.records.common.body_local_poses` returns them (a caller writing several
        logs computes them once)."""
        self._local_poses(t, model, pos, quat_wxyz, world=False)

    def _local_poses(self, t, model, pos, quat, world: bool) -> None:
        with critical():
            ns = self._check_times("transforms", t)
            self._ensure_tree(model)
            pos, quat = pose_rows(len(ns), model, pos, quat)
            if world:
                pos, quat = body_local_poses(model, pos, quat)
            self._tf_t.append(ns)
            self._tf_pos.append(pos)
            self._tf_quat.append(quat)
            self._tick(ns)

    def events(self, rows: Iterable[tuple[float, str, str, object]]) -> None:
        """Stage edges and valve commands: each row ``(t, "stage", label, edge)`` or ``(t, "valve",
        chamber, level_Pa)``, buffered as :meth:`stage` and :meth:`valve` buffer one."""
        with critical():
            if self.closed:
                raise RecordError(f"{self.path} is closed; cannot log events")
            rows = list(rows)
            unknown = [kind for _, kind, _, _ in rows if kind not in ("stage", "valve")]
            if unknown:
                raise RecordError("an event is a stage edge or a valve command", value=unknown[0], allowed="stage, valve")
            ns = times_ns([row[0] for row in rows], "events").tolist()
            rows = [(f"{kind}s", at, f"{name} {value}" if kind == "stage" else f"{name} {value / 1e6:.3f} MPa")
                    for at, (_, kind, name, value) in zip(ns, rows)]
            for kind, ns, text in rows:  # all of them or none
                times, texts = self._events[kind]
                times.append(ns)
                texts.append(text)

    def stage(self, t: float, label: str, edge: str) -> None:
        """A stage's ``start`` or ``end`` on ``events/stages`` (the timeline shows it)."""
        self.events([(t, "stage", label, edge)])

    def valve(self, t: float, chamber: str, level_Pa: float) -> None:  # noqa: N803
        """A valve's new command for ``chamber`` on ``events/valves`` (gauge, 0 = exhaust)."""
        self.events([(t, "valve", chamber, level_Pa)])

    def image(self, t: float, rgb: np.ndarray) -> None:
        """A rendered frame (``height x width x 3`` uint8) on ``camera/video`` at ``t``, JPEG-compressed
        (:class:`phr_sim.twin.render.VideoRecorder`'s ``also``: the video's frames in the recording)."""
        with critical():
            ns = int(self._check_times("camera/video", float(t))[0])
            self.rec.set_time(TIMELINE, duration=np.timedelta64(ns, "ns"))
            self.rec.log("camera/video", rr.Image(np.ascontiguousarray(rgb)).compress(jpeg_quality=80))

    def scene(self, model, t: float = 0.0, groups: Iterable[int] = (0, 1, 2)) -> None:
        """The model's geoms as static shapes under their bodies (``t`` is ignored: static)."""
        with critical():
            if self.closed:
                raise RecordError(f"{self.path} is closed; cannot log the scene")
            self._ensure_tree(model)
            names = {}
            for g in geoms_of(model, groups):
                base = f"{self._paths[g.body]}/geoms/{_esc(g.name)}"
                # Unnamed or duplicate names stay apart.
                ent = base if base not in names else f"{base}_{len(names)}"
                names[ent] = g
                self._static += _geom_rows(ent, g)

    # -- blueprint --------------------------------------------------------------------------
    def default_blueprint(self) -> rrb.Blueprint:
        """3D view above the events on the left; on the right a tab per leg (joint angles with the
        prediction, joint rates, chamber pressures, forces, lengths, gas) and one for the trunk
        and the gas drawn in all."""
        def leg_tab(leg: str) -> rrb.Vertical:
            views = [("joint angle [rad]", "joint_rad"), ("joint rate [rad/s]", "joint_rate_rad_s"),
                     ("chamber pressure [Pa]", "pressure_Pa"), ("actuator force [N]", "force_N"),
                     ("cylinder length [m]", "length_m"), ("gas drawn [kg]", "gas_kg")]
            return rrb.Vertical(*[rrb.TimeSeriesView(name=f"{leg} {title}", origin=f"/plots/{q}/{_esc(leg)}")
                                  for title, q in views], name=leg)
        trunk = rrb.Vertical(
            rrb.TimeSeriesView(name="trunk position [m]", origin="/plots/trunk/position_m"),
            rrb.TimeSeriesView(name="trunk speed [m/s]", origin="/plots/trunk/speed_m_s"),
            rrb.TimeSeriesView(name="gas drawn, all chambers [kg]", origin="/plots/gas_kg/total"),
            name="trunk and gas")
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(rrb.Spatial3DView(name="robot", origin="/world"),
                             rrb.Spatial2DView(name="video", origin="/camera/video"),
                             rrb.TextLogView(name="stages and valves", origin="/events"), row_shares=[3, 2, 1]),
                rrb.Tabs(*[leg_tab(leg) for leg in self._legs], trunk, name="plots"),
                column_shares=[3, 2],
            ),
            collapse_panels=False,
        )

    # -- end --------------------------------------------------------------------------------
    def flush(self) -> None:
        """Send what the sources and the buffers hold to the file now."""
        if not self.closed:
            self.sources.drain()
            with critical():
                self._flush()
                self.rec.flush()

    def close(self) -> None:
        """Send what the sources and the buffers hold, write the file's footer and close it;
        idempotent."""
        if self.closed:
            return
        try:
            self.sources.drain()
        finally:
            self._finish()

    def _finish(self) -> None:
        with critical():
            self.closed = True
            try:
                self._flush()
                self.rec.flush()
            finally:
                self.rec.disconnect()

