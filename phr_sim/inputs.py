"""Input files: a user's text file read whole, or an error that says why it cannot be."""

from __future__ import annotations

import os
from pathlib import Path

from phr_sim.errors import ParameterError


def read_text(path: str | os.PathLike, what: str) -> str:
    """The UTF-8 text of the file at ``path`` (``what`` names it in errors: "parameter file");
    :class:`ParameterError` where it cannot be read (missing, a directory, no permission) or is
    not UTF-8 text. A byte-order mark at its start is dropped."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ParameterError(f"cannot read {what} {str(p)!r}: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{what} {str(p)!r} is not UTF-8 text", value=f"byte {data[exc.start]:#04x} at offset {exc.start}",
                             allowed="a UTF-8 text file") from None


def as_float(value: int | float, where: str) -> float:
    """A number read from a file (``where`` names it: "[trunk] mass_kg") as a float;
    :class:`ParameterError` for a whole number too large for one."""
    try:
        return float(value)
    except OverflowError:
        raise ParameterError(f"{where} is too large to be a number", value=f"{str(value)[:12]}... ({len(str(value))} digits)",
                             allowed="a finite number") from None

