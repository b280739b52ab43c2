"""``phr kinematics``: the paper's Sec. 6 numbers beside ours, or one pendulum state (eqs. 2-11)."""

from __future__ import annotations

import argparse
import math

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    add_common,
    finite_float,
    fmt,
    print_json,
    print_table,
)
from phr_sim.errors import ParameterError


def add_parser(subs) -> None:
    """Register ``phr kinematics`` on the subparsers ``subs``."""
    p = subs.add_parser("kinematics", help="Sec. 6 kinematics beside the paper's numbers, or one pendulum state", description="Sec. 6 kinematics beside the paper's numbers, or one pendulum state.",
                          epilog="examples:\n  phr kinematics\n  phr kinematics --joint thigh --length-mm 223\n  phr kinematics --json", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--joint", choices=["thigh", "shank"], help="with --length-mm: one pendulum state")
    p.add_argument("--length-mm", type=finite_float("--length-mm", 0.0, 10_000.0), help="cylinder pin-to-pin length, mm")
    p.add_argument("--rate-mm-s", type=finite_float("--rate-mm-s", -100_000.0, 100_000.0), default=0.0,
                   help="cylinder rate, mm/s (within +-100 m/s)")
    p.add_argument("--accel-mm-s2", type=finite_float("--accel-mm-s2"), default=0.0, help="cylinder acceleration, mm/s^2")
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    from phr_sim.robot import kinematics

    if args.length_mm is not None or args.joint is not None:
        if args.length_mm is None or args.joint is None:
            raise ParameterError("--joint and --length-mm go together", hint="e.g. --joint thigh --length-mm 223")
        state = kinematics.parallel_pendulum(args.joint, args.length_mm * 1e-3, args.rate_mm_s * 1e-3, args.accel_mm_s2 * 1e-3, params=params)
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
            print_json(result)
        else:
            print_table(["quantity", "value"], [[k, fmt(v) if isinstance(v, float) else v] for k, v in result.items()])
        return 0
    from phr_sim.analysis import sec6

    table = sec6.rows(params=params)
    if args.json:
        print_json({"rows": [r.as_dict() for r in table]})
    else:
        print_table(
            ["quantity", "section", "paper", "ours", "diff", "unit", "verdict", "reason"],
            [[r.quantity, r.section, fmt(r.paper), fmt(r.ours), fmt(r.difference), r.unit, r.verdict, r.reason] for r in table],
        )
    return 0
