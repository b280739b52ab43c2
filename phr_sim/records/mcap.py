"""MCAP log of a simulated run, written through the Foxglove SDK in Foxglove's own schemas (and one of ours).

One file holds everything a command simulated (see docs/records.md for the topics):

- ``/phr/joints`` and ``/phr/prediction`` (``foxglove.JointStates``): the twin's joints and the
  optimiser's prediction for the same times;
- ``/phr/trunk`` (``foxglove.Odometry``): the trunk's pose in ``world`` and its twist;
- ``/phr/cylinders`` (``phr.CylinderState``, our own protobuf schema, :data:`CYLINDER_STATE_SCHEMA`):
  a packed array per field, one entry per chamber; no Foxglove schema holds pressures and gas;
- ``/tf`` (``foxglove.FrameTransforms``): every body's pose relative to its parent, per frame;
- ``/phr/scene`` (``foxglove.SceneUpdate``): the model's geoms, once;
- ``/phr/events`` (``foxglove.Log``): each stage's start and end, every change of a valve command;
- metadata records ``phr`` (parameters, command line, versions, git commit) and
  ``phr.over_pressure``.

Time base: ``log_time`` and ``publish_time`` are *simulation* time in nanoseconds, and so are the
messages' timestamps; the same inputs give a byte-identical file.

Crash safety: chunks are small (64 KiB of messages), and every ``flush_every_s`` of simulation
time the queued messages are written in time order, the chunk in progress is closed and the file
flushed to the operating system. A killed process loses at most the last chunk or the last
``flush_every_s``, and what a recorder still held (:class:`phr_sim.records.recorder.TwinRecorder`);
:func:`read_mcap` reads an unfinished file up to the first damaged record. :func:`phr_sim.records.common.exit_on_signal`
turns SIGINT and SIGTERM into a properly finished file and exit status 130 / 143.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import foxglove
import numpy as np
import orjson
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import (
    FrameTransforms,
    JointStates,
    Log,
    LogLevel,
    Odometry,
    SceneUpdate,
)
from google.protobuf import descriptor_pb2
from google.protobuf.json_format import MessageToDict
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from phr_sim.errors import RecordError
from phr_sim.records import wire
from phr_sim.records.common import (
    ROOT_FRAME,
    Sources,
    body_local_poses,
    checked_times_ns,
    critical,
    decode_metadata,
    encode_metadata,
    pose_rows,
    quat_rotate,
    quat_wxyz_to_xyzw,
    rows_of,
    run_metadata,
    time_ns,
)
from phr_sim.records.scene import TransformEncoder, scene_from_model, timestamp

__all__ = ["CHUNK_SIZE", "CYLINDER_STATE_SCHEMA", "McapLog", "SCHEMAS", "TOPICS", "read_mcap", "run_log"]

CHUNK_SIZE = 64 * 1024
"""Bytes of messages per MCAP chunk: what an interrupted run can lose at most."""

ZSTD_LEVEL = 2
"""zstd's level for the chunks: of levels 1 to 3 (3 is the SDK's default) the fastest on a walk's
64 KiB chunks (some 5 % less CPU for the whole MCAP of a 100-step walk), the file within 0.5 % of
level 3's size."""

TOPICS = {
    "joints": "/phr/joints",
    "cylinders": "/phr/cylinders",
    "trunk": "/phr/trunk",
    "prediction": "/phr/prediction",
    "tf": "/tf",
    "scene": "/phr/scene",
    "events": "/phr/events",
}
#: The schema of each topic.
SCHEMAS = {
    TOPICS["joints"]: "foxglove.JointStates",
    TOPICS["prediction"]: "foxglove.JointStates",
    TOPICS["trunk"]: "foxglove.Odometry",
    TOPICS["cylinders"]: "phr.CylinderState",
    TOPICS["tf"]: "foxglove.FrameTransforms",
    TOPICS["scene"]: "foxglove.SceneUpdate",
    TOPICS["events"]: "foxglove.Log",
}
#: The SDK's message type of each protobuf schema: its schema goes into the file.
_MESSAGES = {m.get_schema().name: m for m in (JointStates, Odometry, FrameTransforms, SceneUpdate, Log)}
METADATA_NAME = "phr"
#: The metadata record of the chambers above a limit (:meth:`McapLog.over_pressure`).
OVER_PRESSURE_NAME = "phr.over_pressure"
#: The metadata record of the valve program a replay ran (:meth:`McapLog.valve_program`).
VALVE_PROGRAM_NAME = "phr.valve_program"
TRUNK_FRAME = "trunk"

