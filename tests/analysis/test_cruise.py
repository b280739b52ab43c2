"""Tests of phr_sim.analysis.cruise: the walk's bottle account, the range three ways, the sensitivities."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from phr_sim.analysis import acceptance
from phr_sim.analysis import cruise as analysis_cruise
from phr_sim.errors import ParameterError
from phr_sim.optimal.stages import optimise_gait
from phr_sim.params import Params
from phr_sim.pneumatics import supply as pneumatics_supply
from phr_sim.records import jsonable
from phr_sim.robot.actions import ACTION_NAMES
from phr_sim.twin import walk as twin_walk
from tests import factories

P = Params()
WALK_KEYS = {"steps", "distance_m", "step_length_m", "heading_drift_deg", "gas_kg", "gas_per_m_kg", "range_m"}


@pytest.fixture(scope="module")
def results(paper_stages):
    """optimise_gait(P): the session's four paper stages (test_stages_are_the_sessions checks it)."""
    return paper_stages


def test_stages_are_the_sessions(paper_stages):
    # cruise.stages is stages.optimise(n, params=P) for n = 1..4, all feasible: what the session fixture holds
    own = optimise_gait(P)
    assert set(own) == {1, 2, 3, 4} and all(r.feasible for r in own.values())
    for n, r in own.items():
        assert r.tf_s == paper_stages[n].tf_s and r.mean_pressure_Pa == pytest.approx(paper_stages[n].mean_pressure_Pa, rel=1e-12)


@pytest.fixture(scope="module")
def walk4(results):
    return analysis_cruise.walk(results, 4, params=P)


@pytest.fixture(scope="module")
def cruised(results, walk4):
    return analysis_cruise.cruise(params=P, steps=4, results=results, walk_result=walk4)


# ----- the bottle's account -----


@pytest.mark.xdist_group("cruise_walk4")
def test_mass_balance_bottle_loss_equals_chamber_draws(walk4):
    # The bottle is debited frame by frame, chamber by chamber, with the chambers' draws; its loss
    # must equal the sum of the chambers' own m_drawn at the end to 1e-9 relative (float summation
    # leaves ~1e-13), and what the chambers stored and let go of, from their other accounts.
    total = math.fsum(walk4.gas_by_chamber_kg.values())
    assert walk4.bottle["loss_kg"] == pytest.approx(total, rel=1e-9)
    assert walk4.gas_kg == pytest.approx(total, rel=1e-12)
    assert len(walk4.gas_by_chamber_kg) == 24  # 12 cylinders x 2 chambers
    acc = walk4.gas_account_kg
    assert acc["drawn"] == pytest.approx(total, rel=1e-12)
    assert walk4.balance_rel_error <= 1e-9
    assert walk4.balance_rel_error == analysis_cruise.mass_balance(walk4.bottle["loss_kg"], acc)
    analysis_cruise.check_mass_balance(walk4)
    # every account moved: the paper's robot vents, pushes gas back and draws air in
    assert acc["vented"] > 0.0 and acc["pushed"] > 0.0 and acc["air"] > 0.0
    # the balance leaves the draws out, so it fails when an account is off: gas pushed back
    # credited to the bottle (dropped from the held side), or air drawn in counted as drawn
    assert analysis_cruise.mass_balance(walk4.bottle["loss_kg"], {**acc, "pushed": 0.0}) > 0.1
    assert analysis_cruise.mass_balance(walk4.bottle["loss_kg"] + acc["air"], acc) > 1e-9
    broken = analysis_cruise.WalkResult(**{**walk4.__dict__, "balance_rel_error": 1e-6})
    with pytest.raises(ParameterError):
        analysis_cruise.check_mass_balance(broken)


@pytest.mark.xdist_group("cruise_walk4")
def test_push_back_share_per_step(walk4):
    shares = walk4.push_back_per_step
    assert len(shares) == walk4.steps == 4
    assert all(0.0 < x < 1.0 for x in shares)
    # the walk's share is the steps' draw-weighted mean, within the gas drawn outside whole steps
    assert walk4.push_back_share == pytest.approx(walk4.gas_account_kg["pushed"] / walk4.gas_account_kg["drawn"], rel=1e-12)
    assert min(shares) - 0.02 <= walk4.push_back_share <= max(shares) + 0.02
    d = walk4.as_dict()
    assert d["push_back_share_per_step"] == list(shares) and d["gas_account_kg"]["pushed"] > 0.0
    # push_back_per_step itself: 1 g drawn and 0.25 g pushed back in the first step, 2 g and 1 g in the second
    t = [0.0, 0.5, 1.0]
    assert analysis_cruise.push_back_per_step(t, [0.0, 1.0, 3.0], [0.0, 0.25, 1.25], 0.5, 2) == (0.25, 0.5)


