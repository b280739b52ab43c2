"""The ``phr`` command: it parses, calls the modules, and prints a table or ``--json``.

Errors of phr-sim become one line on stderr and an exit code: 2 bad input, 3 an infeasible
problem, 4 an unstable simulation, 130 interrupted. Anything else is a bug and says so.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Callable

from phr_sim import params as params_mod
from phr_sim.errors import Infeasible, ParameterError, PhrError, RecordError, UnstableSimulation

EXIT_CODES = {ParameterError: 2, RecordError: 2, Infeasible: 3, UnstableSimulation: 4}


class _Parser(argparse.ArgumentParser):
    """argparse that raises ParameterError instead of printing usage and exiting."""

    def error(self, message: str):  # noqa: D401 - argparse's name
        raise ParameterError(f"{self.prog}: {message}", hint=f"see '{self.prog} --help'")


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


def _print_table(headers: list[str], rows: list[list[Any]]) -> None:
    cells = [[str(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    print("  ".join(h.ljust(w) for h, w in zip(headers, widths)))
    print("  ".join("-" * w for w in widths))
    for row in cells:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)))


def _fmt(x: float) -> str:
    return f"{x:.4g}" if abs(x) < 1e4 else f"{x:.6g}"


# ----- phr kinematics -----


def cmd_kinematics(args: argparse.Namespace, robot: params_mod.Params) -> int:
    from phr_sim import kinematics

    if args.length_mm is not None or args.joint is not None:
        if args.length_mm is None or args.joint is None:
            raise ParameterError("--joint and --length-mm go together", hint="e.g. --joint thigh --length-mm 223")
        state = kinematics.parallel_pendulum(args.joint, args.length_mm * 1e-3, args.rate_mm_s * 1e-3, args.accel_mm_s2 * 1e-3, robot)
        result = {
            "joint": args.joint,
            "length_mm": args.length_mm,
            "rate_mm_s": args.rate_mm_s,
            "accel_mm_s2": args.accel_mm_s2,
            "theta1_deg": math.degrees(float(state.theta1)),
            "omega1_rad_s": float(state.omega1),
            "alpha1_rad_s2": float(state.alpha1),
            "theta2_deg": math.degrees(float(state.theta2)),
            "cylinder_inclination_deg": math.degrees(float(kinematics.cylinder_inclination(state.theta2))),
            "omega2_rad_s": float(state.omega2),
            "alpha2_rad_s2": float(state.alpha2),
        }
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            _print_table(["quantity", "value"], [[k, _fmt(v) if isinstance(v, float) else v] for k, v in result.items()])
        return 0
    from phr_sim import sec6

    table = sec6.rows(robot)
    if args.json:
        print(json.dumps({"rows": [
            {"quantity": r.quantity, "figure": r.figure, "paper": r.paper, "ours": r.ours, "difference": r.difference,
             "unit": r.unit, "tolerance": r.tolerance, "verdict": r.verdict, "reason": r.reason}
            for r in table]}, indent=2))
    else:
        _print_table(
            ["quantity", "figure", "paper", "ours", "diff", "unit", "verdict", "reason"],
            [[r.quantity, r.figure, _fmt(r.paper), _fmt(r.ours), _fmt(r.difference), r.unit, r.verdict, r.reason] for r in table],
        )
    return 0


def _common(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--params", metavar="FILE", help="TOML parameter file (keys carry units, e.g. [trunk] mass_kg = 30)")
    sub.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="phr", description="Digital twin of a pneumatic hexapod robot.")
    subs = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    kin = subs.add_parser("kinematics", help="Sec. 6 kinematics beside the paper's numbers, or one pendulum state")
    _common(kin)
    kin.add_argument("--joint", choices=["thigh", "shank"], help="with --length-mm: one pendulum state")
    kin.add_argument("--length-mm", type=finite_float("--length-mm", 0.0), help="cylinder pin-to-pin length, mm")
    kin.add_argument("--rate-mm-s", type=finite_float("--rate-mm-s"), default=0.0, help="cylinder rate, mm/s")
    kin.add_argument("--accel-mm-s2", type=finite_float("--accel-mm-s2"), default=0.0, help="cylinder acceleration, mm/s^2")
    kin.set_defaults(run=cmd_kinematics)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        robot = params_mod.load(args.params)
        return args.run(args, robot)
    except KeyboardInterrupt:
        print("phr: interrupted", file=sys.stderr)
        return 130
    except PhrError as exc:
        print(f"phr: error: {exc}", file=sys.stderr)
        return next((code for kind, code in EXIT_CODES.items() if isinstance(exc, kind)), 2)


if __name__ == "__main__":
    sys.exit(main())
