"""The numbers the README and docs quote from a run, computed again: a test fails when one goes stale.

Each entry names the file, the sentence the number stands in (a regular expression whose groups
are the printed numbers) and what computes it; a printed number matches when it is the computed
one rounded to the digits it shows (half a unit of its last digit). The computations are the cheap
ones (the session's optimised stages, a 4-step gait, a 10-step walk of the closed-gait design, the
supply count's constants); the tables of docs/cruising.md and docs/closed-gait.md are checked whole
by tests/report/test_doc_tables.py, docs/reproduction.md by tests/report/test_paper_report.py.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from phr_sim.gait import layout as gait_layout
from phr_sim.params import Params
from phr_sim.pneumatics import supply
from phr_sim.twin import walk

ROOT = Path(__file__).resolve().parents[1]
P = Params()


def printed(path: str, pattern: str) -> tuple[str, ...]:
    """The numbers ``pattern``'s groups match in ``path`` (exactly one match)."""
    text = (ROOT / path).read_text(encoding="utf-8")
    found = re.findall(pattern, text)
    assert len(found) == 1, f"{path}: {len(found)} matches of {pattern!r} (reworded? update this test)"
    return found[0] if isinstance(found[0], tuple) else (found[0],)


def matches(text: str, value: float) -> bool:
    """``text`` is ``value`` rounded to the digits ``text`` shows."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(float(text) - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9)


@pytest.fixture(scope="module")
def valve_gait():
    """``phr run``'s valve-true gait (its default) and its step's layout."""
    from phr_sim.optimal.valve_gait import optimise_valve_gait

    gait = optimise_valve_gait(params=P)  # solved for the docs' inputs already: kept in process
    return gait, gait_layout.valve_gait_layout(gait, params=P)


@pytest.fixture(scope="module")
def valve_run(doc_inputs, valve_gait):
    """``phr run``'s valve-true gait: the program and each stage replayed on its rig (the docs'
    tables' inputs), and the four steps of gait."""
    gait, lay = valve_gait
    return doc_inputs["valve"]["paper's robot"], walk.gait_replay(gait.stages, 4, params=P, layout=lay)


@pytest.fixture(scope="module")
def design_walk(doc_inputs):
    """``phr walk --steps 10 --params closed_gait --formulation paper --json`` (the walk the docs' tables read)."""
    return doc_inputs["cruise"]["design"]["simulated"]


@pytest.fixture(scope="module")
def design_valve_walk(doc_inputs):
    """``phr walk --steps 10 --params closed_gait --json``: the design's valve-true gait (the default)."""
    return doc_inputs["valve"]["closed-gait design"]["walk"]


@pytest.fixture(scope="module")
def paper_replays(paper_stages):
    """``phr run --formulation paper``'s stage replays: each stage on its rig at the levels of all four stages."""
    from phr_sim.twin import stage as twin_stage

    levels = gait_layout.valve_levels(list(paper_stages.values()), params=P)
    return {n: twin_stage.stage_replay(r, params=P, levels=levels) for n, r in paper_stages.items()}


def test_readme_run_table_is_the_valve_program_and_its_replays(valve_run):
    run, _ = valve_run
    gait = run["gait"]
    replays = {s["stage"]: s["replay"] for s in run["stages"]}
    (regs, gas) = printed("README.md", r"valve-true program: regulators ([0-9./ ]+) MPa, ([0-9.]+) g of gas per step")
    assert [float(x) for x in regs.split(" / ")] == pytest.approx(gait["regulators_MPa"], abs=5e-5)
    assert matches(gas, gait["gas_per_step_g"])
    for r in run["stages"]:
        n = r["stage"]
        level, end, t_pred, t_twin, err, rng, ok = printed(
            "README.md", rf"\n{n}      \w+  yes       ([0-9.]+) +([0-9.]+) +([0-9.]+) +([0-9.]+) +([0-9.]+) +([0-9.]+) +(yes|no) ")
        rep = replays[n]
        assert matches(level, r["program"]["regulators_MPa"][0]) and matches(end, r["tf_s"]), (n, level, end)
        assert matches(t_pred, rep["t_stop_predicted_s"]) and matches(t_twin, rep["t_stop_s"]), (n, t_pred, t_twin)
        assert matches(err, rep["max_error_deg"]) and matches(rng, rep["range_deg"]), (n, err, rng)
        assert (ok == "yes") == rep["passes"]  # acceptance.replay_passes, in stage_metrics
    off, stage = printed("README.md", r"verdict: stages FAIL \(largest difference over the stroke ([0-9.]+) % \(stage ([0-9])\)")
    rep = replays[int(stage)]
    assert matches(off, 100 * rep["max_error_deg"] / rep["range_deg"])
    (swing,) = printed("README.md", r"the swing stages agree with the prediction within ([0-9.]+) % of their range")
    assert max(replays[n]["max_error_deg"] / replays[n]["range_deg"] for n in (1, 2, 3)) <= float(swing) / 100
    (push,) = printed("README.md", r"The push \(stage 4\) is off by ([0-9.]+) %")
    assert push == off


