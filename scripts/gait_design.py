"""Which design changes make the tripod gait walk: the closed-gait design with each change undone.

Walks ``--steps`` steps (MuJoCo + ISO 6358 chambers) of ``phr_sim/designs/closed_gait.toml`` and of the same
file with one of its changes set back to the paper's robot, then the paper's robot itself, and
prints one row each (``--robustness``: the design and the design without its longer hip pitch
under floor friction, payload and chamber-model changes): distance, mean step, the shortest step, heading drift, gas per step and the
range on one bottle. ``docs/closed-gait.md`` quotes its output.

    python scripts/gait_design.py [--steps 10] [--robustness] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib

from phr_sim import params
from phr_sim.analysis import cruise

DESIGN = params.design_path("closed_gait")
PAPER = params.Params()


def _paper_value(section: str, key: str):
    """The paper robot's value of a TOML key (SI keys as in params.py; ``r2_mm`` in mm)."""
    if key == "r2_mm":
        return [1e3 * v for v in PAPER.thigh_pendulum.r2_m]
    value = getattr(getattr(PAPER, section), key)
    return list(value) if isinstance(value, tuple) else value


#: Each change of the design and the TOML keys that make it.
CHANGES = {
    "thigh mounting (gait closes)": [("thigh_pendulum", "r2_mm"), ("trunk", "com_forward_m")],
    "hip pitch 0.90 m": [("trunk", "hip_pitch_m")],
    "middle hips 2x wider": [("trunk", "hip_half_width_m"), ("trunk", "middle_hip_half_width_m")],
    "push in 0.7 s": [("gait", "stage_times_s")],
}


def variants(design: dict) -> dict[str, dict]:
    """The design, the design with each change undone, and the paper's robot (TOML tables)."""
    out = {"closed-gait design": design}
    for name, keys in CHANGES.items():
        v = {s: dict(t) for s, t in design.items()}
        for section, key in keys:
            v[section][key] = _paper_value(section, key)
        out[f"without {name}"] = v
    out["paper's robot"] = {}
    return out


#: Departures from the design that a built robot will show: floor friction, payload, the chamber model.
PERTURBATIONS = {
    "floor friction 0.7": ({"foot": {"friction": 0.7}}, "iso6358"),
    "floor friction 1.5": ({"foot": {"friction": 1.5}}, "iso6358"),
    "trunk 25 kg": ({"trunk": {"mass_kg": 25.0}}, "iso6358"),
    "trunk 35 kg": ({"trunk": {"mass_kg": 35.0}}, "iso6358"),
    "first-order chamber lag": ({}, "lag"),
}


def perturbed(table: dict, change: dict) -> dict:
    out = {s: dict(t) for s, t in table.items()}
    for section, kv in change.items():
        out.setdefault(section, {}).update(kv)
    return out


def row(name: str, table: dict, steps: int, chamber: str = "iso6358") -> dict:
    r = cruise.walk(None, steps, params=params.with_overrides(params.Params(), table), chamber=chamber)
    d = r.as_dict()
    disp = d["step_displacement_m"]
    return {"design": name, "distance_m": d["distance_m"], "mean_step_m": d["step_length_m"],
            "shortest_step_m": min(disp), "heading_drift_deg": d["heading_drift_deg"],
            "gas_per_step_g": 1e3 * d["gas_per_step_kg"], "range_m": d["range_m"]}


def _range(x) -> str:
    return "-" if x is None else f"{x:.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--robustness", action="store_true",
                    help="walk the design and the design without its longer hip pitch under PERTURBATIONS instead")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    with DESIGN.open("rb") as f:
        design = tomllib.load(f)
    if args.robustness:
        bases = {"design": design, "design, hip pitch 0.65 m": variants(design)["without hip pitch 0.90 m"]}
        rows = [row(f"{base}, {name}", perturbed(table, change), args.steps, chamber)
                for base, table in bases.items() for name, (change, chamber) in PERTURBATIONS.items()]
    else:
        rows = [row(name, table, args.steps) for name, table in variants(design).items()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"| design | {args.steps} steps (m) | mean step (mm) | shortest step (mm) | heading (deg) | gas per step (g) | range (m) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['design']} | {r['distance_m']:.2f} | {1e3 * r['mean_step_m']:.0f} | {1e3 * r['shortest_step_m']:.0f} "
              f"| {r['heading_drift_deg']:.1f} | {r['gas_per_step_g']:.2f} | {_range(r['range_m'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
