"""The open-loop gait robustness study's tables and figures (docs/robustness.md), from its sweeps.

Each robot's study is a sweep spec in ``docs/studies/robustness-<robot>.toml`` whose Parquet table,
made by ``phr sweep`` and copied beside it as ``robustness-<robot>.parquet``, this script reads:

    phr sweep docs/studies/robustness-paper.toml --workers 2 --out out/robustness-paper
    cp out/robustness-paper/sweep.parquet docs/studies/robustness-paper.parquet   # likewise the others
    PYTHONPATH=. python scripts/robustness.py            # the Markdown tables; figures to docs/figures

It walks each robot's nominal case once (a few seconds) for the tables' nominal column.
``tests/test_docs_numbers.py`` regenerates the tables and checks that docs/robustness.md prints them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from phr_sim.analysis import robustness, sweep
from phr_sim.report import figures, robustness_report

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "docs" / "studies"


def study(stem: str) -> tuple[list[dict], dict]:
    """A robot's sweep rows (its stored Parquet table) and its nominal walk's row."""
    spec = sweep.load_spec(STUDIES / f"{stem}.toml")
    return robustness.read_table(STUDIES / f"{stem}.parquet"), robustness.nominal(spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures"), help="folder of the figures")
    args = ap.parse_args()
    runs = {robot: study(stem) for robot, stem in robustness.ROBOTS.items()}
    controls = {robot: study(stem) for robot, stem in robustness.CONTROLS.items()}
    print(robustness_report.study_tables(runs, controls), end="")
    for path in figures.robustness_figures({r: rows for r, (rows, _) in runs.items()}, {r: nom for r, (_, nom) in runs.items()},
                                           args.figures):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
