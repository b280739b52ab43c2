"""What every ``phr`` command shares: the parser that raises instead of exiting, argument types that
name the allowed range, the common options and the table printer."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Callable

from phr_sim.errors import ParameterError
from phr_sim.params import MAX_REGULATORS, MPA


class Parser(argparse.ArgumentParser):
    """argparse that raises :class:`ParameterError` instead of printing usage and exiting; ``phr``'s
    own has its ``commands`` (name -> the command's parser)."""

    commands: dict[str, argparse.ArgumentParser]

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


def mpa_list(name: str) -> Callable[[str], tuple[float, ...]]:
    """An argparse type: numbers separated by commas, in MPa (``0.15,0.55``), returned in Pa; their
    range is the caller's to check (it depends on the parameters)."""

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = [float(part) for part in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be numbers in MPa separated by commas, e.g. 0.15,0.55 (got {text!r})") from None
        twice = sorted({v for v in values if values.count(v) > 1})
        if twice:
            raise argparse.ArgumentTypeError(f"names a setting more than once: one regulator each (got {text!r}, "
                                             f"{', '.join(f'{v:g}' for v in twice)} MPa twice)")
        return tuple(v * MPA for v in values)

    return parse


def add_regulators(sub: argparse.ArgumentParser, *, applies: str) -> None:
    """The valve-true gait's regulators, one option or the other: ``--regulators N`` (how many, their
    settings searched) or ``--levels-MPa A,B,...`` (the settings fixed; ``args.levels_Pa``, Pa).
    ``applies`` says where they apply, e.g. ``"--gait only"``."""
    group = sub.add_mutually_exclusive_group()
    group.add_argument("--regulators", type=int_in("--regulators", 1, MAX_REGULATORS), metavar="N",
                       help=f"{applies}: how many regulators the program may use, their settings searched for the "
                            "least gas per step (default [valve] regulators)")
    group.add_argument("--levels-MPa", dest="levels_Pa", type=mpa_list("--levels-MPa"), metavar="A,B[,...]",
                       help=f"{applies}: the regulators' settings, fixed instead of searched (gauge MPa, one regulator "
                            f"each, 1 to {MAX_REGULATORS} of them, each within [valve] p_min..p_max, e.g. 0.15,0.55); each stage and "
                            "hold takes the lowest setting that serves it, or the program is infeasible (exit 3)")


def regulator_option(args: argparse.Namespace) -> str | None:
    """Which of :func:`add_regulators`'s options was given (``"--regulators"``, ``"--levels-MPa"``), None for neither."""
    if args.regulators is not None:
        return "--regulators"
    return "--levels-MPa" if args.levels_Pa is not None else None


def check_valve_only(args: argparse.Namespace) -> None:
    """:class:`ParameterError` when :func:`add_regulators`'s option comes with a formulation other than ``valve``."""
    option = regulator_option(args)
    if option is not None and args.formulation != "valve":
        raise ParameterError(f"{option} applies to --formulation valve only", value=f"--formulation {args.formulation}")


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


def add_quiet(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--quiet", action="store_true", help="no progress bar or progress messages on stderr")


def add_video(sub: argparse.ArgumentParser, *, rrd: bool = False) -> None:
    sub.add_argument("--video", metavar="FILE.mp4", help="render the walk to an MP4 (headless: MUJOCO_GL=egl or osmesa)")
    if rrd:
        sub.add_argument("--video-in-rrd", action="store_true",
                         help="also put the video's frames into the Rerun recording (camera/video; needs --video)")


class ProgressBar:
    """A tqdm bar on stderr over a walk's simulated seconds, with the time left; silent with
    ``quiet`` or when stderr is not a terminal. Its instance is the ``progress(t, duration)``
    callback of :func:`phr_sim.twin.walk.gait_replay`; ``close`` (or ``with``) ends it."""

    def __init__(self, desc: str, *, quiet: bool = False):
        self.desc = desc
        self.enabled = not quiet and sys.stderr.isatty()
        self._bar = None

    def __call__(self, t: float, duration: float) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=round(duration, 2), desc=self.desc, unit="s sim", file=sys.stderr, leave=False,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s sim [{elapsed}<{remaining}]")
        self._bar.update(round(t, 2) - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc) -> None:
        self.close()



def check_mujoco_gl() -> None:
    """:class:`RecordError` when MuJoCo cannot be imported with this ``MUJOCO_GL`` (an unknown
    value, or a backend whose library is missing, e.g. ``osmesa`` without libOSMesa)."""
    try:
        import mujoco  # noqa: F401 - its import loads the OpenGL backend
    except Exception as exc:  # RuntimeError for a bad value, AttributeError/ImportError from PyOpenGL
        raise mujoco_gl_error(exc) from None


def mujoco_gl_error(exc: Exception):
    """The error of MuJoCo's import failing on this ``MUJOCO_GL`` (``exc``, what it raised): a
    :class:`RecordError` naming the value and what to set."""
    import os

    from phr_sim.errors import RecordError

    return RecordError(f"MuJoCo cannot load the OpenGL backend: {exc}", value=os.environ.get("MUJOCO_GL", "unset"),
                       hint="set MUJOCO_GL=egl (GPU) or MUJOCO_GL=osmesa (software, needs libOSMesa), or unset it")


def print_json(obj: Any) -> None:
    """``obj`` as strict JSON on stdout: numpy types made plain, a value that is not a number (a
    stroke that never reached its stop, a range a walk in place cannot give) written ``null``."""
    import json

    from phr_sim.records import jsonable

    print(json.dumps(jsonable(obj), indent=2, allow_nan=False))
