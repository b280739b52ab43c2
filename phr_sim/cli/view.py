"""``phr view``: MuJoCo's viewer on the twin, where a display exists."""

from __future__ import annotations

import argparse

from phr_sim import params as params_mod
from phr_sim.cli.common import HelpFormatter


def add_parser(subs) -> None:
    """Register ``phr view`` on the subparsers ``subs``."""
    p = subs.add_parser("view", help="MuJoCo's viewer on the twin (needs a display)", description="MuJoCo's viewer on the twin (needs a display).",
                          epilog="examples:\n  phr view\n  phr view --rig single_leg", formatter_class=HelpFormatter)
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.add_argument("--rig", choices=["free", "single_leg"], default="free")
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    from phr_sim.twin.twin import Twin
    from phr_sim.twin.viewer import view

    view(Twin(params=params, rig=args.rig))
    return 0