#: ``foxglove.Odometry`` on ``/phr/trunk`` (:mod:`phr_sim.records.wire`): 1 timestamp, 2 frame_id,
#: 3 body_frame_id, 4 pose (1 position x y z, 2 orientation x y z w), 5 linear_velocity and
#: 6 angular_velocity (x y z); the covariances left out (unknown), as the SDK leaves them.
_ODOMETRY = wire.RepeatedLayout(
    entries=None, heads=(wire.string(2, ROOT_FRAME) + wire.string(3, TRUNK_FRAME),), stamp=1,
    groups=(wire.Group((), message=4, groups=(wire.Group((1, 2, 3), message=1), wire.Group((1, 2, 3, 4), message=2))),
            wire.Group((1, 2, 3), message=5), wire.Group((1, 2, 3), message=6)))

CYLINDER_FIELDS = ("length", "velocity", "force", "command_Pa", "pressure_Pa", "gas_kg")


def _cylinder_state_schema() -> bytes:
    """``phr.CylinderState`` as the ``FileDescriptorSet`` that a protobuf channel's schema holds (proto3):
    field 1 ``repeated string name`` (the chambers, constant over the file), then fields 2 to 7
    ``repeated double`` (packed) in the order of :data:`CYLINDER_FIELDS`: length [m], its rate
    [m/s], force of the chamber on the rod [N], command [Pa], pressure [Pa] (both gauge),
    cumulative gas drawn [kg]."""
    file = descriptor_pb2.FileDescriptorProto(name="phr/CylinderState.proto", package="phr", syntax="proto3")
    message = file.message_type.add(name="CylinderState")
    field = descriptor_pb2.FieldDescriptorProto
    message.field.add(name="name", number=1, label=field.LABEL_REPEATED, type=field.TYPE_STRING)
    for number, key in enumerate(CYLINDER_FIELDS, start=2):
        message.field.add(name=key, number=number, label=field.LABEL_REPEATED, type=field.TYPE_DOUBLE)
    return descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString(deterministic=True)


CYLINDER_STATE_SCHEMA = _cylinder_state_schema()
"""The schema of ``/phr/cylinders`` (:func:`_cylinder_state_schema`)."""


def run_log(path: str | os.PathLike, *, params, argv: Sequence[str]) -> "McapLog":
    """The MCAP log of a run of the twin: the ``phr`` metadata record of :func:`run_metadata` for
    ``params`` (a :class:`phr_sim.params.Params`) and the command line ``argv`` first."""
    from phr_sim.params import as_dict

    return McapLog(path, metadata=run_metadata(params=as_dict(params), argv=argv))