def test_readme_quotes_the_gas_predicted_for_phr_runs_gait(valve_gait, valve_run):
    """The line after the gait's: the optimiser's model's gas for the same four steps from home
    (:func:`phr_sim.gait.gas.predicted_gas_by_step`, as the pipeline counts it) against the twin's."""
    from phr_sim.gait.gas import predicted_gas_by_step

    gait, lay = valve_gait
    predicted = sum(predicted_gas_by_step(gait.stages, lay, params=P, steps=4, start="home"))
    gas, off = printed("README.md", r"gait: gas predicted ([0-9.]+) g by the optimiser's model for the same 4 steps from home, "
                                    r"(-?[0-9.]+) % against the twin's")
    assert matches(gas, 1e3 * predicted) and matches(off, 100 * (predicted / valve_run[1].gas_kg - 1.0))


def test_readme_quotes_the_reproductions_stage_3(paper_replays):
    (prose,) = printed("README.md", r"whose stage 3 ends ([0-9.]+) % of its range from the optimiser's angle")
    rep = paper_replays[3]
    assert matches(prose, 100 * abs(rep.theta_end_error_deg) / rep.range_deg)


def test_readme_and_twin_md_quote_phr_runs_gait(valve_run):
    m = valve_run[1].metrics()
    dist, heading, lateral, drop, touchdown, gas = printed(
        "README.md", r"gait: 4 steps, ([0-9.]+) m, heading drift (-?[0-9.]+) deg, lateral (-?[0-9.]+) mm, "
                     r"trunk drop ([0-9.]+) mm, touchdown ([0-9.]+) m/s, gas ([0-9.]+) g")
    assert matches(dist, m["distance_m"]) and matches(heading, m["heading_drift_deg"])
    assert matches(lateral, 1e3 * m["lateral_drift_m"]) and matches(drop, m["trunk_drop_mm"])
    assert matches(touchdown, m["touchdown_speed_m_s"]) and matches(gas, 1e3 * m["gas_kg"])
    (roll,) = printed("docs/twin.md", r"roll it at most ([0-9.]+) deg \(`phr run`\)")
    assert matches(roll, m["roll_max_deg"])
    (walked,) = printed("docs/twin.md", r"`phr run` walks its four steps from home \(([0-9.]+) m\)")
    assert matches(walked, m["distance_m"])


@pytest.mark.xdist_group("docs")
def test_readme_quotes_the_design_walk(design_walk, design_valve_walk):
    d = design_valve_walk
    dist, lo, hi, heading, gas, regs = printed(
        "README.md", r"walks ([0-9.]+) m in 10 steps \(every step ([0-9]+)-([0-9]+) mm, heading drift (-?[0-9.]+) deg\) "
                     r"on ([0-9.]+) g of nitrogen a\nstep, the valve-true program on ([0-9]) regulators")
    steps_mm = [1e3 * s for s in d["step_displacement_m"]]
    assert matches(dist, d["distance_m"]) and matches(heading, d["heading_drift_deg"])
    assert matches(lo, min(steps_mm)) and matches(hi, max(steps_mm)) and matches(gas, 1e3 * d["gas_per_step_kg"])
    assert int(regs) == len(d["regulators_MPa"])
    dist, gas = printed("README.md", r"with\s+`--formulation paper`, the paper's pressures shaped through the valve, ([0-9.]+) m on\s+([0-9.]+) g")
    assert matches(dist, design_walk["distance_m"]) and matches(gas, 1e3 * design_walk["gas_per_step_kg"])