@pytest.mark.xdist_group("cruise_walk4")
def test_bottle_pressure_falls_by_the_drawn_mass(walk4):
    b = walk4.bottle
    # isothermal: p V = m R T with m = m0 - loss
    rt = P.supply.gas_constant_J_kg_K * P.supply.temperature_K
    p_abs = (b["m0_kg"] - b["loss_kg"]) * rt / P.supply.bottle_volume_m3
    assert b["p_end_isothermal_MPa"] == pytest.approx((p_abs - P.supply.atmosphere_Pa) / 1e6, rel=1e-12)
    assert b["p_end_adiabatic_MPa"] < b["p_end_isothermal_MPa"] < P.supply.bottle_pressure_Pa / 1e6


@pytest.mark.xdist_group("cruise_walk4")
def test_walk_is_gait_replay(results, walk4):
    # walk() is walk.gait_replay with a bottle recorder: the same walk, the same gas (1e-12)
    g = twin_walk.gait_replay(results, 4, params=P)
    assert walk4.steps == g.steps == 4
    assert walk4.gas_kg == pytest.approx(g.gas_kg, rel=1e-12)
    assert walk4.distance_m == pytest.approx(g.distance_m, rel=1e-12, abs=1e-12)
    assert walk4.heading_drift_deg == pytest.approx(g.heading_drift_deg, rel=1e-12, abs=1e-12)


# ----- the walk's result -----


@pytest.mark.xdist_group("cruise_walk4")
def test_walk_json_keys_and_range_rule(walk4):
    d = walk4.as_dict()
    assert WALK_KEYS <= set(d)
    json.dumps(jsonable(d))  # serialisable
    assert d["distance_m"] == pytest.approx(sum(d["step_displacement_m"]), rel=1e-12)
    tiny = walk4.distance_m <= 0 or walk4.distance_m / walk4.steps < acceptance.MIN_STEP_FRACTION * walk4.kinematic_step_m
    if tiny:
        assert d["range_m"] is None and d["gas_per_m_kg"] is None and "no range" in d["note"]
    else:
        assert d["range_m"] == pytest.approx(walk4.bottle["usable_isothermal_kg"] / (walk4.gas_kg / walk4.distance_m))
    # the paper's mounting does not close the gait, and the walk says so and where to look
    assert "raises the hips 67 mm" in d["note"] and "phr_sim/designs/closed_gait.toml" in d["note"]


def test_a_walk_past_the_bottles_mass_reports_no_end_pressure(results):
    tiny = factories.robot(bottle_volume_m3=0.01e-3)  # 1.7 g
    r = analysis_cruise.walk(results, 1, params=tiny)
    assert r.bottle["loss_kg"] > r.bottle["m0_kg"] and r.bottle["p_end_isothermal_MPa"] is None
    assert r.bottle_empty["isothermal"]["steps"] < 1.0  # the floor is passed within the first step


@pytest.mark.xdist_group("cruise_walk4")
def test_gas_roles_add_up(walk4):
    # every frame's draw is attributed to one stroke or one hold; the parts sum to the whole (1e-12)
    assert math.fsum(walk4.gas_by_role_kg.values()) == pytest.approx(walk4.gas_per_step_kg, rel=1e-12)
    assert math.fsum(walk4.gas_by_kind_kg.values()) == pytest.approx(walk4.gas_per_step_kg, rel=1e-12)
    assert set(ACTION_NAMES) <= set(walk4.gas_by_role_kg)
    assert all(0.0 <= f <= 1.0 for f in walk4.strokes_at_stop.values())


@pytest.mark.parametrize("bad", [0, 1001, 2.5, True])
def test_walk_refuses_bad_steps(bad):
    with pytest.raises(ParameterError):
        analysis_cruise.walk(None, bad, params=P)


# ----- the range three ways -----


