#!/usr/bin/env python
"""How the stage rig's step moves the twin against the valve-true prediction (docs/twin.md).

Replays each swing stage's valve-true program on the single-leg rig at several physics steps and
prints the largest difference over the stroke (start to the predicted arrival), in % of the range.

    python scripts/rig_timestep.py [--params FILE] [--steps-ms 0.5 0.25 0.1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from phr_sim.optimal import valve_stage  # noqa: E402
from phr_sim.params import Params  # noqa: E402
from phr_sim.twin import stage  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default=None)
    ap.add_argument("--steps-ms", type=float, nargs="+", default=[0.5, 0.25, 0.1])
    args = ap.parse_args(argv)
    p = Params.load(args.params) if args.params else Params()
    results = {n: valve_stage.optimise_valve(n, params=p) for n in (1, 2, 3)}
    print("| step (ms) | " + " | ".join(f"stage {n}" for n in results) + " |")
    print("|---|" + "---|" * len(results))
    for dt_ms in args.steps_ms:
        options = stage.rig_options(1e-3 * dt_ms)
        cells = []
        for n, r in results.items():
            rep = stage.stage_replay(r, params=p, options=options)
            cells.append(f"{100 * rep.max_error_deg / rep.range_deg:.2f} %")
        print(f"| {dt_ms:g} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
