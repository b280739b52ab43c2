"""``phr paper``: every number and figure of the paper beside ours (docs/reproduction.md)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    ProgressBar,
    add_common,
    add_quiet,
    print_json,
)


def add_parser(subs) -> None:
    """Register ``phr paper`` on the subparsers ``subs``."""
    p = subs.add_parser("paper", help="regenerate every figure and number of the paper (Secs. 6-7) beside ours, with verdicts", description="Regenerate every figure and number of the paper (Secs. 6-7) beside ours, with verdicts.",
                          epilog="examples:\n  phr paper\n  phr paper --out out/paper --no-sim", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--out", default="out/paper", metavar="DIR",
                     help="folder for reproduction.md and its figures in DIR/reproduction/ (default ./out/paper)")
    p.add_argument("--no-sim", action="store_true", help="leave MuJoCo out: no twin overlays, replays or simulated walk")
    add_quiet(p)
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    from phr_sim.analysis.paper import as_json
    from phr_sim.report.paper_report import FIG_DIR, build, number_text, write_markdown

    t0 = time.perf_counter()
    with ProgressBar("simulated walk", quiet=getattr(args, "quiet", False)) as bar:
        report = build(args.out, params=params, simulate=not getattr(args, "no_sim", False), progress=bar)
    path = write_markdown(report)
    if getattr(args, "json", False):
        print_json({**as_json(report), "markdown": path})
        return 0
    print(f"{len(report.rows)} rows: " + ", ".join(f"{n} {v}" for v, n in report.counts().items()))
    for r in report.rows:
        if r.verdict != "reproduced":
            print(f"  {r.verdict:15s} {r.section:22s} {r.quantity}: paper {number_text(r.paper)}, ours {number_text(r.ours)} {r.unit}")
    print(f"wrote {path} and {len(report.figures)} figures in {Path(report.out_dir) / FIG_DIR} "
          f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0
