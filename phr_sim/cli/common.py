"""What every ``phr`` command shares: the parser that raises instead of exiting, argument types that
name the allowed range, the common options and the table printer."""

from __future__ import annotations

import argparse
import math
from typing import Any, Callable

from phr_sim.errors import ParameterError


class Parser(argparse.ArgumentParser):
    """argparse that raises :class:`ParameterError` instead of printing usage and exiting."""

    def error(self, message: str):  # noqa: D401 - argparse's name
        where = self.prog.removeprefix("phr").strip()
        raise ParameterError(f"{where}: {message}" if where else message, hint=f"see '{self.prog} --help'")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help with each option's default, and descriptions and examples printed as written."""


def finite_float(name: str, lo: float = -math.inf, hi: float = math.inf) -> Callable[[str], float]:
    """An argparse type: a finite number in [lo, hi], with a message naming the option."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
        if not math.isfinite(value) or not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"out of range (got {text!r}, allowed [{lo:g}, {hi:g}])")
        return value

    return parse


def int_in(name: str, lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: a whole number in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number (got {text!r})") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"out of range (got {text!r}, allowed {lo} to {hi})")
        return value

    return parse


def print_table(headers: list[str], rows: list[list[Any]]) -> None:
    cells = [[str(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    print("  ".join(h.ljust(w) for h, w in zip(headers, widths)))
    print("  ".join("-" * w for w in widths))
    for row in cells:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)))


def print_over_pressure(what: str, excursions: list[dict]) -> None:
    """One line per chamber that went above the valve's rating or its regulator's level (the
    ``over_pressure`` entries of a replay's metrics)."""
    for e in excursions:
        print(f"{what}: {e['chamber']} above the {e['limit'].replace('_', ' ')} ({e['limit_MPa']:.3g} MPa): "
              f"{e['peak_MPa']:.3f} MPa at t = {e['t_peak_s']:.3f} s, {1e3 * e['time_above_s']:.1f} ms above")


def fmt(x: float) -> str:
    return f"{x:.4g}" if abs(x) < 1e4 else f"{x:.6g}"


def opt(x, fmt=".4g"):
    return "-" if x is None else format(x, fmt)


def add_common(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--params", metavar="FILE", help="TOML parameter file (keys carry units, e.g. [trunk] mass_kg = 30)")
    sub.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