class McapLog:
    """Writes one run to an MCAP file; use it as a context manager.

    ``metadata`` is stored as the ``phr`` metadata record (see :func:`run_metadata`). Every
    method takes the simulation time ``t`` in seconds first; the per-frame topics (joints,
    prediction, cylinders, trunk, body poses) take one time or a strictly increasing 1-D array of
    times, with one row of each array argument per time (a frame at a time, or a block of frames
    at once). Per topic, times must be strictly increasing (on ``/phr/events``, non-decreasing).
    Names must stay the same for the whole file. Failures (a full disk, a bad argument) raise
    :class:`RecordError`.

    Messages are queued and go to the file in time order (topics in :data:`TOPICS` order at one
    instant) once a message reaches ``flush_every_s`` of simulation time past the last write;
    then the chunk in progress is closed and the file flushed, so a killed process loses at most
    that much (or one 64 KiB chunk) and what a :class:`Sources` buffer held. Each log has its own
    SDK context, so two open logs never see each other's channels.
    """

    def __init__(self, path: str | os.PathLike, *, metadata: dict | None = None, chunk_size: int = CHUNK_SIZE,
                 flush_every_s: float = 0.1, compression: str = "zstd"):
        self.path = Path(path)
        comp = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}
        if compression not in comp:
            raise RecordError("unknown MCAP compression", value=compression, allowed=sorted(comp))
        self.closed = True
        self._flush_every_ns = max(1, time_ns(flush_every_s))
        self._next_flush_ns: int | None = None
        self._last_ns: dict[str, int] = {}
        self._names: dict[str, tuple[str, ...]] = {}
        self._tf: TransformEncoder | None = None
        self._pending: list[tuple[np.ndarray, int, list[bytes]]] = []  # (times, topic's place, payloads)
        self._held = 0
        self.sources = Sources()
        self.messages = 0
        record = None if metadata is None else encode_metadata(metadata)
        self._context = foxglove.Context()
        options = MCAPWriteOptions(compression=comp[compression], chunk_size=chunk_size, profile="", compression_threads=0,
                                   compression_level=ZSTD_LEVEL if compression == "zstd" else 0)
        with critical(), self._io():
            self._writer = foxglove.open_mcap(self.path, allow_overwrite=True, context=self._context, writer_options=options)
            self.closed = False
            if record is not None:
                self._writer.write_metadata(METADATA_NAME, record)
        ctx = self._context

        def channel(topic: str) -> foxglove.Channel:  # protobuf in the SDK's own schema, or in ours
            name = SCHEMAS[topic]
            data = CYLINDER_STATE_SCHEMA if topic == TOPICS["cylinders"] else _MESSAGES[name].get_schema().data
            return foxglove.Channel(topic, schema=foxglove.Schema(name=name, encoding="protobuf", data=data),
                                    message_encoding="protobuf", context=ctx)

        self._joint_layouts: dict[str, wire.RepeatedLayout] = {}
        self._cylinder_layout: wire.PackedLayout | None = None
        self._order = {topic: i for i, topic in enumerate(TOPICS.values())}
        self._channels = [channel(topic).base for topic in TOPICS.values()]

    def over_pressure(self, excursions: Sequence[dict]) -> None:
        """The chambers that went above the valve's rating or their regulator's level over the run
        (``Excursion.as_dict()`` each), as the MCAP metadata record ``phr.over_pressure``: one key per
        chamber and limit (``lf_shank_cap/regulator``), its excursion as JSON, and ``count``, how many
        there are (so that a run with none still writes the record)."""
        record = {"count": len(excursions), **{f"{e['chamber']}/{e['limit']}": e for e in excursions}}
        with critical(), self._io():
            self._writer.write_metadata(OVER_PRESSURE_NAME, encode_metadata(record))

    def valve_program(self, program: dict) -> None:
        """The valve-true program the twin replayed (``ValveProgram.as_dict()``: ``actions``, each
        ``{port, start_s, end_s, level_MPa, regulator}``, ``regulators_MPa``, ``min_dwell_s``,
        ``valves``; or a gait's, :func:`phr_sim.gait.layout.step_program`, one step's actions), as
        the MCAP metadata record ``phr.valve_program``, one key each."""
        with critical(), self._io():
            self._writer.write_metadata(VALVE_PROGRAM_NAME, encode_metadata(program))

    # -- context manager --------------------------------------------------------------------
    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- plumbing ---------------------------------------------------------------------------
    @contextlib.contextmanager
    def _io(self) -> Iterator[None]:
        try:
            yield
        except (OSError, RuntimeError) as exc:
            raise RecordError(f"cannot write {self.path}", hint=str(exc)) from None

    @contextlib.contextmanager
    def block(self) -> Iterator[None]:
        """Within it, nothing goes to the file: the calls of a block of frames (topic after topic,
        see :class:`phr_sim.records.recorder.TwinRecorder`) are written together at its end, in
        time order, and the file flushed."""
        self._held += 1
        try:
            yield
        finally:
            self._held -= 1
            if not self._held and self._pending and not self.closed:
                with critical(), self._io():
                    self._next_flush_ns = self._write_pending() + self._flush_every_ns
                    self._writer.flush()

    def _add(self, topic: str, ns: np.ndarray, payloads: list[bytes]) -> None:
        """Queue the messages ``payloads`` of ``topic`` at times ``ns``; when the first reaches the
        flush interval (outside a :meth:`block`), what was queued before goes to the file and the
        file is flushed."""
        if not len(payloads):
            return
        with critical(), self._io():
            first = int(ns[0])
            if self._next_flush_ns is None:
                self._next_flush_ns = first + self._flush_every_ns
            elif first >= self._next_flush_ns and not self._held:
                self._write_pending()
                self._writer.flush()
                self._next_flush_ns = first + self._flush_every_ns
            self._pending.append((np.asarray(ns, dtype=np.int64), self._order[topic], payloads))
            self._last_ns[topic] = int(ns[-1])

    def _write_pending(self) -> int:
        """The queued messages to the file in time order; the time of the last (ns), 0 if none."""
        pending, self._pending = self._pending, []
        if not pending:
            return 0
        ns = np.concatenate([times for times, _, _ in pending])
        order = np.concatenate([np.full(len(times), place) for times, place, _ in pending])
        payloads = list(itertools.chain.from_iterable(data for _, _, data in pending))
        index = np.lexsort((order, ns))  # stable: one topic's messages at one instant keep their order
        log = [channel.log for channel in self._channels]
        for i, at, place in zip(index.tolist(), ns[index].tolist(), order[index].tolist()):
            log[place](payloads[i], at, None)
        self.messages += len(payloads)
        return int(ns[index[-1]])

    def _check_names(self, topic: str, names) -> tuple[str, ...]:
        """``names`` as given first on ``topic``; a different list is refused."""
        names = tuple(str(n) for n in names)
        known = self._names.setdefault(topic, names)
        if known != names:
            raise RecordError(f"{topic}: names must stay the same for the whole file", value=names, allowed=known)
        return known

    def _joint_states(self, topic: str, t, names, *fields) -> None:
        ns = checked_times_ns(self, topic, t)
        names = self._check_names(topic, names)
        layout = self._joint_layouts.get(topic)
        if layout is None:
            # JointState: 1 name, 2 position, 3 velocity, 5 effort; JointStates: 1 timestamp, 2 joints.
            layout = self._joint_layouts[topic] = wire.RepeatedLayout(
                entries=2, heads=tuple(wire.string(1, n) for n in names), groups=(wire.Group((2, 3, 5)[:len(fields)]),), stamp=1)
        what = ("position", "velocity", "effort")
        values = np.stack([rows_of(v, len(ns), len(names), f"{topic} {w}") for v, w in zip(fields, what)], axis=-1)
        self._add(topic, ns, layout.encode_many(ns, values))

    # -- topics -----------------------------------------------------------------------------
    def joints(self, t, names: Sequence[str], position, velocity, effort) -> None:
        """Twin joint states on ``/phr/joints``: angle [rad], rate [rad/s], torque [N m]."""
        self._joint_states(TOPICS["joints"], t, names, position, velocity, effort)

    def prediction(self, t, names: Sequence[str], position, velocity) -> None:
        """The optimiser's predicted joint states on ``/phr/prediction`` (no effort)."""
        self._joint_states(TOPICS["prediction"], t, names, position, velocity)

    def cylinders(self, t, names: Sequence[str], length, velocity, force,
                  command_Pa, pressure_Pa, gas_kg) -> None:  # noqa: N803 - unit in the name
        """Chambers on ``/phr/cylinders``, one entry per chamber (SI; pressures in Pa): a
        ``phr.CylinderState`` (:data:`CYLINDER_STATE_SCHEMA`) per time, its names and a row of each
        field's array, every double as it is (NaN included)."""
        topic = TOPICS["cylinders"]
        ns = checked_times_ns(self, topic, t)
        names = self._check_names(topic, names)
        if self._cylinder_layout is None:
            self._cylinder_layout = wire.PackedLayout(head=b"".join(wire.string(1, n) for n in names),
                                                      numbers=tuple(range(2, 2 + len(CYLINDER_FIELDS))), count=len(names))
        values = np.stack([rows_of(v, len(ns), len(names), f"{topic} {key}")
                           for key, v in zip(CYLINDER_FIELDS, (length, velocity, force, command_Pa, pressure_Pa, gas_kg))], axis=1)
        self._add(topic, ns, self._cylinder_layout.encode_many(values))

    def trunk(self, t, position, quat_wxyz, linvel, angvel) -> None:
        """Trunk pose in ``world`` and twist on ``/phr/trunk``; ``linvel`` and ``angvel`` are given
        in the world frame and written in the trunk's, as ``foxglove.Odometry`` defines them."""
        topic = TOPICS["trunk"]
        ns = checked_times_ns(self, topic, t)
        n = len(ns)
        pos, quat = rows_of(position, n, 3, "trunk position"), rows_of(quat_wxyz, n, 4, "trunk orientation")
        lin, ang = rows_of(linvel, n, 3, "trunk linear velocity"), rows_of(angvel, n, 3, "trunk angular velocity")
        values = np.concatenate([pos, quat_wxyz_to_xyzw(quat), _into_frame(quat, lin), _into_frame(quat, ang)], axis=1)
        self._add(topic, ns, _ODOMETRY.encode_many(ns, values))

    def transforms(self, t: float, model, data) -> None:
        """Every body's pose relative to its parent on ``/tf`` (one ``foxglove.FrameTransforms``),
        from ``data``'s world poses."""
        self.body_poses(t, model, data.xpos, data.xquat)

    def body_poses(self, t, model, xpos, xquat) -> None:
        """:meth:`transforms` from world poses as ``MjData`` holds them, ``xpos`` (nbody, 3) and
        ``xquat`` (nbody, 4), or (n, nbody, 3) and (n, nbody, 4) for n times: one
        ``foxglove.FrameTransforms`` per time, the relative poses of all computed at once."""
        ns = checked_times_ns(self, TOPICS["tf"], t)
        self._tf_messages(ns, model, *body_local_poses(model, *pose_rows(len(ns), model, xpos, xquat)))

    def local_poses(self, t, model, pos, quat_wxyz) -> None:
        """:meth:`body_poses` from poses already relative to the parent bodies, as
        :func:`phr_sim.records.common.body_local_poses` returns them (a caller writing several
        logs computes them once)."""
        ns = checked_times_ns(self, TOPICS["tf"], t)
        self._tf_messages(ns, model, *pose_rows(len(ns), model, pos, quat_wxyz))

    def _tf_messages(self, ns: np.ndarray, model, pos: np.ndarray, quat: np.ndarray) -> None:
        if self._tf is None or self._tf.model is not model:
            self._tf = TransformEncoder(model)
        self._add(TOPICS["tf"], ns, self._tf.messages(ns, pos, quat))

    def scene(self, model, t: float = 0.0, groups: Iterable[int] = (0, 1, 2)) -> None:
        """The model's geoms as one ``foxglove.SceneUpdate`` on ``/phr/scene``."""
        topic = TOPICS["scene"]
        ns = checked_times_ns(self, topic, t)
        self._add(topic, ns, [scene_from_model(model, t, groups).encode()])

    def events(self, rows: Iterable[tuple[float, str, str, Any]]) -> None:
        """Stage edges and valve commands on ``/phr/events``, in the order given (times must not
        decrease): each row ``(t, "stage", label, edge)`` or ``(t, "valve", chamber, level_Pa)``,
        written as :meth:`stage` and :meth:`valve` write one; a block of events queued at once."""
        topic = TOPICS["events"]
        rows = list(rows)
        ns = checked_times_ns(self, topic, [row[0] for row in rows], strict=False)
        self._add(topic, ns, [Log(timestamp=timestamp(at), level=LogLevel.Info, name=kind,
                                  message=_event_message(kind, name, value)).encode()
                              for at, (_, kind, name, value) in zip(ns.tolist(), rows)])

    def stage(self, t: float, label: str, edge: str) -> None:
        """A stage's ``start`` or ``end`` (``edge``) at ``t`` on ``/phr/events``: message ``"<label> <edge>"``."""
        self.events([(t, "stage", label, edge)])

    def valve(self, t: float, chamber: str, level_Pa: float) -> None:  # noqa: N803 - unit in the name
        """A valve's new command for ``chamber`` at ``t`` on ``/phr/events``: ``"<chamber> <level> Pa"``
        (gauge, 0 = exhaust; the level as ``repr`` writes it, so it reads back exactly)."""
        self.events([(t, "valve", chamber, level_Pa)])

    # -- end --------------------------------------------------------------------------------
    def flush(self) -> None:
        """Write what the sources and the queue hold, close the chunk in progress and hand
        everything to the operating system."""
        if not self.closed:
            self.sources.drain()
            with critical(), self._io():
                self._write_pending()
                self._writer.flush()

    def close(self) -> None:
        """Write what the sources and the queue hold, the summary and index, and close the file;
        safe to call more than once."""
        if self.closed:
            return
        try:
            self.sources.drain()
        finally:
            with critical(), self._io():
                try:
                    self._write_pending()
                finally:
                    self.closed = True
                    self._writer.close()


