"""MCAP log of a simulated run: JSON messages that Foxglove plots and shows in 3D.

One file holds everything a command simulated (see docs/records.md for the topics):

- ``/phr/joints``, ``/phr/cylinders``, ``/phr/trunk``, ``/phr/prediction``: the twin's and the
  optimiser's states, SI units, one message per call;
- ``/tf``: every body's pose relative to its parent body (the root frame is ``world``), one
  ``foxglove.FrameTransforms`` per frame (or a ``foxglove.FrameTransform`` per body);
- ``/phr/scene``: one ``foxglove.SceneUpdate`` with the model's geoms as primitives;
- a metadata record ``phr``: parameters, command line, versions, git commit.

Time base: ``log_time`` and ``publish_time`` are *simulation* time in nanoseconds, and no
wall-clock value enters the file unless a caller passes one in the metadata, so the same
inputs give a byte-identical file.

Crash safety: chunks are small (64 KiB of messages), and every ``flush_every_s`` of
simulation time the chunk in progress is closed and the file flushed to the operating system
(simulation time, not wall time, so that chunk boundaries and therefore the bytes stay
deterministic). A killed process loses at most the last chunk or the last ``flush_every_s``;
:func:`read_mcap` reads an unfinished file up to the first damaged record.
:func:`exit_on_signal` turns SIGINT and SIGTERM into a properly finished file and exit status
130 / 143.

This module also holds what the MCAP and Rerun writers share: time conversion, writability
checks, signal handling, body poses relative to their parents, and the geoms of a model.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.metadata
import json
import math
import os
import signal
import subprocess
import threading
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from phr_sim.errors import Interrupted, RecordError
from phr_sim.outputs import check_writable

__all__ = [
    "CHUNK_SIZE",
    "FRAME_TRANSFORMS_SCHEMA",
    "FRAME_TRANSFORM_SCHEMA",
    "SCENE_UPDATE_SCHEMA",
    "Geom",
    "Interrupted",
    "McapLog",
    "TOPICS",
    "body_local_poses",
    "body_names",
    "check_increasing",
    "check_writable",
    "exit_on_signal",
    "geoms_of",
    "quat_wxyz_to_xyzw",
    "read_mcap",
    "run_log",
    "run_metadata",
    "scene_from_model",
    "time_ns",
    "transforms_from_data",
]

CHUNK_SIZE = 64 * 1024
"""Bytes of messages per MCAP chunk: what an interrupted run can lose at most."""

TOPICS = {
    "joints": "/phr/joints",
    "cylinders": "/phr/cylinders",
    "trunk": "/phr/trunk",
    "prediction": "/phr/prediction",
    "tf": "/tf",
    "scene": "/phr/scene",
}
METADATA_NAME = "phr"
#: The metadata record of the chambers above a limit (:meth:`McapLog.over_pressure`).
OVER_PRESSURE_NAME = "phr.over_pressure"
ROOT_FRAME = "world"


# --------------------------------------------------------------------------------------------
# Time
# --------------------------------------------------------------------------------------------

def time_ns(t: float) -> int:
    """Simulation time ``t`` in seconds as integer nanoseconds (rounded to the nearest ns)."""
    t = float(t)
    if not math.isfinite(t) or t < 0.0:
        raise RecordError("simulation time must be finite and non-negative", value=t, allowed="[0, inf) s")
    return int(round(t * 1e9))


def checked_time_ns(log, topic: str, t: float) -> int:
    """``t`` in ns for ``topic`` of ``log`` (an open McapLog or RerunLog), later than its last message."""
    if log.closed:
        raise RecordError(f"{log.path} is closed; cannot log {topic}")
    ns = time_ns(t)
    last = log._last_ns.get(topic)
    if last is not None and ns <= last:
        raise RecordError(f"{topic}: time must increase", value=ns / 1e9, allowed=f"> {last / 1e9} s")
    return ns


def _stamp(ns: int) -> dict:
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def check_increasing(t: Sequence[float] | np.ndarray, what: str = "time") -> None:
    """Raise :class:`RecordError` unless ``t`` (1-D) is strictly increasing.

    The error names the first offending index and its two values.
    """
    a = np.asarray(t)
    if a.ndim != 1:
        raise RecordError(f"{what} must be one-dimensional", value=a.shape)
    if a.size < 2:
        return
    bad = np.flatnonzero(~(np.diff(a) > 0))
    if bad.size:
        i = int(bad[0])
        raise RecordError(f"{what} is not strictly increasing at index {i + 1}",
                          value=(a[i].item(), a[i + 1].item()), allowed="t[i+1] > t[i]")


# --------------------------------------------------------------------------------------------
# Output paths
# --------------------------------------------------------------------------------------------

# --------------------------------------------------------------------------------------------
# Signals: finish the files, then exit 130 (SIGINT) or 143 (SIGTERM)
# --------------------------------------------------------------------------------------------

class _SignalState:
    depth = 0               # > 0 while a log is inside a write: signals are deferred
    pending: int | None = None
    closing = False         # while exit_on_signal finishes the files: further signals ignored


_sig = _SignalState()


@contextlib.contextmanager
def _critical() -> Iterator[None]:
    """Defer SIGINT/SIGTERM (as handled by :func:`exit_on_signal`) until the write is done.

    A log's writer is never left half-updated by an interrupt: the signal is raised as
    :class:`Interrupted` right after the outermost critical section ends.
    """
    _sig.depth += 1
    try:
        yield
    finally:
        _sig.depth -= 1
        if _sig.depth == 0 and _sig.pending is not None and not _sig.closing:
            signum, _sig.pending = _sig.pending, None
            raise Interrupted(signum)


def _on_signal(signum, frame):  # noqa: ARG001 - signal handler signature
    if _sig.closing:
        return
    if _sig.depth > 0:
        _sig.pending = signum
        return
    raise Interrupted(signum)


@contextlib.contextmanager
def exit_on_signal(*logs, signals: Iterable[int] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Within the block, SIGINT/SIGTERM finish ``logs`` properly and exit with 128 + signum.

    Usage (the order matters only in that both blocks close the logs; close is idempotent)::

        with McapLog(path, metadata=meta) as log, exit_on_signal(log):
            for k in range(n):
                ...
                log.joints(t, names, q, qd, tau)

    The signal is raised as :class:`Interrupted` (a ``KeyboardInterrupt``) wherever the loop
    is, except inside a log's own write, where it waits until the write is complete - so the
    caller's loop needs no flag to check, and a long computation between writes is
    interrupted too. On the way out, ``logs`` are closed (summary and index written) and
    ``SystemExit(130)`` (SIGINT) or ``SystemExit(143)`` (SIGTERM) is raised. A plain Ctrl-C
    without this block still closes the files through the ``with`` blocks, but then the
    process ends as Python's KeyboardInterrupt does.

    Handlers can only be installed in the main thread; elsewhere the block does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signals = tuple(signals)
    previous = {s: signal.signal(s, _on_signal) for s in signals}
    try:
        yield
    except Interrupted as exc:
        _sig.closing = True
        try:
            for log in logs:
                log.close()
        finally:
            _sig.closing = False
            _sig.pending = None
        raise SystemExit(exc.exit_code) from None
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


# --------------------------------------------------------------------------------------------
# Run metadata
# --------------------------------------------------------------------------------------------

_REPO_ROOT = Path(__file__).resolve().parents[2]


def jsonable(obj: Any, where: str = "metadata") -> Any:
    """``obj`` as plain JSON types; numpy arrays and scalars, dataclasses, paths, tuples allowed."""
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, np.generic):
        return jsonable(obj.item(), where)
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), where)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return jsonable(dataclasses.asdict(obj), where)
    if isinstance(obj, dict):
        return {str(k): jsonable(v, f"{where}.{k}") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise RecordError(f"{where} cannot be stored as JSON", value=type(obj).__name__,
                      allowed="dict, list, str, number, bool, None, numpy array, dataclass")


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None



def run_log(path: str | os.PathLike, *, params, argv: Sequence[str]) -> "McapLog":
    """The MCAP log of a run of the twin: the ``phr`` metadata record of :func:`run_metadata` for
    ``params`` (a :class:`phr_sim.params.Params`) and the command line ``argv`` first."""
    from phr_sim.params import as_dict

    return McapLog(path, metadata=run_metadata(params=as_dict(params), argv=argv))

def _git(*args: str, timeout: float) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(_REPO_ROOT), *args], capture_output=True, text=True,
                             timeout=timeout, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def run_metadata(*, params: dict | None, argv: Sequence[str], timeout: float = 2.0) -> dict:
    """The ``phr`` metadata of a run: parameters, command line, versions and git commit.

    ``params`` is the nested parameter dict (dataclasses and numpy values are converted);
    ``argv`` the command line as given. The package version comes from the installed
    distribution (``"unknown"`` when not installed); ``git_commit`` is the commit of the
    checkout this package runs from (``None`` when it is not a git checkout, git is missing,
    or git takes longer than ``timeout`` seconds), and ``git_dirty`` whether tracked files
    differ from it. Nothing here reads the clock.
    """
    toplevel = _git("rev-parse", "--show-toplevel", timeout=timeout)
    commit = dirty = None
    if toplevel and Path(toplevel).resolve() == _REPO_ROOT:
        commit = _git("rev-parse", "HEAD", timeout=timeout)
        if commit:
            status = _git("status", "--porcelain", "--untracked-files=no", timeout=timeout)
            dirty = None if status is None else bool(status)
    versions = {d: _version(d) for d in ("numpy", "mujoco", "mcap", "rerun-sdk")}
    return {
        "params": jsonable(params or {}, "params"),
        "argv": [str(a) for a in argv],
        "version": _version("phr-sim") or "unknown",
        "git_commit": commit or None,
        "git_dirty": dirty,
        "versions": versions,
    }


def _encode_metadata(meta: dict) -> dict[str, str]:
    """MCAP metadata is str -> str: every value is stored JSON-encoded, keys sorted."""
    meta = jsonable(meta)
    return {str(k): json.dumps(meta[k], sort_keys=True, separators=(",", ":")) for k in sorted(meta)}


def _decode_metadata(data: dict[str, str]) -> dict:
    out = {}
    for k, v in data.items():
        try:
            out[k] = json.loads(v)
        except ValueError:
            out[k] = v
    return out


# --------------------------------------------------------------------------------------------
# Quaternions (MuJoCo order w, x, y, z) and body poses
# --------------------------------------------------------------------------------------------

def quat_wxyz_to_xyzw(q) -> np.ndarray:
    """MuJoCo's scalar-first quaternion(s) ``(..., 4)`` in the scalar-last order of Foxglove/Rerun."""
    q = np.asarray(q, dtype=float)
    return q[..., [1, 2, 3, 0]]


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (np.cross is slow on small arrays)."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + _cross(av, bv)
    return np.concatenate([w, v], axis=-1)


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` by unit quaternions ``q`` (wxyz): v + w t + u x t, t = 2 u x v."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def body_local_poses(model, xpos, xquat) -> tuple[np.ndarray, np.ndarray]:
    """Each body's pose relative to its parent body, from world poses ``xpos``/``xquat``.

    ``xpos`` is ``(..., nbody, 3)``, ``xquat`` ``(..., nbody, 4)`` (w, x, y, z) as in
    ``MjData``; leading dimensions (frames) are kept. Returns ``(pos, quat_wxyz)`` such that
    ``x_child = x_parent + R(q_parent) pos`` and ``q_child = q_parent * quat``. Body 0 (world)
    gets the identity.
    """
    xpos = np.asarray(xpos, dtype=float)
    xquat = np.asarray(xquat, dtype=float)
    parent = np.asarray(model.body_parentid)
    qp_conj = _quat_conj(xquat[..., parent, :])
    pos = _quat_rotate(qp_conj, xpos - xpos[..., parent, :])
    quat = _quat_mul(qp_conj, xquat)
    return pos, quat


def body_names(model) -> list[str]:
    """Body names, ``body{i}`` for unnamed ones; body 0 is ``world``."""
    names = []
    for i in range(model.nbody):
        n = model.body(i).name
        names.append(n if n else (ROOT_FRAME if i == 0 else f"body{i}"))
    return names


def _moving_bodies(model) -> np.ndarray:
    """Bodies whose pose relative to the parent can change: they have joints or are mocap."""
    return (np.asarray(model.body_jntnum) > 0) | (np.asarray(model.body_mocapid) >= 0)


# --------------------------------------------------------------------------------------------
# Geoms of a model
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Geom:
    """One geom in its body's frame, in MuJoCo's terms (``size`` as in ``geom_size``)."""

    name: str
    body: int
    kind: str                 # plane, sphere, capsule, ellipsoid, cylinder, box, mesh
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]   # w, x, y, z
    rgba: tuple[float, float, float, float]
    vertices: np.ndarray | None = None        # mesh only: (m, 3), in the geom frame
    faces: np.ndarray | None = None           # mesh only: (f, 3) vertex indices


_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)


def geoms_of(model, groups: Iterable[int] = (0, 1, 2)) -> list[Geom]:
    """The geoms of ``model`` in the given visibility ``groups`` (MuJoCo's viewer shows 0-2).

    Colour: the geom's ``rgba``, or its material's where the geom has a material and kept the
    default rgba (MuJoCo's own rule). Height fields and SDF geoms are left out.
    """
    import mujoco

    kinds = {
        mujoco.mjtGeom.mjGEOM_PLANE: "plane", mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
        mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule", mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
        mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder", mujoco.mjtGeom.mjGEOM_BOX: "box",
        mujoco.mjtGeom.mjGEOM_MESH: "mesh",
    }
    groups = set(int(g) for g in groups)
    out = []
    for i in range(model.ngeom):
        kind = kinds.get(int(model.geom_type[i]))
        if kind is None or int(model.geom_group[i]) not in groups:
            continue
        rgba = tuple(float(x) for x in model.geom_rgba[i])
        mat = int(model.geom_matid[i])
        if mat >= 0 and np.allclose(rgba, _DEFAULT_RGBA):
            rgba = tuple(float(x) for x in model.mat_rgba[mat])
        vertices = faces = None
        if kind == "mesh":
            m = int(model.geom_dataid[i])
            va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            vertices = np.array(model.mesh_vert[va:va + vn], dtype=float)
            faces = np.array(model.mesh_face[fa:fa + fn], dtype=np.int64)
        name = model.geom(i).name or f"geom{i}"
        out.append(Geom(name=name, body=int(model.geom_bodyid[i]), kind=kind,
                        size=tuple(float(x) for x in model.geom_size[i]),
                        pos=tuple(float(x) for x in model.geom_pos[i]),
                        quat=tuple(float(x) for x in model.geom_quat[i]),
                        rgba=rgba, vertices=vertices, faces=faces))
    return out


# --------------------------------------------------------------------------------------------
# Foxglove JSON schemas (as published in foxglove/schemas, schemas/jsonschema/*.json)
# --------------------------------------------------------------------------------------------

def _time_schema(description: str) -> dict:
    return {"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
        "description": description}


def _duration_schema(description: str) -> dict:
    return {"type": "object", "title": "duration", "properties": {
        "sec": {"type": "integer"},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
        "description": description}


def _vector3_schema(description: str, what: str = "length") -> dict:
    return {"title": "foxglove.Vector3", "description": description, "type": "object",
            "properties": {a: {"type": "number", "description": f"{a} coordinate {what}"} for a in "xyz"},
            "required": ["x", "y", "z"]}


def _point3_schema() -> dict:
    return {"title": "foxglove.Point3", "description": "A point representing a position in 3D space",
            "type": "object",
            "properties": {a: {"type": "number", "description": f"{a} coordinate position"} for a in "xyz"},
            "required": ["x", "y", "z"]}


def _quaternion_schema(description: str) -> dict:
    return {"title": "foxglove.Quaternion", "description": description, "type": "object",
            "properties": {a: {"type": "number", "description": f"{a} value"} for a in "xyzw"},
            "required": ["x", "y", "z", "w"]}


def _color_schema(description: str) -> dict:
    names = {"r": "Red", "g": "Green", "b": "Blue", "a": "Alpha"}
    return {"title": "foxglove.Color", "description": description, "type": "object",
            "properties": {c: {"type": "number", "description": f"{n} value between 0 and 1"}
                           for c, n in names.items()},
            "required": ["r", "g", "b", "a"]}


def _pose_schema(description: str) -> dict:
    return {"title": "foxglove.Pose", "description": description, "type": "object", "properties": {
        "position": _vector3_schema("Point denoting position in 3D space"),
        "orientation": _quaternion_schema("Quaternion denoting orientation in 3D space")},
        "required": ["position", "orientation"]}


def _array_schema(items: dict, description: str) -> dict:
    return {"type": "array", "items": items, "description": description}


def _indices_schema() -> dict:
    return _array_schema({"type": "integer", "minimum": 0},
                         "Indices into the `points` and `colors` attribute arrays, which can be used "
                         "to avoid duplicating attribute data.\n\nIf omitted or empty, indexing will not "
                         "be used. This default behavior is equivalent to specifying [0, 1, ..., N-1] for "
                         "the indices (where N is the number of `points` provided).")


def _primitive(title: str, description: str, properties: dict) -> dict:
    return {"title": title, "description": description, "type": "object",
            "properties": properties, "required": list(properties)}


FRAME_TRANSFORM_SCHEMA: dict = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "$comment": "Generated by https://github.com/foxglove/schemas",
    "type": "object",
    "properties": {
        "timestamp": _time_schema("Timestamp of transform"),
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": _vector3_schema("Translation component of the transform"),
        "rotation": _quaternion_schema("Rotation component of the transform"),
    },
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
}

FRAME_TRANSFORMS_SCHEMA: dict = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "$comment": "Generated by https://github.com/foxglove/schemas",
    "type": "object",
    "properties": {
        "transforms": _array_schema({k: v for k, v in FRAME_TRANSFORM_SCHEMA.items() if k != "$comment"},
                                    "Array of transforms"),
    },
    "required": ["transforms"],
}

_SCENE_ENTITY_SCHEMA: dict = _primitive(
    "foxglove.SceneEntity",
    "A visual element in a 3D scene. An entity may be composed of multiple primitives which all "
    "share the same frame of reference.",
    {
        "timestamp": _time_schema("Timestamp of the entity"),
        "frame_id": {"type": "string", "description": "Frame of reference"},
        "id": {"type": "string", "description": "Identifier for the entity. A entity will replace any "
               "prior entity on the same topic with the same `id`."},
        "lifetime": _duration_schema("Length of time (relative to `timestamp`) after which the entity "
                                     "should be automatically removed. Zero value indicates the entity "
                                     "should remain visible until it is replaced or deleted."),
        "frame_locked": {"type": "boolean", "description": "Whether the entity should keep its location "
                         "in the fixed frame (false) or follow the frame specified in `frame_id` as it "
                         "moves relative to the fixed frame (true)"},
        "metadata": _array_schema(_primitive("foxglove.KeyValuePair", "A key with its associated value", {
            "key": {"type": "string", "description": "Key"},
            "value": {"type": "string", "description": "Value"}}),
            "Additional user-provided metadata associated with the entity. Keys must be unique."),
        "arrows": _array_schema(_primitive("foxglove.ArrowPrimitive", "A primitive representing an arrow", {
            "pose": _pose_schema("Position of the arrow's tail and orientation of the arrow. Identity "
                                 "orientation means the arrow points in the +x direction."),
            "shaft_length": {"type": "number", "description": "Length of the arrow shaft"},
            "shaft_diameter": {"type": "number", "description": "Diameter of the arrow shaft"},
            "head_length": {"type": "number", "description": "Length of the arrow head"},
            "head_diameter": {"type": "number", "description": "Diameter of the arrow head"},
            "color": _color_schema("Color of the arrow")}), "Arrow primitives"),
        "cubes": _array_schema(_primitive("foxglove.CubePrimitive",
                                          "A primitive representing a cube or rectangular prism", {
            "pose": _pose_schema("Position of the center of the cube and orientation of the cube"),
            "size": _vector3_schema("Size of the cube along each axis"),
            "color": _color_schema("Color of the cube")}), "Cube primitives"),
        "spheres": _array_schema(_primitive("foxglove.SpherePrimitive",
                                            "A primitive representing a sphere or ellipsoid", {
            "pose": _pose_schema("Position of the center of the sphere and orientation of the sphere"),
            "size": _vector3_schema("Size (diameter) of the sphere along each axis"),
            "color": _color_schema("Color of the sphere")}), "Sphere primitives"),
        "cylinders": _array_schema(_primitive(
            "foxglove.CylinderPrimitive", "A primitive representing a cylinder, elliptic cylinder, or "
            "truncated cone", {
                "pose": _pose_schema("Position of the center of the cylinder and orientation of the "
                                     "cylinder. The flat face(s) are perpendicular to the z-axis."),
                "size": _vector3_schema("Size of the cylinder's bounding box"),
                "bottom_scale": {"type": "number", "description": "0-1, ratio of the diameter of the "
                                 "cylinder's bottom face (min z) to the bottom of the bounding box"},
                "top_scale": {"type": "number", "description": "0-1, ratio of the diameter of the "
                              "cylinder's top face (max z) to the top of the bounding box"},
                "color": _color_schema("Color of the cylinder")}), "Cylinder primitives"),
        "lines": _array_schema(_primitive(
            "foxglove.LinePrimitive", "A primitive representing a series of points connected by lines", {
                "type": {"title": "foxglove.LineType", "description": "Drawing primitive to use for lines",
                         "oneOf": [
                             {"title": "LINE_STRIP", "const": 0,
                              "description": "Connected line segments: 0-1, 1-2, ..., (n-1)-n"},
                             {"title": "LINE_LOOP", "const": 1,
                              "description": "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0"},
                             {"title": "LINE_LIST", "const": 2,
                              "description": "Individual line segments: 0-1, 2-3, 4-5, ..."}]},
                "pose": _pose_schema("Origin of lines relative to reference frame"),
                "thickness": {"type": "number", "description": "Line thickness"},
                "scale_invariant": {"type": "boolean", "description": "Indicates whether `thickness` is a "
                                    "fixed size in screen pixels (true), or specified in world coordinates "
                                    "and scales with distance from the camera (false)"},
                "points": _array_schema(_point3_schema(), "Points along the line"),
                "color": _color_schema("Solid color to use for the whole line. Ignored if `colors` is "
                                       "non-empty."),
                "colors": _array_schema(_color_schema("A color in RGBA format"), "Per-point colors (if "
                                        "non-empty, must have the same length as `points`)."),
                "indices": _indices_schema()}), "Line primitives"),
        "triangles": _array_schema(_primitive(
            "foxglove.TriangleListPrimitive", "A primitive representing a set of triangles or a surface "
            "tiled by triangles", {
                "pose": _pose_schema("Origin of triangles relative to reference frame"),
                "points": _array_schema(_point3_schema(), "Vertices to use for triangles, interpreted as a "
                                        "list of triples (0-1-2, 3-4-5, ...)"),
                "color": _color_schema("Solid color to use for the whole shape. Ignored if `colors` is "
                                       "non-empty."),
                "colors": _array_schema(_color_schema("A color in RGBA format"), "Per-vertex colors (if "
                                        "specified, must have the same length as `points`)."),
                "indices": _indices_schema()}), "Triangle list primitives"),
        "texts": _array_schema(_primitive("foxglove.TextPrimitive", "A primitive representing a text label", {
            "pose": _pose_schema("Position of the center of the text box and orientation of the text. "
                                 "Identity orientation means the text is oriented in the xy-plane and "
                                 "flows from -x to +x."),
            "billboard": {"type": "boolean", "description": "Whether the text should respect "
                          "`pose.orientation` (false) or always face the camera (true)"},
            "font_size": {"type": "number", "description": "Font size (height of one line of text)"},
            "scale_invariant": {"type": "boolean", "description": "Indicates whether `font_size` is a fixed "
                                "size in screen pixels (true), or specified in world coordinates and "
                                "scales with distance from the camera (false)"},
            "color": _color_schema("Color of the text"),
            "text": {"type": "string", "description": "Text"}}), "Text primitives"),
        "models": _array_schema(_primitive(
            "foxglove.ModelPrimitive", "A primitive representing a 3D model file loaded from an external "
            "URL or embedded data", {
                "pose": _pose_schema("Origin of model relative to reference frame"),
                "scale": _vector3_schema("Scale factor to apply to the model along each axis"),
                "color": _color_schema("Solid color to use for the whole model if `override_color` is true."),
                "override_color": {"type": "boolean", "description": "Whether to use the color specified "
                                   "in `color` instead of any materials embedded in the original model."},
                "url": {"type": "string", "description": "URL pointing to model file. One of `url` or "
                        "`data` should be non-empty."},
                "media_type": {"type": "string", "description": "[Media type](https://developer.mozilla.org/"
                               "en-US/docs/Web/HTTP/Basics_of_HTTP/MIME_types) of embedded model (e.g. "
                               "`model/gltf-binary`). Required if `data` is provided instead of `url`. "
                               "Overrides the inferred media type if `url` is provided."},
                "data": {"type": "string", "contentEncoding": "base64", "description": "Embedded model. One "
                         "of `url` or `data` should be non-empty. If `data` is non-empty, `media_type` "
                         "must be set to indicate the type of the data."}}), "Model primitives"),
    },
)

SCENE_UPDATE_SCHEMA: dict = {
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "$comment": "Generated by https://github.com/foxglove/schemas",
    "type": "object",
    "properties": {
        "deletions": _array_schema(_primitive(
            "foxglove.SceneEntityDeletion", "Command to remove previously published entities", {
                "timestamp": _time_schema("Timestamp of the deletion. Only matching entities earlier than "
                                          "this timestamp will be deleted."),
                "type": {"title": "foxglove.SceneEntityDeletionType",
                         "description": "An enumeration indicating which entities should match a "
                                        "SceneEntityDeletion command",
                         "oneOf": [
                             {"title": "MATCHING_ID", "const": 0, "description": "Delete the existing entity "
                              "on the same topic that has the provided `id`"},
                             {"title": "ALL", "const": 1,
                              "description": "Delete all existing entities on the same topic"}]},
                "id": {"type": "string", "description": "Identifier which must match if `type` is "
                       "`MATCHING_ID`."}}), "Scene entities to delete"),
        "entities": _array_schema(_SCENE_ENTITY_SCHEMA, "Scene entities to add or replace"),
    },
    "required": ["deletions", "entities"],
}


# Our own messages. Non-finite values are written as null (JSON has no NaN) and read back as NaN.

def _named_state_schema(title: str, description: str, fields: dict[str, str]) -> dict:
    props = {"name": _array_schema({"type": "string"}, "Names, one per entry (constant over the file)")}
    for key, desc in fields.items():
        props[key] = _array_schema({"type": "number"}, desc + "; null where not finite")
    return {"title": title, "description": description, "type": "object",
            "properties": props, "required": list(props)}


JOINT_STATE_SCHEMA = _named_state_schema(
    "phr.JointState", "Joint states of the twin, ROS JointState layout, SI units",
    {"position": "Joint angle [rad]", "velocity": "Joint rate [rad/s]", "effort": "Joint torque [N m]"})

PREDICTION_SCHEMA = _named_state_schema(
    "phr.JointPrediction", "Joint states the optimiser predicted for the same times, SI units",
    {"position": "Joint angle [rad]", "velocity": "Joint rate [rad/s]"})

CYLINDER_FIELDS = ("length", "velocity", "force", "command_Pa", "pressure_Pa", "gas_kg")

CYLINDER_STATE_SCHEMA = _named_state_schema(
    "phr.CylinderState", "Pneumatic cylinders, one entry per chamber, SI units",
    {"length": "Cylinder length between pivots [m]", "velocity": "Rate of the length [m/s]",
     "force": "Force of the chamber on the rod [N]", "command_Pa": "Commanded pressure [Pa]",
     "pressure_Pa": "Chamber pressure [Pa]", "gas_kg": "Cumulative gas used [kg]"})


def _xyz_schema(description: str, keys: str = "xyz") -> dict:
    return {"type": "object", "description": description,
            "properties": {k: {"type": "number"} for k in keys}, "required": list(keys)}


TRUNK_SCHEMA = {
    "title": "phr.Trunk", "description": "Trunk (floating base) state in the world frame, SI units",
    "type": "object",
    "properties": {
        "position": _xyz_schema("Position [m]"),
        "orientation": _xyz_schema("Orientation, unit quaternion (w, x, y, z as MuJoCo)", "wxyz"),
        "linear_velocity": _xyz_schema("Linear velocity [m/s], world frame"),
        "angular_velocity": _xyz_schema("Angular velocity [rad/s], world frame"),
    },
    "required": ["position", "orientation", "linear_velocity", "angular_velocity"],
}

_SCHEMAS = {
    TOPICS["joints"]: JOINT_STATE_SCHEMA,
    TOPICS["cylinders"]: CYLINDER_STATE_SCHEMA,
    TOPICS["trunk"]: TRUNK_SCHEMA,
    TOPICS["prediction"]: PREDICTION_SCHEMA,
    TOPICS["scene"]: SCENE_UPDATE_SCHEMA,
}


# --------------------------------------------------------------------------------------------
# Messages built from a model
# --------------------------------------------------------------------------------------------

def _xyz(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat_xyzw(q_wxyz) -> dict:
    return {"x": float(q_wxyz[1]), "y": float(q_wxyz[2]), "z": float(q_wxyz[3]), "w": float(q_wxyz[0])}


def _pose(pos, quat_wxyz) -> dict:
    return {"position": _xyz(pos), "orientation": _quat_xyzw(quat_wxyz)}


def _color(rgba) -> dict:
    return {"r": float(rgba[0]), "g": float(rgba[1]), "b": float(rgba[2]), "a": float(rgba[3])}


def _empty_entity(stamp: dict, frame_id: str) -> dict:
    return {"timestamp": stamp, "frame_id": frame_id, "id": f"geoms/{frame_id}",
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True, "metadata": [],
            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
            "triangles": [], "texts": [], "models": []}


def scene_from_model(model, t: float = 0.0, groups: Iterable[int] = (0, 1, 2)) -> dict:
    """A ``foxglove.SceneUpdate`` with the geoms of ``model``: one entity per body.

    Each entity is frame-locked to its body's frame (the ``/tf`` child frame of the same name),
    its primitives posed in that frame. Boxes become cubes, spheres and ellipsoids spheres,
    cylinders cylinders, capsules a cylinder plus two end spheres (Foxglove has no capsule),
    meshes triangle lists; a finite plane becomes a thin cube, an infinite one is left to the
    3D panel's grid.
    """
    stamp = _stamp(time_ns(t))
    names = body_names(model)
    entities: dict[int, dict] = {}
    for g in geoms_of(model, groups):
        e = entities.setdefault(g.body, _empty_entity(stamp, names[g.body]))
        color = _color(g.rgba)
        pose = _pose(g.pos, g.quat)
        sx, sy, sz = g.size
        if g.kind == "box":
            e["cubes"].append({"pose": pose, "size": _xyz((2 * sx, 2 * sy, 2 * sz)), "color": color})
        elif g.kind == "plane":
            if sx > 0 and sy > 0:
                e["cubes"].append({"pose": pose, "size": _xyz((2 * sx, 2 * sy, 1e-3)), "color": color})
        elif g.kind == "sphere":
            e["spheres"].append({"pose": pose, "size": _xyz((2 * sx,) * 3), "color": color})
        elif g.kind == "ellipsoid":
            e["spheres"].append({"pose": pose, "size": _xyz((2 * sx, 2 * sy, 2 * sz)), "color": color})
        elif g.kind in ("cylinder", "capsule"):
            e["cylinders"].append({"pose": pose, "size": _xyz((2 * sx, 2 * sx, 2 * sy)),
                                   "bottom_scale": 1.0, "top_scale": 1.0, "color": color})
            if g.kind == "capsule":
                q = np.asarray(g.quat)
                axis = _quat_rotate(q, np.array([0.0, 0.0, sy]))
                for sign in (1.0, -1.0):
                    e["spheres"].append({"pose": _pose(np.asarray(g.pos) + sign * axis, g.quat),
                                         "size": _xyz((2 * sx,) * 3), "color": color})
        elif g.kind == "mesh":
            e["triangles"].append({"pose": pose, "points": [_xyz(v) for v in g.vertices],
                                   "color": color, "colors": [],
                                   "indices": [int(i) for i in g.faces.ravel()]})
    return {"deletions": [], "entities": [entities[b] for b in sorted(entities)]}


def transforms_from_data(model, data, t: float = 0.0) -> list[dict]:
    """``foxglove.FrameTransform`` messages for every body but the world, each relative to its
    parent body (``parent_frame_id`` the parent's name, ``world`` for the root)."""
    names = body_names(model)
    parent = np.asarray(model.body_parentid)
    pos, quat = body_local_poses(model, data.xpos, data.xquat)
    stamp = _stamp(time_ns(t))
    return [{"timestamp": stamp, "parent_frame_id": names[parent[b]], "child_frame_id": names[b],
             "translation": _xyz(pos[b]), "rotation": _quat_xyzw(quat[b])}
            for b in range(1, len(names))]


class _TfEncoder:
    """JSON of the FrameTransforms of one model, built from string pieces.

    The same text ``json.dumps`` gives (floats via ``repr``, as ``json`` does), about five times
    faster; a frame with a non-finite value goes through ``json.dumps`` with nulls instead.
    """

    def __init__(self, model):
        self.model = model
        names = body_names(model)
        parent = np.asarray(model.body_parentid)
        self.pairs = [(names[parent[b]], names[b]) for b in range(1, len(names))]
        self.heads = [f'"parent_frame_id":{json.dumps(p)},"child_frame_id":{json.dumps(c)},'
                      for p, c in self.pairs]

    def encode(self, xpos, xquat, ns: int) -> list[str]:
        pos, quat = body_local_poses(self.model, xpos, xquat)
        vals = np.concatenate([pos[1:], quat[1:, 1:], quat[1:, :1]], axis=1)  # x y z | qx qy qz qw
        sec, nsec = divmod(ns, 1_000_000_000)
        if not np.isfinite(vals).all():
            stamp = {"sec": sec, "nsec": nsec}
            out = []
            for (p, c), v in zip(self.pairs, vals.tolist()):
                v = [x if math.isfinite(x) else None for x in v]
                out.append(json.dumps({"timestamp": stamp, "parent_frame_id": p, "child_frame_id": c,
                                       "translation": dict(zip("xyz", v[:3])),
                                       "rotation": dict(zip("xyzw", v[3:]))}, separators=(",", ":")))
            return out
        stamp = f'{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},'
        return [f'{stamp}{head}"translation":{{"x":{v[0]!r},"y":{v[1]!r},"z":{v[2]!r}}},'
                f'"rotation":{{"x":{v[3]!r},"y":{v[4]!r},"z":{v[5]!r},"w":{v[6]!r}}}}}'
                for head, v in zip(self.heads, vals.tolist())]


# --------------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------------

def _dumps(obj) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def _floats(values, n: int, what: str) -> list[str]:
    """A float vector of length ``n`` as JSON number texts; non-finite entries become ``null``.

    ``repr`` is what ``json`` itself writes for a float (the shortest text that reads back
    exactly); joining the texts ourselves is about twice as fast as ``json.dumps``.
    """
    a = np.asarray(values, dtype=float)
    if a.shape != (n,):
        raise RecordError(f"{what} has the wrong shape", value=a.shape, allowed=f"({n},)")
    if np.isfinite(a).all():
        return list(map(repr, a.tolist()))
    return [repr(x) if math.isfinite(x) else "null" for x in a.tolist()]


def _json_array(texts: list[str]) -> str:
    return "[" + ",".join(texts) + "]"


def _json_object(keys: str, texts: list[str]) -> str:
    return "{" + ",".join(f'"{k}":{v}' for k, v in zip(keys, texts)) + "}"


class McapLog:
    """Writes one run to an MCAP file; use it as a context manager.

    ``metadata`` is stored as the ``phr`` metadata record (see :func:`run_metadata`). Every
    method takes the simulation time ``t`` in seconds first; per topic, times must be strictly
    increasing. Array arguments are 1-D, one entry per name; names must stay the same for the
    whole file. Failures (a full disk, a bad argument) raise :class:`RecordError`.

    ``flush_every_s``: simulation time after which the chunk in progress is closed and the
    file flushed, so a killed process loses at most that much (or one 64 KiB chunk).

    ``tf_batch``: ``/tf`` carries one ``foxglove.FrameTransforms`` per frame (all bodies in one
    message: about half the time of one message per body); ``False`` writes a
    ``foxglove.FrameTransform`` per body instead. Foxglove's 3D panel takes either.
    """

    def __init__(self, path: str | os.PathLike, *, metadata: dict | None = None,
                 chunk_size: int = CHUNK_SIZE, flush_every_s: float = 0.1,
                 compression: str = "zstd", tf_batch: bool = True):
        self.path = Path(path)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise RecordError("unknown MCAP compression", value=compression, allowed=sorted(comp))
        try:
            self._fh = open(self.path, "wb")
        except OSError as exc:
            raise RecordError(f"cannot write {self.path}", hint=exc.strerror or str(exc)) from None
        self.closed = False
        self._flush_every_ns = max(1, time_ns(flush_every_s))
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=comp[compression])
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = defaultdict(int)
        self._last_ns: dict[str, int] = {}
        self._names: dict[str, tuple[str, ...]] = {}
        self._names_json: dict[str, str] = {}
        self._next_flush_ns: int | None = None
        self._tf: _TfEncoder | None = None
        self._schemas = dict(_SCHEMAS)
        self._schemas[TOPICS["tf"]] = FRAME_TRANSFORMS_SCHEMA if tf_batch else FRAME_TRANSFORM_SCHEMA
        self._tf_batch = tf_batch
        self.messages = 0
        with _critical(), self._io():
            self._writer.start(profile="", library="phr-sim")
            if metadata is not None:
                self._writer.add_metadata(METADATA_NAME, _encode_metadata(metadata))

    def over_pressure(self, excursions: Sequence[dict]) -> None:
        """The chambers that went above the valve's rating or their regulator's level over the run
        (``Excursion.as_dict()`` each), as the MCAP metadata record ``phr.over_pressure``: one key per
        chamber and limit (``lf_shank_cap/regulator``), its excursion as JSON; an empty record says
        none did."""
        record = {f"{e['chamber']}/{e['limit']}": e for e in excursions}
        with _critical(), self._io():
            self._writer.add_metadata(OVER_PRESSURE_NAME, _encode_metadata(record))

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
        except OSError as exc:
            raise RecordError(f"cannot write {self.path}", hint=exc.strerror or str(exc)) from None

    def _channel(self, topic: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            schema = self._schemas[topic]
            sid = self._writer.register_schema(schema["title"], "jsonschema",
                                               json.dumps(schema, separators=(",", ":")).encode())
            cid = self._writer.register_channel(topic, "json", sid)
            self._channels[topic] = cid
        return cid

    def _check_time(self, topic: str, t: float) -> int:
        return checked_time_ns(self, topic, t)

    def _write(self, topic: str, ns: int, payloads: list[bytes]) -> None:
        with _critical(), self._io():
            cid = self._channel(topic)
            for data in payloads:
                self._writer.add_message(cid, log_time=ns, data=data, publish_time=ns,
                                         sequence=self._seq[topic])
                self._seq[topic] += 1
            self.messages += len(payloads)
            self._last_ns[topic] = ns
            if self._next_flush_ns is None:
                self._next_flush_ns = ns + self._flush_every_ns
            elif ns >= self._next_flush_ns:
                self._writer.flush()
                self._next_flush_ns = ns + self._flush_every_ns

    def _check_names(self, topic: str, names) -> str:
        """Check ``names`` against the topic's first ones; their JSON text (cached)."""
        names = tuple(str(n) for n in names)
        known = self._names.setdefault(topic, names)
        if known != names:
            raise RecordError(f"{topic}: names must stay the same for the whole file",
                              value=names, allowed=known)
        text = self._names_json.get(topic)
        if text is None:
            text = self._names_json[topic] = json.dumps(list(names))
        return text

    def _named_state(self, topic: str, t: float, names, fields: dict) -> None:
        ns = self._check_time(topic, t)
        names_json = self._check_names(topic, names)
        n = len(self._names[topic])
        parts = [f'{{"name":{names_json}']
        for key, values in fields.items():
            parts.append(f'"{key}":{_json_array(_floats(values, n, f"{topic} {key}"))}')
        self._write(topic, ns, [(",".join(parts) + "}").encode()])

    # -- topics -----------------------------------------------------------------------------
    def joints(self, t: float, names: Sequence[str], position, velocity, effort) -> None:
        """Twin joint states on ``/phr/joints``: angle [rad], rate [rad/s], torque [N m]."""
        self._named_state(TOPICS["joints"], t, names,
                          {"position": position, "velocity": velocity, "effort": effort})

    def prediction(self, t: float, names: Sequence[str], position, velocity) -> None:
        """The optimiser's predicted joint states on ``/phr/prediction``."""
        self._named_state(TOPICS["prediction"], t, names, {"position": position, "velocity": velocity})

    def cylinders(self, t: float, names: Sequence[str], length, velocity, force,
                  command_Pa, pressure_Pa, gas_kg) -> None:  # noqa: N803 - unit in the name
        """Chambers on ``/phr/cylinders``, one entry per chamber (SI; pressures in Pa)."""
        self._named_state(TOPICS["cylinders"], t, names, {
            "length": length, "velocity": velocity, "force": force,
            "command_Pa": command_Pa, "pressure_Pa": pressure_Pa, "gas_kg": gas_kg})

    def trunk(self, t: float, position, quat_wxyz, linvel, angvel) -> None:
        """Trunk pose and twist on ``/phr/trunk`` (world frame; quaternion w first)."""
        topic = TOPICS["trunk"]
        ns = self._check_time(topic, t)
        p = _json_object("xyz", _floats(position, 3, "trunk position"))
        q = _json_object("wxyz", _floats(quat_wxyz, 4, "trunk orientation"))
        v = _json_object("xyz", _floats(linvel, 3, "trunk linear velocity"))
        w = _json_object("xyz", _floats(angvel, 3, "trunk angular velocity"))
        msg = f'{{"position":{p},"orientation":{q},"linear_velocity":{v},"angular_velocity":{w}}}'
        self._write(topic, ns, [msg.encode()])

    def transforms(self, t: float, model, data) -> None:
        """Every body's pose relative to its parent on ``/tf`` (see ``tf_batch``)."""
        topic = TOPICS["tf"]
        ns = self._check_time(topic, t)
        if self._tf is None or self._tf.model is not model:
            self._tf = _TfEncoder(model)
        parts = self._tf.encode(data.xpos, data.xquat, ns)
        if self._tf_batch:
            self._write(topic, ns, [('{"transforms":[' + ",".join(parts) + "]}").encode()])
        else:
            self._write(topic, ns, [p.encode() for p in parts])

    def scene(self, model, t: float = 0.0, groups: Iterable[int] = (0, 1, 2)) -> None:
        """The model's geoms as one ``foxglove.SceneUpdate`` on ``/phr/scene``."""
        topic = TOPICS["scene"]
        ns = self._check_time(topic, t)
        self._write(topic, ns, [_dumps(scene_from_model(model, t, groups))])

    # -- end --------------------------------------------------------------------------------
    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the operating system."""
        if not self.closed:
            with _critical(), self._io():
                self._writer.flush()

    def close(self) -> None:
        """Write the summary and index and close the file; safe to call more than once."""
        if self.closed:
            return
        with _critical(), self._io():
            self.closed = True
            try:
                self._writer.finish()
            finally:
                self._fh.close()


# --------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------

def _columns(msgs: list[dict]) -> dict:
    out: dict[str, Any] = {"name": list(msgs[0]["name"])}
    for key in msgs[0]:
        if key != "name":
            out[key] = np.array([m[key] for m in msgs], dtype=float).reshape(len(msgs), -1)
    return out


def _trunk_columns(msgs: list[dict]) -> dict:
    def stack(key, order):
        rows = [[m[key][k] for k in order] for m in msgs]
        return np.array(rows, dtype=float).reshape(len(msgs), len(order))
    return {"position": stack("position", "xyz"), "orientation": stack("orientation", "wxyz"),
            "linear_velocity": stack("linear_velocity", "xyz"),
            "angular_velocity": stack("angular_velocity", "xyz")}


def _tf_columns(times: list[int], msgs: list[dict]) -> dict:
    """Group transforms by time into frames; a last frame cut short by truncation is dropped."""
    frames: list[tuple[int, list[dict]]] = []
    for ns, m in zip(times, msgs):
        if frames and frames[-1][0] == ns:
            frames[-1][1].append(m)
        else:
            frames.append((ns, [m]))
    children = [m["child_frame_id"] for m in frames[0][1]]
    parents = [m["parent_frame_id"] for m in frames[0][1]]
    if len(frames) > 1 and len(frames[-1][1]) < len(children):
        frames.pop()
    index = {c: i for i, c in enumerate(children)}
    n, b = len(frames), len(children)
    trans = np.full((n, b, 3), np.nan)
    rot = np.full((n, b, 4), np.nan)
    for k, (_, ms) in enumerate(frames):
        for m in ms:
            i = index.get(m["child_frame_id"])
            if i is None:
                continue
            tr, r = m["translation"], m["rotation"]
            trans[k, i] = (tr["x"], tr["y"], tr["z"])
            rot[k, i] = (r["x"], r["y"], r["z"], r["w"])
    t_ns = np.array([f[0] for f in frames], dtype=np.int64)
    return {"t_ns": t_ns, "t": t_ns / 1e9, "parent_frame_id": parents, "child_frame_id": children,
            "translation": trans, "rotation": rot}


def read_mcap(path: str | os.PathLike, topics: Iterable[str] | None = None) -> dict:
    """Everything in an MCAP log as arrays, also from a file whose writing was cut off.

    Returns ``{topic: {...}, "metadata": {...}, "status": {...}}``:

    - ``/phr/joints``, ``/phr/prediction``, ``/phr/cylinders``: ``t`` (n,) seconds, ``t_ns``
      (n,) int64, ``name`` (list), and each field as an (n, k) float array (null -> NaN);
    - ``/phr/trunk``: ``t``, ``t_ns``, ``position`` (n, 3), ``orientation`` (n, 4) w first,
      ``linear_velocity`` and ``angular_velocity`` (n, 3);
    - ``/tf``: ``t``, ``t_ns`` per frame, ``parent_frame_id`` and ``child_frame_id`` (lists of
      b), ``translation`` (n, b, 3), ``rotation`` (n, b, 4) **x, y, z, w** as in the file;
    - other topics (``/phr/scene``): ``t``, ``t_ns`` and the decoded ``messages``;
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
    schema_of_topic: dict[str, str] = {}
    metadata: dict[str, dict] = {}
    complete, error, count = False, None, 0
    with fh:
        schemas: dict[int, str] = {}
        channels: dict[int, Channel] = {}
        try:
            for rec in StreamReader(fh, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels[rec.channel_id]
                    if wanted is None or ch.topic in wanted:
                        raw[ch.topic].append((rec.log_time, rec.data))
                        schema_of_topic[ch.topic] = schemas.get(ch.schema_id, "")
                    count += 1
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = _decode_metadata(rec.metadata)
                elif isinstance(rec, Footer):
                    complete = True
        # A cut-off or damaged file fails in many ways (end of data, CRC, decompression,
        # struct, a message whose channel record was lost): each ends the recovery here.
        except Exception as exc:  # noqa: BLE001
            error = f"{type(exc).__name__}: {exc}"
            complete = False

    out: dict[str, Any] = {}
    for topic, items in raw.items():
        times = [ns for ns, _ in items]
        msgs = [json.loads(d) for _, d in items]
        schema = schema_of_topic[topic]
        if schema == "foxglove.FrameTransform":
            out[topic] = _tf_columns(times, msgs)
            continue
        if schema == "foxglove.FrameTransforms":
            flat = [(ns, m) for ns, batch in zip(times, msgs) for m in batch["transforms"]]
            out[topic] = _tf_columns([ns for ns, _ in flat], [m for _, m in flat])
            continue
        t_ns = np.array(times, dtype=np.int64)
        entry: dict[str, Any] = {"t_ns": t_ns, "t": t_ns / 1e9}
        if schema in ("phr.JointState", "phr.JointPrediction", "phr.CylinderState"):
            entry.update(_columns(msgs))
        elif schema == "phr.Trunk":
            entry.update(_trunk_columns(msgs))
        else:
            entry["messages"] = msgs
        out[topic] = entry
    out["metadata"] = metadata
    out["status"] = {"complete": complete, "error": error, "messages": count}
    return out
