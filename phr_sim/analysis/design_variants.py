"""What each change of the closed-gait design contributes, and how much margin it has.

The closed-gait design (``phr_sim/designs/closed_gait.toml``) with each of its four changes set
back to the paper's robot, then the paper's robot itself; and the design (and the design without
its longer hip pitch) under floor friction, payload and chamber-model departures. Each is a
10-step open-loop walk of the twin (MuJoCo and the chamber model) with its own optimised stages.
``docs/closed-gait.md`` quotes both tables (``report.doc_tables``).
"""

from __future__ import annotations

import tomllib

from phr_sim import params as params_mod
from phr_sim.analysis import cruise

DESIGN = "closed_gait"

#: Each change of the design and the TOML keys that make it.
CHANGES = {
    "thigh mounting (gait closes)": [("thigh_pendulum", "r2_mm"), ("trunk", "com_forward_m")],
    "hip pitch 0.90 m": [("trunk", "hip_pitch_m")],
    "middle hips 2x wider": [("trunk", "hip_half_width_m"), ("trunk", "middle_hip_half_width_m")],
    "push in 0.7 s": [("gait", "stage_times_s")],
}

#: Departures from the design that a built robot will show: (TOML changes, chamber model).
PERTURBATIONS = {
    "floor friction 0.7": ({"foot": {"friction": 0.7}}, "iso6358"),
    "floor friction 1.5": ({"foot": {"friction": 1.5}}, "iso6358"),
    "trunk 25 kg": ({"trunk": {"mass_kg": 25.0}}, "iso6358"),
    "trunk 35 kg": ({"trunk": {"mass_kg": 35.0}}, "iso6358"),
    "first-order chamber lag": ({}, "lag"),
}


def design_table() -> dict:
    """The closed-gait design's TOML tables."""
    with params_mod.design_path(DESIGN).open("rb") as f:
        return tomllib.load(f)


def _paper_value(section: str, key: str):
    """The paper robot's value of a TOML key (SI keys as in params.py; ``r2_mm`` in mm)."""
    paper = params_mod.Params()
    if key == "r2_mm":
        return [1e3 * v for v in paper.thigh_pendulum.r2_m]
    value = getattr(getattr(paper, section), key)
    return list(value) if isinstance(value, tuple) else value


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


def perturbed(table: dict, change: dict) -> dict:
    """``table`` with ``change``'s keys set (TOML tables)."""
    out = {s: dict(t) for s, t in table.items()}
    for section, kv in change.items():
        out.setdefault(section, {}).update(kv)
    return out


def robustness_cases(design: dict) -> dict[str, tuple[dict, str]]:
    """The design and the design without its longer hip pitch under each of PERTURBATIONS."""
    bases = {"design": design, "design, hip pitch 0.65 m": variants(design)["without hip pitch 0.90 m"]}
    return {f"{base}, {name}": (perturbed(table, change), chamber)
            for base, table in bases.items() for name, (change, chamber) in PERTURBATIONS.items()}


def walk_row(name: str, table: dict, steps: int = 10, chamber: str = "iso6358") -> dict:
    """One variant walked ``steps`` steps on its own optimised stages: distance, steps, gas, range."""
    p = params_mod.with_overrides(params_mod.Params(), table)
    d = cruise.walk(None, steps, params=p, chamber=chamber).as_dict()
    disp = d["step_displacement_m"]
    return {"design": name, "distance_m": d["distance_m"], "mean_step_m": d["step_length_m"],
            "shortest_step_m": min(disp), "heading_drift_deg": d["heading_drift_deg"],
            "gas_per_step_g": 1e3 * d["gas_per_step_kg"], "range_m": d["range_m"]}
