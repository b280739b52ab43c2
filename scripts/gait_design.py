"""Which design changes make the tripod gait walk: the closed-gait design with each change undone.

Walks ``--steps`` steps of each variant of ``phr_sim.analysis.design_variants`` (``--robustness``:
the design and the design without its longer hip pitch under floor friction, payload and
chamber-model changes) and prints the table ``docs/closed-gait.md`` quotes at 10 steps
(``python scripts/regenerate_docs.py`` writes it there).

    python scripts/gait_design.py [--steps 10] [--robustness] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys

from phr_sim.analysis import design_variants
from phr_sim.report import doc_tables


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--robustness", action="store_true", help="walk the design under design_variants.PERTURBATIONS instead")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    design = design_variants.design_table()
    if args.robustness:
        rows = [design_variants.walk_row(n, t, args.steps, c) for n, (t, c) in design_variants.robustness_cases(design).items()]
    else:
        rows = [design_variants.walk_row(n, t, args.steps) for n, t in design_variants.variants(design).items()]
    print(json.dumps(rows, indent=2) if args.json else doc_tables.variants(rows, args.steps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