def test_readme_quotes_the_corrected_range(paper_stages):
    means = tuple(paper_stages[n].mean_pressure_Pa for n in (1, 2, 3, 4))
    cr = supply.corrected_range(means, supply.push_step_length(params=P), params=P)
    iso, adiab = printed("README.md", r"bring the range from 600 m to ([0-9]+) m \(([0-9]+) m for an adiabatic bottle")
    assert matches(iso, cr.line("mass_isothermal").range_m) and matches(adiab, cr.line("mass_adiabatic").range_m)
    assert cr.line("stance_hold").range_m < cr.line("dead_volume").range_m  # the holding charge is counted


def test_cruising_md_quotes_the_supply_count():
    """The constants docs/cruising.md's list of corrections quotes, from ``supply``'s functions."""
    from phr_sim.robot import statics

    cr = supply.corrected_range(params=P)
    b = cr.budget
    (swept,) = printed("docs/cruising.md", r"one swept volume is\n   \(pi/4\) \(32 mm\)\^2 x 50 mm = ([0-9.]+) L")
    assert matches(swept, 1e3 * supply.swept_volume("cap", params=P))
    (annulus,) = printed("docs/cruising.md", r"sweeps\n   ([0-9.]+) L instead of")
    assert matches(annulus, 1e3 * supply.swept_volume("rod", params=P))
    (units,) = printed("docs/cruising.md", r"1.85 MPa x 0.0402 L =\n   ([0-9.]+) MPa L, not 0.04")
    assert matches(units, cr.line("units").gas_per_step_MPa_L)
    (cyl,) = printed("docs/cruising.md", r"0.5 x 0.0346\) = ([0-9.]+) MPa L")
    assert matches(cyl, cr.line("all_cylinders").gas_per_step_MPa_L)
    (usable,) = printed("docs/cruising.md", r"Usable: 8 L x \(15.101 - 1.301\) MPa = ([0-9.]+) MPa L")
    assert matches(usable, cr.line("regulator_floor").bottle_MPa_L)
    pv, g = printed("docs/cruising.md", r"([0-9.]+) MPa L = ([0-9.]+) g per step")
    assert matches(pv, cr.line("dead_volume").gas_per_step_MPa_L) and matches(g, 1e3 * cr.line("dead_volume").gas_per_step_kg)
    (need,) = printed("docs/cruising.md", r"weight, is ([0-9.]+) MPa on the paper's robot")
    assert matches(need, statics.stance_knee_need_Pa(params=P) / 1e6)
    m0, left, usable_iso = printed("docs/cruising.md", r"m0 = 15.101 MPa x 8 L / \(R T\) = ([0-9.]+) kg; at the 1.301 MPa floor an "
                                                      r"isothermal bottle\n   keeps ([0-9.]+) kg: ([0-9.]+) kg usable")
    assert matches(m0, b.m0_kg) and matches(left, b.left_isothermal_kg) and matches(usable_iso, b.usable_isothermal_kg)
    left_ad, usable_ad = printed("docs/cruising.md", r"= ([0-9.]+) kg, ([0-9.]+) kg usable\. A real discharge")
    assert matches(left_ad, b.left_adiabatic_kg) and matches(usable_ad, b.usable_adiabatic_kg)
    (step,) = printed("docs/cruising.md", r"The body advances by one push per step: ([0-9.]+) m")
    assert matches(step, supply.push_step_length(params=P))


