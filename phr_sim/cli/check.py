"""``phr check``: the design check (pivots inside the trunk, parts that overlap, clearance between legs)."""

from __future__ import annotations

import argparse

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    add_common,
    int_in,
    print_json,
    print_table,
)

#: The exit status of a design that fails the check (as bad input: the parameters are the fault).
EXIT_FAILED = 2


def add_parser(subs) -> None:
    """Register ``phr check`` on the subparsers ``subs``."""
    p = subs.add_parser("check", help="check the design: pivots inside the trunk, no parts overlapping, legs clear of each other",
                        description="Check the design at home and over a short walk: every pivot the trunk carries inside its "
                                    "outline, no two parts overlapping, the legs clear of each other. Exit 2 when it fails.",
                        epilog="examples:\n  phr check\n  phr check --params closed_gait --json", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--steps", type=int_in("--steps", 1, 20), default=2, help="steps of the walk measured (default 2)")
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    from phr_sim.analysis import design_check

    result = design_check.check(params=params, steps=args.steps)
    if args.json:
        print_json(result.as_dict())
        return 0 if result.passed else EXIT_FAILED
    print_table(["pivot", "x (mm)", "z (mm)", "beyond length (mm)", "beyond height (mm)"], [
        [p.name, f"{1e3 * p.pos_m[0]:.1f}", f"{1e3 * p.pos_m[2]:.1f}", f"{1e3 * p.beyond_x_m:.1f}", f"{1e3 * p.beyond_z_m:.1f}"]
        for p in result.pivots])
    d, c = result.deepest, result.leg_clearance
    print(f"\nclosest parts not meant to overlap: {d.part1} and {d.part2}, {1e3 * d.distance_m:.1f} mm (t = {d.t_s:.2f} s)")
    print(f"closest parts of two legs: {c.part1} and {c.part2}, {1e3 * c.distance_m:.1f} mm (t = {c.t_s:.2f} s)")
    print(f"over home and {result.steps} steps")
    if result.passed:
        print("design check passed")
        return 0
    print("design check FAILED")
    for line in result.failures():
        print(f"- {line}")
    return EXIT_FAILED
