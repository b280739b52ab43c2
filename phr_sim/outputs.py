"""Output files: the one check that a path can be written, made before any work starts."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from phr_sim.errors import RecordError


def check_writable(path: str | os.PathLike) -> Path:
    """Make sure ``path`` can be written *now*, before any work starts; return it as a Path.

    The check opens the file for appending (which neither truncates an existing file nor
    changes its contents) and removes it again if it did not exist before, so it sees what the
    writer will see: missing folders, read-only file systems, permissions, a folder in the
    way. Raises :class:`RecordError` with the path and the reason.
    """
    p = Path(path)
    if p.is_dir():
        raise RecordError(f"cannot write {p}", hint="it is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise RecordError(f"cannot write {p}", hint=f"directory {parent} does not exist")
    if not parent.is_dir():
        raise RecordError(f"cannot write {p}", hint=f"{parent} is not a directory")
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise RecordError(f"cannot write {p}", hint=exc.strerror or str(exc)) from None
    if not existed:
        with contextlib.suppress(OSError):
            p.unlink()
    return p
