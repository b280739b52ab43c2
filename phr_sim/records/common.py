"""What the MCAP and Rerun writers share: simulation time, signal handling, run metadata and
body poses relative to their parents.

Time base: both files stamp messages with *simulation* time in integer nanoseconds, and no
wall-clock value enters a file unless a caller passes one in the metadata, except the Rerun
recording's start time, which the SDK writes among the recording's properties
(``RecordingInfo.start_time``, the time the viewer shows the recording under).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.metadata
import json
import math
import os
import re
import signal
import subprocess
import threading
from email.parser import HeaderParser
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from phr_sim.errors import Interrupted, RecordError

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


def times_ns(t, what: str = "time") -> np.ndarray:
    """Simulation times ``t`` (a number or a 1-D sequence, seconds) as int64 ns, shape (n,), each
    rounded as :func:`time_ns` rounds one (to the nearest ns, ties to even)."""
    a = np.asarray(t, dtype=float)
    if a.ndim > 1:
        raise RecordError(f"{what}: times must be a number or one-dimensional", value=a.shape)
    a = a.reshape(-1)
    bad = ~(np.isfinite(a) & (a >= 0.0))
    if bad.any():
        raise RecordError("simulation time must be finite and non-negative", value=float(a[bad][0]), allowed="[0, inf) s")
    return np.rint(a * 1e9).astype(np.int64)


def checked_times_ns(log, topic: str, t, *, strict: bool = True) -> np.ndarray:
    """``t`` for ``topic`` of ``log`` (an open McapLog or RerunLog) as int64 ns, shape (n,): a time
    (n = 1) or a strictly increasing 1-D array of times, each later than the topic's last message
    (:func:`times_ns`); ``strict=False``: not decreasing, none earlier than the last message
    (events, several at one instant)."""
    if log.closed:
        raise RecordError(f"{log.path} is closed; cannot log {topic}")
    ns = times_ns(t, topic)
    last = log._last_ns.get(topic)
    steps = np.diff(ns, prepend=ns[:1] - (1 if strict else 0) if last is None else np.int64(last))
    bad = steps <= 0 if strict else steps < 0
    if ns.size and bad.any():
        i = int(np.flatnonzero(bad)[0])
        before = last if i == 0 else int(ns[i - 1])
        raise RecordError(f"{topic}: time must {'increase' if strict else 'not decrease'}", value=int(ns[i]) / 1e9,
                          allowed=f"{'>' if strict else '>='} {before / 1e9} s")
    return ns


def rows_of(values, n: int, width: int, what: str) -> np.ndarray:
    """A copy of ``values`` as an (n, width) float array: one row per time (a caller may change
    its own array afterwards). With one time (``n`` = 1) a 1-D row of ``width`` is accepted as well."""
    a = np.array(values, dtype=float)
    if a.ndim == 1 and n == 1:
        a = a[None, :]
    if a.shape != (n, width):
        raise RecordError(f"{what} has the wrong shape", value=a.shape, allowed=f"({width},) per time")
    return a


class Sources:
    """The buffers that feed a log (a :class:`phr_sim.records.recorder.TwinRecorder` keeps its
    frames until a block is full): each is emptied into the log before the log flushes or closes,
    and a new one only after the ones before it, so that their times stay in order."""

    def __init__(self) -> None:
        self._sources: list = []

    def attach(self, source) -> None:
        """``source.flush()`` writes what ``source`` holds; it is called from :meth:`drain`."""
        self.drain()
        self._sources.append(source)

    def drain(self) -> None:
        for source in self._sources:
            source.flush()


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
# Signals: finish the files, then exit 130 (SIGINT) or 143 (SIGTERM)
# --------------------------------------------------------------------------------------------

class _SignalState:
    depth = 0               # > 0 while a log is inside a write: signals are deferred
    pending: int | None = None
    closing = False         # while exit_on_signal finishes the files: further signals ignored


_sig = _SignalState()


@contextlib.contextmanager
def critical() -> Iterator[None]:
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
    """The installed version of distribution ``dist`` (None if it is not installed): the ``Version``
    field of its core metadata, the fields before the first blank line parsed by the standard
    library's header parser (``importlib.metadata.version`` parses the whole file, mujoco's some
    230 kB of description included)."""
    try:
        d = importlib.metadata.distribution(dist)
    except importlib.metadata.PackageNotFoundError:
        return None
    text = d.read_text("METADATA") or d.read_text("PKG-INFO") or ""
    return HeaderParser().parsestr(re.split(r"\r?\n\r?\n", text, maxsplit=1)[0], headersonly=True)["Version"]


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
    toplevel, _, head = (_git("rev-parse", "--show-toplevel", "HEAD", timeout=timeout) or "").partition("\n")
    commit = dirty = None
    if head and Path(toplevel).resolve() == _REPO_ROOT:
        commit = head
        status = _git("status", "--porcelain", "--untracked-files=no", timeout=timeout)
        dirty = None if status is None else bool(status)
    versions = {d: _version(d) for d in ("numpy", "mujoco", "mcap", "foxglove-sdk", "rerun-sdk")}
    return {
        "params": jsonable(params or {}, "params"),
        "argv": [str(a) for a in argv],
        "version": _version("phr-sim") or "unknown",
        "git_commit": commit or None,
        "git_dirty": dirty,
        "versions": versions,
    }


def encode_metadata(meta: dict) -> dict[str, str]:
    """MCAP metadata is str -> str: every value is stored JSON-encoded, keys sorted."""
    meta = jsonable(meta)
    return {str(k): json.dumps(meta[k], sort_keys=True, separators=(",", ":")) for k in sorted(meta)}


def decode_metadata(data: dict[str, str]) -> dict:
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


def _planes(a: np.ndarray) -> tuple[np.ndarray, ...]:
    """The components of ``a`` over its last axis, each an array of the leading shape (views):
    the quaternion arithmetic below runs on these planes, without stacking what it builds."""
    return tuple(np.moveaxis(np.asarray(a, dtype=float), -1, 0))


def _cross(a: tuple, b: tuple) -> tuple:
    """Cross product of two vectors given as planes (np.cross is slow on small arrays)."""
    ax, ay, az = a
    bx, by, bz = b
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


def _rotated(q: tuple, v: tuple) -> tuple:
    """``v`` rotated by the unit quaternions ``q`` (planes, wxyz): v + w t + u x t, t = 2 u x v."""
    w, u = q[0], q[1:]
    t = tuple(2.0 * c for c in _cross(u, v))
    return tuple(vi + w * ti + ci for vi, ti, ci in zip(v, t, _cross(u, t)))


def _product(a: tuple, b: tuple) -> tuple:
    """The quaternion product ``a * b`` (planes, wxyz)."""
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    w = aw * bw - ((av[0] * bv[0] + av[1] * bv[1]) + av[2] * bv[2])
    return (w, *(aw * bi + bw * ai + ci for ai, bi, ci in zip(av, bv, _cross(av, bv))))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` by unit quaternions ``q`` (wxyz): v + w t + u x t, t = 2 u x v."""
    return np.stack(_rotated(_planes(q), _planes(v)), axis=-1)