def _into_frame(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (n, 3) of the world in the frames of unit quaternions ``quat`` (n, 4, w first):
    ``mju_rotVecQuat(v, mju_negQuat(quat))`` row by row, the same operations in the same order, so
    the same bits (tested), for all rows at once."""
    w, x, y, z = quat[:, 0], -quat[:, 1], -quat[:, 2], -quat[:, 3]
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    t0, t1, t2 = w * v0 + y * v2 - z * v1, w * v1 + z * v0 - x * v2, w * v2 + x * v1 - y * v0
    out = np.stack([v0 + 2 * (y * t2 - z * t1), v1 + 2 * (z * t0 - x * t2), v2 + 2 * (x * t1 - y * t0)], axis=1)
    identity = (w == 1) & (x == 0) & (y == 0) & (z == 0)  # MuJoCo's shortcut: the vector itself (+ 0: -0.0 -> 0.0)
    out[identity] = v[identity] + 0.0
    return out


def _event_message(kind: str, name: str, value) -> str:
    """The message of a ``/phr/events`` row (:meth:`McapLog.events`)."""
    if kind == "stage":
        if value not in ("start", "end"):
            raise RecordError("a stage event is its start or its end", value=value, allowed="start, end")
        return f"{name} {value}"
    if kind == "valve":
        return f"{name} {float(value)!r} Pa"
    raise RecordError("an event is a stage edge or a valve command", value=kind, allowed="stage, valve")


# --------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------

_JOINT_FIELDS = {TOPICS["joints"]: ("position", "velocity", "effort"), TOPICS["prediction"]: ("position", "velocity")}


def _joint_columns(topic: str, msgs: list) -> dict:
    out: dict[str, Any] = {"name": [j.name for j in msgs[0].joints]}
    for key in _JOINT_FIELDS[topic]:
        out[key] = np.array([[getattr(j, key) for j in m.joints] for m in msgs], dtype=float).reshape(len(msgs), -1)
    return out


def _cylinder_columns(msgs: list) -> dict:
    """The fields of ``phr.CylinderState`` messages, or of the JSON objects of the same fields that
    files written before the protobuf schema hold (``null`` where a value was not finite)."""
    def field(m, key: str):
        return m[key] if isinstance(m, dict) else getattr(m, key)
    out: dict[str, Any] = {"name": list(field(msgs[0], "name"))}
    for key in CYLINDER_FIELDS:
        out[key] = np.array([list(field(m, key)) for m in msgs], dtype=float).reshape(len(msgs), -1)  # None -> NaN
    return out


def _trunk_columns(msgs: list) -> dict:
    def xyz(v):
        return (v.x, v.y, v.z)
    pos = np.array([xyz(m.pose.position) for m in msgs], dtype=float).reshape(-1, 3)
    quat = np.array([(m.pose.orientation.w, *xyz(m.pose.orientation)) for m in msgs], dtype=float).reshape(-1, 4)
    body = np.array([(xyz(m.linear_velocity), xyz(m.angular_velocity)) for m in msgs], dtype=float).reshape(-1, 2, 3)
    world = quat_rotate(quat[:, None, :], body)
    return {"position": pos, "orientation": quat, "linear_velocity": world[:, 0], "angular_velocity": world[:, 1]}


def _tf_columns(msgs: list) -> dict:
    first = msgs[0].transforms
    children = [m.child_frame_id for m in first]
    parents = [m.parent_frame_id for m in first]
    index = {c: i for i, c in enumerate(children)}
    n, b = len(msgs), len(children)
    trans = np.full((n, b, 3), np.nan)
    rot = np.full((n, b, 4), np.nan)
    for k, m in enumerate(msgs):
        for tr in m.transforms:
            i = index.get(tr.child_frame_id)
            if i is not None:
                trans[k, i] = (tr.translation.x, tr.translation.y, tr.translation.z)
                rot[k, i] = (tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w)
    return {"parent_frame_id": parents, "child_frame_id": children, "translation": trans, "rotation": rot}


def _event_columns(msgs: list) -> dict:
    return {"name": [m.name for m in msgs], "message": [m.message for m in msgs]}


def read_mcap(path: str | os.PathLike, topics: Iterable[str] | None = None) -> dict:
    """Everything in an MCAP log as arrays, also from a file whose writing was cut off.

    Returns ``{topic: {...}, "metadata": {...}, "status": {...}}``:

    - ``/phr/joints``, ``/phr/prediction``, ``/phr/cylinders``: ``t`` (n,) seconds, ``t_ns``
      (n,) int64, ``name`` (list), and each field as an (n, k) float array (null -> NaN);
    - ``/phr/trunk``: ``t``, ``t_ns``, ``position`` (n, 3), ``orientation`` (n, 4) w first,
      ``linear_velocity`` and ``angular_velocity`` (n, 3) in the world frame (turned back from
      the trunk frame the file holds them in);
    - ``/tf``: ``t``, ``t_ns`` per frame, ``parent_frame_id`` and ``child_frame_id`` (lists of
      b), ``translation`` (n, b, 3), ``rotation`` (n, b, 4) **x, y, z, w** as in the file;
    - ``/phr/events``: ``t``, ``t_ns``, ``name`` (``stage`` or ``valve``) and ``message`` lists;
    - other topics (``/phr/scene``): ``t``, ``t_ns`` and the decoded ``messages`` as dicts
      (protobuf field names);
    - ``metadata``: ``{record name: {key: decoded JSON value}}``;
    - ``status``: ``complete`` (footer reached intact), ``error`` (why reading stopped early,
      or None), ``messages`` (count read).

    The file is read front to back without seeking, chunk CRCs checked; at the first damaged
    or missing record reading stops and what came before is returned - no exception for a
    truncated or corrupt tail. A file that cannot be opened raises :class:`RecordError`.
    """
    p = Path(path)
    wanted = None if topics is None else set(topics)
    try:
        fh = open(p, "rb")
    except OSError as exc:
        raise RecordError(f"cannot read {p}", hint=exc.strerror or str(exc)) from None
    raw: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    decoders: dict[str, Any] = {}
    metadata: dict[str, dict] = {}
    complete, error, count = False, None, 0
    factory = DecoderFactory()
    with fh:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        try:
            for rec in StreamReader(fh, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels[rec.channel_id]
                    if wanted is None or ch.topic in wanted:
                        raw[ch.topic].append((rec.log_time, rec.data))
                        if ch.topic not in decoders:
                            schema = schemas.get(ch.schema_id)
                            decoders[ch.topic] = (factory.decoder_for(ch.message_encoding, schema)
                                                  if ch.message_encoding == "protobuf" else orjson.loads)
                    count += 1
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = decode_metadata(rec.metadata)
                elif isinstance(rec, Footer):
                    complete = True
        # A cut-off or damaged file fails in many ways (end of data, CRC, decompression,
        # struct, a message whose channel record was lost): each ends the recovery here.
        except Exception as exc:  # noqa: BLE001
            error = f"{type(exc).__name__}: {exc}"
            complete = False

    out: dict[str, Any] = {}
    for topic, items in raw.items():
        t_ns = np.array([ns for ns, _ in items], dtype=np.int64)
        msgs = [decoders[topic](d) for _, d in items]
        entry: dict[str, Any] = {"t_ns": t_ns, "t": t_ns / 1e9}
        if topic == TOPICS["tf"]:
            entry.update(_tf_columns(msgs))
        elif topic in _JOINT_FIELDS:
            entry.update(_joint_columns(topic, msgs))
        elif topic == TOPICS["cylinders"]:
            entry.update(_cylinder_columns(msgs))
        elif topic == TOPICS["trunk"]:
            entry.update(_trunk_columns(msgs))
        elif topic == TOPICS["events"]:
            entry.update(_event_columns(msgs))
        else:
            entry["messages"] = [m if isinstance(m, dict) else MessageToDict(m, preserving_proto_field_name=True, always_print_fields_with_no_presence=True)
                                 for m in msgs]
        out[topic] = entry
    out["metadata"] = metadata
    out["status"] = {"complete": complete, "error": error, "messages": count}
    return out
