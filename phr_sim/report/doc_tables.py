"""The tables docs/cruising.md and docs/closed-gait.md quote, written from the commands that compute them.

A table lives in its page between two markers::

    <!-- generated: NAME (python scripts/regenerate_docs.py) -->
    | ... |
    <!-- end: NAME -->

:data:`BLOCKS` names every table, its page and how it is computed. ``python
scripts/regenerate_docs.py`` rewrites them all; the tests compute the cheap ones again and
compare them character for character. A table of long walks (100 steps, a whole bottle, the
design variants: minutes of simulation) carries in its marker the fingerprint of what it was
computed from (both robots' parameters and their 10-step walks, :func:`fingerprint`): the tests
recompute that fingerprint, so any change to the parameters, the stages, the chamber model or the
twin that moves a 10-step walk marks those tables stale too.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from phr_sim.robot import actions

#: The marker's text (group 1 the block's name, group 2 its fingerprint, if any).
_BEGIN = re.compile(r"<!-- generated: ([a-z0-9-]+)(?: inputs ([0-9a-f]{16}))? \(python scripts/regenerate_docs\.py\) -->\n")


@dataclass(frozen=True)
class Block:
    """A generated table: its page (relative to the repository), name and whether it is long to compute."""

    page: str
    name: str
    long: bool = False


#: Every generated table of the docs.
BLOCKS = (
    Block("docs/cruising.md", "corrections"),
    Block("docs/cruising.md", "sensitivity-fixed"),
    Block("docs/cruising.md", "ranges"),
    Block("docs/cruising.md", "long-walks", long=True),
    Block("docs/cruising.md", "gas-per-action"),
    Block("docs/cruising.md", "sensitivity-mass"),
    Block("docs/cruising.md", "sensitivity-design"),
    Block("docs/closed-gait.md", "walks"),
    Block("docs/closed-gait.md", "push"),
    Block("docs/closed-gait.md", "ways"),
    Block("docs/closed-gait.md", "contributions", long=True),
    Block("docs/closed-gait.md", "robustness", long=True),
    Block("docs/closed-gait.md", "design-check"),
    Block("docs/closed-gait.md", "design-gas"),
    Block("docs/closed-gait.md", "design-run"),
    Block("docs/gpm.md", "valve-run"),
    Block("docs/gpm.md", "valve-gas"),
)


def _marker(name: str, digest: str | None) -> str:
    inputs = f" inputs {digest}" if digest else ""
    return f"<!-- generated: {name}{inputs} (python scripts/regenerate_docs.py) -->\n"


def read_block(text: str, name: str) -> tuple[str, str | None]:
    """The body of block ``name`` in a page's ``text`` and its fingerprint (None for a cheap block)."""
    for m in _BEGIN.finditer(text):
        if m.group(1) == name:
            end = text.find(f"<!-- end: {name} -->", m.end())
            if end < 0:
                raise ValueError(f"block {name!r} has no end marker")
            return text[m.end():end], m.group(2)
    raise KeyError(f"no generated block {name!r}")


def write_block(text: str, name: str, body: str, digest: str | None = None) -> str:
    """``text`` with block ``name``'s body (and fingerprint) replaced."""
    for m in _BEGIN.finditer(text):
        if m.group(1) == name:
            end = text.index(f"<!-- end: {name} -->", m.end())
            return text[:m.start()] + _marker(name, digest) + body + text[end:]
    raise KeyError(f"no generated block {name!r}")