@pytest.fixture(scope="module")
def robustness_studies():
    """Each robot's study: its spec, its stored sweep table and its nominal walk (run now)."""
    from phr_sim.analysis import robustness, sweep

    out = {}
    for robot, stem in {**robustness.ROBOTS, **robustness.CONTROLS}.items():
        spec = sweep.load_spec(ROOT / "docs" / "studies" / f"{stem}.toml")
        out[robot] = spec, robustness.read_table(ROOT / "docs" / "studies" / f"{stem}.parquet"), robustness.nominal(spec)
    return out


def test_robustness_md_prints_the_tables_of_the_stored_sweeps(robustness_studies):
    """docs/robustness.md holds the tables scripts/robustness.py makes of the stored sweeps and the
    nominal walks walked again, to the letter."""
    from phr_sim.analysis import robustness
    from phr_sim.report import robustness_report

    data = {robot: (rows, nom) for robot, (_, rows, nom) in robustness_studies.items()}
    tables = robustness_report.study_tables({r: data[r] for r in robustness.ROBOTS},
                                            {r: data[r] for r in robustness.CONTROLS})
    assert tables in (ROOT / "docs" / "robustness.md").read_text(encoding="utf-8")


def test_the_stored_sweeps_are_the_specs_cases_walked_by_this_code(robustness_studies):
    """Each stored table holds its spec's cases (every input, the seeds included, as the spec draws
    them), and two of its cases walked again give their rows (1e-9 relative: the same arithmetic)."""
    from phr_sim.analysis import sweep
    from phr_sim.optimal.stages import optimise_gait

    for spec, rows, _ in robustness_studies.values():
        keys = [k for k, _ in spec.grid + spec.random]
        assert [{k: r[k] for k in keys} for r in rows] == sweep.cases(spec)
        base = sweep.base_params(spec)
        stages = optimise_gait(base)
        for row in rows[:2]:
            again = sweep.walk_case(stages, spec.steps, spec.chamber, params=sweep.case_params(base, {k: row[k] for k in keys}),
                                    plan=base)
            for k, v in again.items():
                if k != "wall_s":
                    assert v == (pytest.approx(row[k], rel=1e-9) if isinstance(v, float) else row[k]), k


def test_gpm_md_quotes_the_push_without_its_front_leg():
    """docs/gpm.md's table of the push's kinds, the front leg passive: each robot's push level, its
    largest difference against the twin over the stroke and its gas (twin / predicted)."""
    from phr_sim.optimal import valve_stage
    from phr_sim.twin import stage as twin_stage

    quoted = printed("docs/gpm.md", r"\| the front leg passive \| ([0-9.]+) MPa on two, ([0-9.]+) %, ([0-9.]+) / ([0-9.]+) mg "
                                    r"\([^|]*\) \| ([0-9.]+) MPa on two, ([0-9.]+) %, ([0-9.]+) / ([0-9.]+) mg \|")
    for k, p in enumerate((P, Params.load("closed_gait"))):
        res = valve_stage.optimise_valve(4, params=p, passive=("f",))
        rep = twin_stage.stage_replay(res, params=p)
        level, off, twin, predicted = quoted[4 * k:4 * k + 4]
        assert matches(level, res.driving_action().level_Pa / 1e6) and matches(off, 100 * rep.max_error_deg / rep.range_deg)
        assert matches(twin, 1e6 * rep.gas_kg) and matches(predicted, 1e6 * res.gas_kg)


def test_gpm_md_quotes_the_paper_robots_gait_on_two_regulators():
    """Two regulators cannot serve the paper's robot: on the valve's minimum and the push's level
    the thigh swing, at the push's level, hits its stop faster than ``[gait] max_impact_m_s``, as
    docs/gpm.md quotes the search's reason (``phr optimise --formulation valve --gait
    --regulators 2``)."""
    from phr_sim.optimal.valve_gait import optimise_valve_gait

    (speed,) = printed("docs/gpm.md", r"on 0.15 / 0.794 the thigh swing,\s+at 0.794, hits its stop at ([0-9.]+) m/s")
    gait = optimise_valve_gait(params=P, regulators=2)
    assert not gait.feasible
    assert f"[0.15, 0.794] MPa: stage 2: at 0.794 MPa the rod reaches its stop at {speed} m/s" in gait.reason