@pytest.mark.xdist_group("cruise_walk4")
def test_paper_range_is_600_m_and_labelled(cruised):
    p = cruised["paper"]
    assert p["range_m"] == 600.0 and p["steps"] == 3000.0 and p["gas_per_step_MPa_L"] == 0.04
    assert "paper's arithmetic" in p["label"] and "paper's arithmetic" in p["text"]


@pytest.mark.xdist_group("cruise_walk4")
def test_corrected_below_paper_and_fed_with_optimised_stages(cruised, results):
    c = cruised["corrected"]
    assert c["range_adiabatic_m"] < c["range_m"] < cruised["paper"]["range_m"]
    # the optimised stage means, not Sec. 7's 0.15/0.5 MPa (the push's time mean is 0.538 MPa)
    assert c["stage_pressures_MPa"] == pytest.approx([m / 1e6 for m in analysis_cruise.stage_means_Pa(results)], rel=1e-12)
    assert c["stage_pressures_MPa"][3] != pytest.approx(0.5, abs=1e-3)
    assert c["step_length_m"] == pytest.approx(pneumatics_supply.push_step_length(params=P), rel=1e-12)
    assert c["range_m"] == pytest.approx(pneumatics_supply.cruising_range(analysis_cruise.stage_means_Pa(results), c["step_length_m"], params=P),
                                         rel=1e-12)
    assert c["corrections"][0]["range_m"] == 600.0 and len(c["corrections"]) == 10  # with stance_hold (issue 17)


@pytest.mark.xdist_group("cruise_walk4")
def test_gas_comparison_explains_a_difference(cruised):
    g = cruised["comparison"]["gas"]
    assert g["analytic_per_step_kg"] == pytest.approx(sum(v["analytic_kg"] for v in g["per_action"].values()), rel=1e-12)
    ratio = g["simulated_per_step_kg"] / g["analytic_per_step_kg"]
    assert g["ratio_simulated_to_analytic"] == pytest.approx(ratio, rel=1e-12)
    # either they agree within 5 % or the difference carries its reasons
    assert abs(ratio - 1) <= 0.05 or len(g["reasons"]) >= 2
    assert g["simulated_strokes_per_step_kg"] + g["simulated_holds_per_step_kg"] == pytest.approx(
        g["simulated_per_step_kg"], rel=1e-9)


# ----- sensitivities -----


def test_range_falls_with_body_mass(results):
    # trunk masses: the default's own (18.744 kg since issue 20: the whole machine 30 kg; it was
    # 30 kg, the last entry, before), then 20, 25, 30 kg; 40 kg cannot be held (issue 17)
    m = analysis_cruise.range_vs_mass([P.trunk.mass_kg, 20.0, 25.0, 30.0], params=P, results=results)
    # the push needs more pressure for more mass, so each step costs more gas
    assert np.all(np.diff(m["push_mean_Pa"]) > 0)
    assert np.all(np.diff(m["range_isothermal_m"]) < 0)
    assert np.all(m["range_adiabatic_m"] < m["range_isothermal_m"])
    # at the default trunk it is the corrected range itself
    assert m["range_isothermal_m"][0] == pytest.approx(
        pneumatics_supply.cruising_range(analysis_cruise.stage_means_Pa(results), None, params=P), rel=1e-9)


def test_range_falls_with_bore_and_rises_with_bottle_pressure(results):
    b = analysis_cruise.range_vs_bore_reoptimised([0.032, 0.036, 0.040], params=P)
    assert np.all(np.diff(b["range_isothermal_m"]) < 0)
    s = analysis_cruise.range_vs_supply(params=P, results=results)
    assert np.all(np.diff(s["bottle_range_isothermal_m"]) > 0)
    assert np.all(np.diff(s["regulator_range_isothermal_m"]) < 0)  # a higher floor leaves more gas behind


def test_walk_writes_mcap(tmp_path, results):
    from phr_sim.records import McapLog, read_mcap
    from phr_sim.records.recorder import TwinRecorder

    path = tmp_path / "w.mcap"
    with McapLog(path) as log:
        w = analysis_cruise.walk(results, 1, params=P, recorder=TwinRecorder(log), files={"mcap": str(path)})
    assert w.files["mcap"] == str(path) and path.stat().st_size > 0
    assert read_mcap(path) is not None