def fingerprint(*inputs: Any) -> str:
    """A digest of ``inputs`` (JSON-able), floats to 9 significant digits."""

    def norm(x):
        if isinstance(x, float):
            return None if not math.isfinite(x) else float(f"{x:.9g}")
        if isinstance(x, dict):
            return {str(k): norm(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [norm(v) for v in x]
        return x

    text = json.dumps(norm(list(inputs)), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def table(headers: list[str], rows: list[list[str]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _f(x: float | None, digits: int, none: str = "none") -> str:
    return none if x is None else f"{x:.{digits}f}"


def _g(kg: float) -> str:
    return f"{1e3 * kg:.3f} g"


def _mm_list(metres) -> str:
    return ", ".join(f"{1e3 * x:+.0f}" for x in metres)


def _range_pair(iso: float | None, adiab: float | None, reason: str = "none") -> str:
    """``iso (adiab)`` in m, or ``reason`` where there is no range (None, or NaN for a refused case)."""
    return reason if iso is None or not math.isfinite(iso) else f"{iso:.1f} ({adiab:.1f})"


# ---- docs/cruising.md ---------------------------------------------------------------------------

def corrections(cr) -> str:
    """The paper's count corrected one step at a time (:func:`supply.corrected_range` at Sec. 7's pressures)."""
    rows = []
    for i, c in enumerate(cr.lines, 1):
        per_pv = "" if c.key in ("stance_hold", "mass_isothermal", "mass_adiabatic") else f"{c.gas_per_step_MPa_L:.4f}"
        bottle = "" if not per_pv else f"{c.bottle_MPa_L:.1f}"
        steps = "" if not per_pv else f"{c.steps:.0f}"
        rows.append([str(i), f"`{c.key}`: {c.what}", per_pv, f"{c.gas_per_step_kg * 1e3:.3f}", bottle, steps,
                     f"{c.step_length_m:.4f}", f"{c.range_m:.1f}"])
    return table(["#", "correction", "gas per step (MPa L)", "gas per step (g N2)", "bottle (MPa L)", "steps",
                  "step (m)", "range (m)"], rows)


def sensitivity_fixed(*, params) -> str:
    """Range against bore, bottle fill, regulator outlet and dropout, push pressure, at Sec. 7's
    fixed stage pressures (:mod:`phr_sim.pneumatics.supply`'s pure functions)."""
    from phr_sim.pneumatics import supply

    def both(f) -> tuple[list[float], list[float]]:
        return [float(x) for x in f("isothermal")], [float(x) for x in f("adiabatic")]

    swing = supply.DEFAULT_STAGE_PRESSURES_PA[:3]
    cases = (
        ("bore (rod scaled 12/32; 25 mm cannot hold the stance)", (0.028, 0.032, 0.036, 0.040), 1e3, "mm", "`supply.range_vs_bore`",
         lambda v, d: supply.range_vs_bore(v, params=params, discharge=d)),
        ("bottle fill pressure", (10e6, 15e6, 20e6, 30e6), 1e-6, "MPa", "`supply.range_vs_bottle_pressure`",
         lambda v, d: supply.range_vs_bottle_pressure(v, params=params, discharge=d)),
        ("regulator outlet", (0.6e6, 0.8e6, 1.0e6), 1e-6, "MPa", "`supply.range_vs_regulator`",
         lambda v, d: supply.range_vs_regulator(v, params=params, discharge=d)),
        ("regulator dropout", (0.0, 0.1e6, 0.2e6, 0.5e6), 1e-6, "MPa", "`supply.cruising_range(dropout_Pa=...)`",
         lambda v, d: [supply.cruising_range(params=params, discharge=d, dropout_Pa=x) for x in v]),
        ("push pressure (swing 0.15)", (0.3e6, 0.5e6, 0.8e6), 1e-6, "MPa", "`supply.cruising_range(stage_pressures=...)`",
         lambda v, d: [supply.cruising_range((*swing, x), params=params, discharge=d) for x in v]),
    )
    rows = []
    for label, values, scale, unit, fn, f in cases:
        iso, ad = both(lambda d: f(values, d))
        rows.append([label, ", ".join(f"{scale * x:g}" for x in values) + f" {unit}", ", ".join(f"{x:.1f}" for x in iso),
                     ", ".join(f"{x:.1f}" for x in ad), fn])
    return table(["input", "values", "range, isothermal bottle (m)", "range, adiabatic bottle (m)", "function"], rows)


def ranges(paper: dict, design: dict) -> str:
    """The range counted three ways for both robots (``phr cruise --json`` of each)."""

    def cells(c: dict, key: str) -> list[str]:
        if key == "paper":
            p = c["paper"]
            return [f'"{p["gas_per_step_MPa_L"]:g} MPa L"', f'{p["step_length_m"]:g}', f'**{p["range_m"]:.0f}**']
        if key == "corrected":
            k = c["corrected"]
            return [_g(k["gas_per_step_kg"]), f'{k["step_length_m"]:.4f}',
                    f'**{k["range_m"]:.1f}** ({k["range_adiabatic_m"]:.1f})']
        if key == "as_applied":
            a, k = c["corrected"]["as_applied"], c["corrected"]
            return [_g(a["gas_per_step_kg"]), f'{k["step_length_m"]:.4f}', _range_pair(a["range_m"], a["range_adiabatic_m"])]
        s = c["simulated"]
        return [_g(s["gas_per_step_kg"]), f'{s["step_length_m"]:.4f}',
                _range_pair(s["range_m"], s["range_adiabatic_m"], "none: " + _no_range(s))]

    rows = []
    for key, label in (("paper", "the paper's arithmetic, as printed (`supply.paper_range`)"),
                       ("corrected", "corrected, optimised stage means, with the stance's holding charge"),
                       ("as_applied", "corrected, as the valve program applies it (levels + knee holds)"),
                       ("simulated", f"simulated walk, {paper['simulated']['steps']} steps (MuJoCo + ISO 6358 chambers)")):
        d = cells(design, key) if key != "paper" else ["", "", ""]
        rows.append([label, *cells(paper, key), *d])
    return table(["count", "paper's robot: gas per step", "step (m)", "range (m)", "closed-gait design: gas per step",
                  "step (m)", "range (m)"], rows)


def _no_range(walk: dict) -> str:
    return "too short a step" if walk["distance_m"] > 0 else "backwards"


def long_walks(paper: dict, design: dict) -> str:
    """The 100-step walks and the walks until the bottle is empty (``phr walk --steps 100 --json``,
    ``phr walk --until-empty --json``; each dict holds ``walk100`` and ``until_empty``)."""
    rows = []
    for name, w in (("paper's robot", paper), ("closed-gait design", design)):
        for key, label in (("walk100", "100 steps"), ("until_empty", "until the bottle reaches the regulator's floor")):
            d = w[key]
            empty = d["bottle_empty"] if key == "until_empty" else {}
            iso, ad = empty.get("isothermal"), empty.get("adiabatic")
            if key == "until_empty":
                dist = f'**{iso["distance_m"]:.1f}** ({ad["distance_m"]:.1f})'
                steps = f'{iso["steps"]:.1f} ({ad["steps"]:.1f})'
            else:
                dist, steps = f'{d["distance_m"]:.2f}', f'{d["steps"]}'
            rows.append([name, label, steps, dist, f'{1e3 * min(d["step_displacement_m"]):+.0f}',
                         f'{d["heading_drift_deg"]:.1f}', _g(d["gas_per_step_kg"]),
                         _range_pair(d["range_m"], d["range_adiabatic_m"], "none: " + _no_range(d))])
    return table(["robot", "walk", "steps", "distance (m)", "shortest step (mm)", "heading drift (deg)",
                  "gas per step", "range, isothermal (adiabatic) (m)"], rows)


def walks(named: dict[str, dict]) -> str:
    """10-step walks side by side (``phr walk --steps 10 --json`` of each)."""
    rows = []
    for name, d in named.items():
        rows.append([name, f'{d["distance_m"]:.2f} m', _mm_list(d["step_displacement_m"]), f'{d["heading_drift_deg"]:.1f} deg',
                     f'{d["trunk_drop_mm"]:.0f} mm', f'{d["stance_slip_mm"]:.0f} mm', f'{d["touchdown_speed_m_s"]:.2f} m/s',
                     _g(d["gas_per_step_kg"]), _range_pair(d["range_m"], d["range_adiabatic_m"], "none: " + _no_range(d))])
    return table(["walk", "distance", "steps (mm)", "heading drift", "trunk drop", "stance slip", "touchdown",
                  "gas per step", "range (m)"], rows)


def ways_to_close(named: dict[str, dict]) -> str:
    """Walks side by side by what a designer weighs (``phr cruise --compare``): the push and its
    kinematic step, the step walked, speed, gas per metre, range, the trunk's drop, the slip, the
    roll, and the regulator levels the valve program needs (one regulator each)."""
    rows = []
    for name, d in named.items():
        step, kin = d["step_length_m"], d["kinematic_step_m"]
        gpm = d["gas_per_m_kg"]
        levels = d["regulators_MPa"]
        rows.append([name, d["push"], f"{1e3 * kin:.1f}", f"{1e3 * step:.1f} ({100 * step / kin:.0f} %)",
                     f"{step / d['step_time_s']:.3f}", "none" if gpm is None else f"{1e3 * gpm:.1f}",
                     _range_pair(d["range_m"], d["range_adiabatic_m"], "none: " + _no_range(d)),
                     f'{d["trunk_drop_mm"]:.0f}', f'{d["stance_slip_mm"]:.0f}', f'{d["max_roll_deg"]:.1f}',
                     f"{len(levels)}: " + ", ".join(f"{x:g}" for x in levels)])
    return table(["walk", "push", "kinematic step (mm)", "step walked (mm, of kinematic)", "speed (m/s)", "gas per metre (g/m)",
                  "range (m)", "trunk drop (mm)", "stance slip (mm)", "roll (deg)", "regulators (MPa)"], rows)


def gas_per_action(paper: dict, design: dict) -> str:
    """Analytic against simulated gas per step, per action (``phr cruise --json``'s ``comparison.gas``)."""

    def levels(g: dict, key: str) -> str:
        a = g["per_action"][key]
        return f'{a["stage_mean_MPa"]:.3f} -> {"/".join(f"{x:.2f}" for x in a["applied_levels_MPa"])}'

    rows = []
    for key, label in ((a.name, a.name.replace("_", " ")) for a in actions.ACTIONS):
        cells = []
        for g in (paper, design):
            a = g["per_action"][key]
            cells += [levels(g, key), f'{1e3 * a["analytic_kg"]:.3f}', f'{1e3 * a["analytic_at_applied_level_kg"]:.3f}',
                      f'{1e3 * a["simulated_kg"]:.3f}']
        rows.append([label, *cells])
    strokes = []
    holds = []
    total = []
    for g in (paper, design):
        strokes += ["", f'**{1e3 * g["analytic_per_step_kg"]:.3f}**', f'**{1e3 * g["analytic_at_applied_levels_per_step_kg"]:.3f}**',
                    f'**{1e3 * g["simulated_strokes_per_step_kg"]:.3f}**']
        holds += [f'knees to {g["knee_hold_MPa"]:.2f} MPa', "-", f'{1e3 * g["analytic_holds_per_step_kg"]:.3f}',
                  f'{1e3 * g["simulated_holds_per_step_kg"]:.3f}']
        total += ["", f'**{1e3 * g["analytic_per_step_kg"]:.3f}**', f'**{1e3 * g["as_applied_per_step_kg"]:.3f}**',
                  f'**{1e3 * g["simulated_per_step_kg"]:.3f}**']
    rows += [["**strokes**", *strokes], ["holds (counted: the landing knees)", *holds], ["**step**", *total]]
    cols = ["pressure (MPa): stage mean -> applied", "at the stage mean", "at the applied level", "simulated"]
    return table(["action", *[f"paper's robot: {c}" for c in cols], *[f"design: {c}" for c in cols]], rows)


def _why(note: str) -> str:
    """A refusal's reason to its first clause, or the stages solved at the edge of their windows."""
    edge = re.findall(r"stage (\d): the paper's tf = [0-9.]+ s lies outside the feasible window", note)
    if edge:
        return f"stage {', '.join(edge)}: the paper's time outside the feasible window, solved at its edge"
    return note.split("; lighten")[0]


def sensitivity_mass(sens: dict) -> str:
    """Range against trunk mass, stage 4 re-optimised (``phr cruise --sensitivity --json``'s ``mass``)."""
    m = sens["mass"]
    rows = [[f"{kg:g}", f'{m["push_mean_Pa"][i] / 1e6:.3f}',
             _range_pair(m["range_isothermal_m"][i], m["range_adiabatic_m"][i], "refused"), _why(m["notes"][i])]
            for i, kg in enumerate(m["mass_kg"])]
    return table(["trunk mass (kg)", "push mean (MPa)", "range, isothermal (adiabatic) (m)", "note"], rows)


def sensitivity_design(sens: dict) -> str:
    """Range against bore, bottle fill and regulator outlet (``phr cruise --sensitivity --json``)."""
    b, s = sens["bore"], sens["supply"]
    rows = [[f"bore {1e3 * d:g} mm (rod 12/32 of it, all stages re-optimised)", f"{means[3] / 1e6:.3f}",
             _range_pair(b["range_isothermal_m"][i], b["range_adiabatic_m"][i], "refused"), _why(b["notes"][i])]
            for i, (d, means) in enumerate(zip(b["bore_m"], b["stage_means_Pa"]))]
    for key, label in (("bottle", "bottle fill"), ("regulator", "regulator outlet")):
        rows += [[f"{label} {x / 1e6:g} MPa", "unchanged",
                  _range_pair(s[f"{key}_range_isothermal_m"][i], s[f"{key}_range_adiabatic_m"][i], "refused"), ""]
                 for i, x in enumerate(s[f"{key}_Pa"])]
    return table(["input", "push mean (MPa)", "range, isothermal (adiabatic) (m)", "note"], rows)


# ---- docs/closed-gait.md ------------------------------------------------------------------------

def variants(rows: list[dict], steps: int = 10) -> str:
    """Design variants walked ``steps`` steps (:func:`analysis.design_variants.walk_row` rows)."""
    return table(["design", f"{steps} steps (m)", "mean step (mm)", "shortest step (mm)", "heading (deg)", "gas per step (g)",
                  "range (m)"],
                 [[r["design"], f'{r["distance_m"]:.2f}', f'{1e3 * r["mean_step_m"]:.0f}', f'{1e3 * r["shortest_step_m"]:.0f}',
                   f'{r["heading_drift_deg"]:.1f}', f'{r["gas_per_step_g"]:.2f}', _f(r["range_m"], 1, "-")] for r in rows])


def design_check(checks: dict[str, dict]) -> str:
    """``phr check --json`` of each robot: pivots, the deepest overlap, the clearance between legs."""
    rows = []
    for name, c in checks.items():
        worst = max(c["pivots"], key=lambda p: max(p["beyond_length_mm"], p["beyond_height_mm"]))
        beyond = max(worst["beyond_length_mm"], worst["beyond_height_mm"])
        deep, legs = c["deepest_overlap"], c["leg_clearance"]
        rows.append([name, "passes" if c["passed"] else "fails",
                     f'{sum(p["inside"] for p in c["pivots"])} of {len(c["pivots"])} inside; worst {worst["pivot"]} {beyond:+.1f} mm',
                     f'{deep["parts"][0]} / {deep["parts"][1]}: {deep["distance_mm"]:.1f} mm',
                     f'{legs["parts"][0]} / {legs["parts"][1]}: {legs["distance_mm"]:.0f} mm'])
    return table(["robot", "check", "pivots (beyond the trunk's outline: + outside)", "closest parts not meant to touch",
                  "closest parts of two legs"], rows)


def design_gas(cruise_out: dict) -> str:
    """The design's gas and range counted three ways (``phr cruise --params closed_gait --json``)."""
    k, a, s = cruise_out["corrected"], cruise_out["corrected"]["as_applied"], cruise_out["simulated"]
    means = ", ".join(f"{x:.3f}" for x in k["stage_pressures_MPa"])
    return table(["count", "gas per step", "range, isothermal (m)", "range, adiabatic (m)"], [
        [f'corrected count at the optimised stage means ({means} MPa), {1e3 * k["step_length_m"]:.1f} mm step, '
         f'with the stance\'s holding charge', _g(k["gas_per_step_kg"]), f'{k["range_m"]:.1f}', f'{k["range_adiabatic_m"]:.1f}'],
        ["the same at the valve's applied levels plus the knees' holding charge", _g(a["gas_per_step_kg"]),
         f'{a["range_m"]:.1f}', f'{a["range_adiabatic_m"]:.1f}'],
        [f'simulated walk, {s["steps"]} steps, {s["distance_m"]:.3f} m', _g(s["gas_per_step_kg"]), f'**{_f(s["range_m"], 1)}**',
         _f(s["range_adiabatic_m"], 1)],
    ])


def design_run(run: dict) -> str:
    """``phr run --json`` (stages and gait) as a table."""
    rows = []
    for st in run["stages"]:
        rep = st["replay"]
        rows.append([f'{st["stage"]} {actions.action(st["stage"]).title}', f'{st["tf_s"]:.3f}', f'{st["p_mean_MPa"]:.3f}',
                     f'{rep["theta_end_error_deg"]:+.2f} of {rep["range_deg"]:.1f}',
                     f'{100 * abs(rep["theta_end_error_deg"]) / rep["range_deg"]:.1f} %', "yes" if rep["passes"] else "no"])
    g = run["gait"]
    rows.append([f'gait, {g["steps"]} steps', "", "",
                 f'{g["distance_m"]:.3f} m, heading drift {g["heading_drift_deg"]:.2f} deg, trunk drop {g["trunk_drop_mm"]:.0f} mm, '
                 f'touchdown {g["touchdown_speed_m_s"]:.2f} m/s', "", ""])
    return table(["stage", "time (s)", "mean pressure (MPa)", "twin's end against the optimiser (deg)", "of range", "passes"], rows)


def valve_run(valve: dict) -> str:
    """Each robot's valve-true gait (``phr run --json``): per stage the setting, the largest
    difference between the twin and the prediction over the stroke, and the gas drawn."""
    names = list(valve)
    rows = []
    for n in (1, 2, 3, 4):
        row = [f"{n} {actions.action(n).title}"]
        for name in names:
            st, rep = valve[name]["stages"][n - 1], valve[name]["stages"][n - 1]["replay"]
            row.append(f'{st["program"]["regulators_MPa"][0]:.3f} MPa, {rep["max_error_deg"]:.3f} of {rep["range_deg"]:.2f} deg '
                       f'({100 * rep["max_error_deg"] / rep["range_deg"]:.2f} %), {1e6 * rep["gas_kg"]:.1f} / '
                       f'{1e6 * st["gas_kg"]:.1f} mg')
        rows.append(row)
    return table(["stage"] + [f"{name}: setting, largest difference, gas twin / predicted" for name in names], rows)


def valve_gas(shaped: dict[str, dict], valve: dict[str, dict]) -> str:
    """10-step walks of each robot on the paper's shaped programs and on the valve-true gait, side
    by side (``phr walk --steps 10 --json`` and ``--formulation paper``)."""
    rows = []
    for name in shaped:
        base = shaped[name]["gas_per_m_kg"]
        for kind, d in (("shaped", shaped[name]), ("valve-true", valve[name]["walk"])):
            change = "" if kind == "shaped" else f"{100 * (d['gas_per_m_kg'] / base - 1):+.1f} %"
            predicted = d.get("gas_predicted_per_step_kg")
            rows.append([name, kind, " / ".join(f"{x:.3g}" for x in d["regulators_MPa"]), f'{d["distance_m"]:.3f}',
                         f'{1e3 * d["gas_per_step_kg"]:.3f}', f'{1e3 * d["gas_per_m_kg"]:.2f}', change,
                         _range_pair(d["range_m"], d["range_adiabatic_m"], "none"),
                         "" if predicted is None or math.isnan(predicted) else
                         f'{1e3 * d["gas_per_step_steady_kg"]:.3f} / {1e3 * predicted:.3f}'])
    return table(["robot", "program", "regulators (MPa)", "distance (m)", "g per step", "g per m", "g per m against shaped",
                  "range (m)", "g per steady step, twin / predicted"], rows)


#: How each block's body is made from the inputs (:func:`cheap_inputs`, :func:`long_inputs`).
RENDER: dict[tuple[str, str], Callable[[dict], str]] = {
    ("docs/cruising.md", "corrections"): lambda i: corrections(i["corrections"]),
    ("docs/cruising.md", "sensitivity-fixed"): lambda i: sensitivity_fixed(params=i["params"]),
    ("docs/cruising.md", "ranges"): lambda i: ranges(i["cruise"]["paper"], i["cruise"]["design"]),
    ("docs/cruising.md", "long-walks"): lambda i: long_walks(i["long"]["paper"], i["long"]["design"]),
    ("docs/cruising.md", "gas-per-action"): lambda i: gas_per_action(i["cruise"]["paper"]["comparison"]["gas"],
                                                                     i["cruise"]["design"]["comparison"]["gas"]),
    ("docs/cruising.md", "sensitivity-mass"): lambda i: sensitivity_mass(i["sensitivity"]),
    ("docs/cruising.md", "sensitivity-design"): lambda i: sensitivity_design(i["sensitivity"]),
    ("docs/closed-gait.md", "walks"): lambda i: walks({"paper's robot": i["cruise"]["paper"]["simulated"],
                                                      "this design (`--params closed_gait`)": i["cruise"]["design"]["simulated"]}),
    ("docs/closed-gait.md", "push"): lambda i: walks({"thigh (knee on its stop, the default)": i["cruise"]["paper"]["simulated"],
                                                     "thigh+knee (coordinated)": i["coordinated"]}),
    ("docs/closed-gait.md", "ways"): lambda i: ways_to_close({"paper's robot, thigh push": i["cruise"]["paper"]["simulated"],
                                                             "paper's robot, coordinated push": i["coordinated"],
                                                             "closed-gait design": i["cruise"]["design"]["simulated"]}),
    ("docs/closed-gait.md", "contributions"): lambda i: variants(i["long"]["contributions"]),
    ("docs/closed-gait.md", "robustness"): lambda i: variants(i["long"]["robustness"]),
    ("docs/closed-gait.md", "design-check"): lambda i: design_check(i["check"]),
    ("docs/closed-gait.md", "design-gas"): lambda i: design_gas(i["cruise"]["design"]),
    ("docs/closed-gait.md", "design-run"): lambda i: design_run(i["design_run"]),
    ("docs/gpm.md", "valve-run"): lambda i: valve_run(i["valve"]),
    ("docs/gpm.md", "valve-gas"): lambda i: valve_gas({"paper's robot": i["cruise"]["paper"]["simulated"],
                                                      "closed-gait design": i["cruise"]["design"]["simulated"]}, i["valve"]),
}


def valve_inputs(*, params) -> dict:
    """A robot's valve-true gait as ``phr run`` and ``phr walk`` give it: each stage with its replay
    on its rig, and a 10-step walk with the gas its program is predicted to draw."""
    from phr_sim.analysis import acceptance, cruise
    from phr_sim.gait import layout
    from phr_sim.optimal.valve_gait import optimise_valve_gait
    from phr_sim.twin import stage as twin_stage

    gait = optimise_valve_gait(params=params)
    stages = [{**r.as_dict(), "replay": acceptance.stage_metrics(twin_stage.stage_replay(r, params=params))}
              for _, r in sorted(gait.stages.items())]
    walk = cruise.walk(gait.stages, 10, params=params, layout=layout.valve_gait_layout(gait, params=params),
                       predict_gas=True)
    return {"gait": {k: v for k, v in gait.as_dict().items() if k != "stages"}, "stages": stages, "walk": walk.as_dict()}


def cheap_inputs(paper_stages: dict, design_stages: dict) -> dict:
    """What the cheap blocks are computed from (seconds: two 10-step walks, the sensitivities, the
    design check, the design's four stage replays and four gait steps, one coordinated walk, and
    both robots' valve-true gaits, their stage replays and a 10-step walk each)."""
    from phr_sim import params as params_mod
    from phr_sim.analysis import acceptance, cruise, design_check as check_mod
    from phr_sim.gait import layout
    from phr_sim.pneumatics import supply
    from phr_sim.twin import stage as twin_stage, walk as twin_walk

    paper, design = params_mod.Params(), params_mod.Params.load("closed_gait")
    levels = layout.valve_levels(list(design_stages.values()), params=design)
    replays = {n: twin_stage.stage_replay(r, params=design, levels=levels) for n, r in design_stages.items()}
    gait = twin_walk.gait_replay(design_stages, 4, params=design, levels=levels)
    coordinated = params_mod.Params.load("coordinated_push")
    return {
        "params": paper,
        "corrections": supply.corrected_range(params=paper),
        "cruise": {"paper": cruise.cruise(params=paper, results=paper_stages),
                   "design": cruise.cruise(params=design, results=design_stages)},
        "sensitivity": cruise.sensitivity(params=paper, results=paper_stages),
        "coordinated": cruise.walk(None, 10, params=coordinated).as_dict(),
        "check": {"paper's robot": check_mod.check(params=paper).as_dict(),
                  "closed-gait design": check_mod.check(params=design).as_dict()},
        "design_run": {"stages": [{**r.as_dict(), "replay": acceptance.stage_metrics(replays[n])}
                                  for n, r in design_stages.items()], "gait": gait.metrics()},
        "valve": {"paper's robot": valve_inputs(params=paper), "closed-gait design": valve_inputs(params=design)},
    }


#: What of a 10-step walk the fingerprint reads: the physics (new output fields leave it alone).
_WALK_KEYS = ("distance_m", "step_displacement_m", "heading_drift_deg", "gas_kg", "gas_by_kind_per_step_kg",
              "gas_account_kg", "trunk_drop_mm", "stance_slip_mm", "touchdown_speed_m_s", "max_roll_deg", "max_pitch_deg")


def long_fingerprint(inputs: dict) -> str:
    """The fingerprint a long block carries: both robots' parameters and their 10-step walks."""
    from phr_sim import params as params_mod

    walks_ = [inputs["cruise"][k]["simulated"] for k in ("paper", "design")]
    keep = [{k: w[k] for k in _WALK_KEYS} for w in walks_]
    return fingerprint(params_mod.as_dict(params_mod.Params()), params_mod.as_dict(params_mod.Params.load("closed_gait")), keep)


def long_inputs(paper_stages: dict, design_stages: dict) -> dict:
    """What the long blocks are computed from (minutes): 100-step walks and walks until the bottle
    is empty of both robots, the design's variants and its robustness cases."""
    from phr_sim import params as params_mod
    from phr_sim.analysis import cruise, design_variants

    out = {}
    for key, p, st in (("paper", params_mod.Params(), paper_stages),
                       ("design", params_mod.Params.load("closed_gait"), design_stages)):
        out[key] = {"walk100": cruise.walk(st, 100, params=p).as_dict(),
                    "until_empty": cruise.walk(st, cruise.STEPS_RANGE[1], params=p, until_empty=True).as_dict()}
    design = design_variants.design_table()
    out["contributions"] = [design_variants.walk_row(n, t) for n, t in design_variants.variants(design).items()]
    out["robustness"] = [design_variants.walk_row(n, t, chamber=c)
                         for n, (t, c) in design_variants.robustness_cases(design).items()]
    return out


def regenerate(root: Path, inputs: dict, *, long: bool) -> list[str]:
    """Rewrite every block (only the cheap ones unless ``long``) under ``root``; the pages changed."""
    digest = long_fingerprint(inputs)
    changed = []
    for page in sorted({b.page for b in BLOCKS}):
        path = root / page
        text = path.read_text(encoding="utf-8")
        new = text
        for b in (b for b in BLOCKS if b.page == page and (long or not b.long)):
            new = write_block(new, b.name, RENDER[(b.page, b.name)](inputs), digest if b.long else None)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(page)
    return changed


def stale(root: Path, inputs: dict) -> list[str]:
    """Every block under ``root`` that differs from ``inputs`` (cheap blocks by their text, long
    ones by their fingerprint), one line each."""
    digest = long_fingerprint(inputs)
    out = []
    for b in BLOCKS:
        body, have = read_block((root / b.page).read_text(encoding="utf-8"), b.name)
        if b.long and have != digest:
            out.append(f"{b.page}: {b.name} was computed from other inputs ({have} against {digest})")
        elif not b.long and body != RENDER[(b.page, b.name)](inputs):
            out.append(f"{b.page}: {b.name} differs from a fresh computation")
    return out
