#!/usr/bin/env python
"""Regenerate the tables docs/cruising.md and docs/closed-gait.md quote (``phr_sim.report.doc_tables``).

    python scripts/regenerate_docs.py            # every table (the long walks take minutes)
    python scripts/regenerate_docs.py --cheap    # only the tables the tests compute again
    python scripts/regenerate_docs.py --check    # exit 1 if a cheap table or a long table's fingerprint is stale
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from phr_sim import params as params_mod  # noqa: E402
from phr_sim.optimal import stages  # noqa: E402
from phr_sim.report import doc_tables  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cheap", action="store_true", help="leave the long tables (100 steps, a whole bottle, the variants) alone")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a table is stale")
    args = ap.parse_args(argv)
    paper_stages = stages.optimise_gait(params_mod.Params())
    design_stages = stages.optimise_gait(params_mod.Params.load("closed_gait"))
    inputs = doc_tables.cheap_inputs(paper_stages, design_stages)
    if args.check:
        stale = doc_tables.stale(ROOT, inputs)
        print("\n".join(stale) or "every generated table is current")
        return 1 if stale else 0
    if not args.cheap:
        inputs["long"] = doc_tables.long_inputs(paper_stages, design_stages)
    changed = doc_tables.regenerate(ROOT, inputs, long=not args.cheap)
    print("rewrote " + ", ".join(changed) if changed else "nothing changed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
