#!/usr/bin/env python
"""Regenerate the paper reproduction report (the same code as ``phr paper``).

    python scripts/reproduce_paper.py                 # docs/reproduction.md and docs/reproduction/*.png
    python scripts/reproduce_paper.py --out DIR --json
    python scripts/reproduce_paper.py --check         # exit 1 if docs/reproduction.md is stale
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from phr_sim import params as params_mod  # noqa: E402
from phr_sim.cli import paper as cli_paper  # noqa: E402
from phr_sim.report import paper_report  # noqa: E402


def stale(committed: Path, params) -> list[str]:
    """What differs between ``committed`` (a folder holding reproduction.md) and a fresh build."""
    with tempfile.TemporaryDirectory() as tmp:
        report = paper_report.build(tmp, params=params)
        fresh = paper_report.markdown(report) + "\n"
        names = sorted(p.name for p in (Path(tmp) / paper_report.FIG_DIR).iterdir())
    problems = []
    md = committed / paper_report.MARKDOWN
    if not md.exists() or md.read_text(encoding="utf-8") != fresh:
        problems.append(f"{md} differs from a fresh build")
    have = sorted(p.name for p in (committed / paper_report.FIG_DIR).glob("*")) if (committed / paper_report.FIG_DIR).is_dir() else []
    if have != names:
        problems.append(f"{committed / paper_report.FIG_DIR} holds {have}, a fresh build {names}")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs"), metavar="DIR", help="folder for reproduction.md (default docs/)")
    ap.add_argument("--params", metavar="FILE", help="TOML parameter file")
    ap.add_argument("--json", action="store_true", help="print the JSON object")
    ap.add_argument("--check", action="store_true", help="compare DIR with a fresh build instead of writing it")
    args = ap.parse_args(argv)
    robot = params_mod.load(args.params)
    if args.check:
        problems = stale(Path(args.out), robot)
        for p in problems:
            print(p, file=sys.stderr)
        return 1 if problems else 0
    return cli_paper.command(args, params=robot)


if __name__ == "__main__":
    sys.exit(main())