def body_local_poses(model, xpos, xquat) -> tuple[np.ndarray, np.ndarray]:
    """Each body's pose relative to its parent body, from world poses ``xpos``/``xquat``.

    ``xpos`` is ``(..., nbody, 3)``, ``xquat`` ``(..., nbody, 4)`` (w, x, y, z) as in
    ``MjData``; leading dimensions (frames) are kept. Returns ``(pos, quat_wxyz)`` such that
    ``x_child = x_parent + R(q_parent) pos`` and ``q_child = q_parent * quat``. Body 0 (world)
    gets the identity. Computed on the components' planes (:func:`_planes`), the same operations
    in the same order as on the stacked arrays, so the same bits, in half the time (0.23 ms for
    100 frames of the hexapod's 38 bodies instead of 0.45).
    """
    parent = np.asarray(model.body_parentid)
    q = _planes(xquat)
    q_parent = (q[0][..., parent], *(c[..., parent] * -1.0 for c in q[1:]))  # conjugates
    v = tuple(c - c[..., parent] for c in _planes(xpos))
    return np.stack(_rotated(q_parent, v), axis=-1), np.stack(_product(q_parent, q), axis=-1)


def pose_rows(n: int, model, pos, quat) -> tuple[np.ndarray, np.ndarray]:
    """Copies of the body poses of ``n`` frames, positions ``(n, nbody, 3)`` and quaternions
    ``(n, nbody, 4)`` (a single frame may come as ``(nbody, 3)`` and ``(nbody, 4)``)."""
    nbody = model.nbody
    pos = rows_of(np.reshape(pos, (n, -1)), n, 3 * nbody, "body positions").reshape(n, nbody, 3)
    quat = rows_of(np.reshape(quat, (n, -1)), n, 4 * nbody, "body orientations").reshape(n, nbody, 4)
    return pos, quat


def body_names(model) -> list[str]:
    """Body names, ``body{i}`` for unnamed ones; body 0 is ``world``."""
    names = []
    for i in range(model.nbody):
        n = model.body(i).name
        names.append(n if n else (ROOT_FRAME if i == 0 else f"body{i}"))
    return names


def moving_bodies(model) -> np.ndarray:
    """Bodies whose pose relative to the parent can change: they have joints or are mocap."""
    return (np.asarray(model.body_jntnum) > 0) | (np.asarray(model.body_mocapid) >= 0)


