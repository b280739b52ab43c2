"""The gait's valve program (phr_sim.optimal.valve_gait): the four valve-true stages on shared
regulators, the settings and the stage-to-setting choice searched exactly."""

from __future__ import annotations

import pytest

from phr_sim.optimal import valve_gait as vg
from phr_sim.optimal import valve_stage as vs
from phr_sim.params import DEFAULT
from phr_sim.robot.statics import tripod_holds


@pytest.fixture(scope="module")
def three():
    return vg.optimise_valve_gait(regulators=3)


def test_three_regulators_serve_every_stage_and_hold(three):
    """On the paper's robot three settings serve the gait (``[valve] regulators``): the valve's
    0.15 MPa minimum for the shank lower and the thigh holds, the knees' 0.56 MPa hold, which the
    shank lift (from that charged knee cap) and the thigh swing share, and the push's own level,
    about 0.79 MPa, its front leg passive (every leg pushing, its front foot would lift:
    valve_gait.push_of). Every action of every stage lasts at least the valve's 0.1 s, each stage
    starts from the charge the gait leaves in its braking chamber and is solved at its setting, each
    hold is served at or above its need, and the step's gas is the stages' and the landing knees'
    charge to their hold."""
    g = three
    assert g.feasible and len(g.regulators_Pa) == 3 and g.stages[4].passive == ("f",)
    assert g.regulators_Pa[0] == pytest.approx(0.15e6, rel=1e-5) and g.regulators_Pa[1] == pytest.approx(0.56e6)
    assert g.regulators_Pa[2] == pytest.approx(g.stages[4].driving_action().level_Pa) and 0.7e6 < g.regulators_Pa[2] < 0.8e6
    assert [g.stage_regulator[k] for k in (1, 2, 3, 4)] == [1, 1, 0, 2]
    for k, r in g.stages.items():
        assert r.feasible and r.program.dwell_ok()
        assert r.program.regulators_Pa[0] == pytest.approx(g.regulators_Pa[g.stage_regulator[k]], rel=1e-5)
    assert [g.stages[k].brake_start_Pa for k in (1, 2, 3, 4)] == pytest.approx([0.56e6, 0.15e6, 0.15e6, 0.15e6], rel=1e-5)
    needs = vg.stance_holds(g.stages[4])
    assert set(g.holds_Pa) == set(needs) and all(g.holds_Pa[c] >= p - 1.0 for c, p in needs.items())
    charge = vg.knee_charge_kg(g.stages[3].state(g.stages[3].tf_s)[:, 0], g.holds_Pa["lf_shank_cap"])
    assert charge > 0.1 * g.gas_per_step_kg
    assert g.gas_per_step_kg == pytest.approx(vg.step_gas_kg(g.stages) + charge)


def test_more_regulators_never_cost_more_and_fewer_are_shown_infeasible(three):
    """A fourth setting gives the shank lift and the thigh swing their own 0.20 MPa: less gas. Two
    cannot serve the paper's robot: the thigh swing needs 0.169 MPa against its rod's 0.15 MPa
    hold, and the next setting, the push's, swings it onto its stop faster than [gait]
    max_impact_m_s; one cannot either (the push from thigh caps held at its own level does not
    arrive). Shown by the simulated strokes, and the reasons say so."""
    four = vg.optimise_valve_gait(regulators=4)
    assert four.feasible and len(four.regulators_Pa) == 4
    assert four.gas_per_step_kg <= three.gas_per_step_kg * (1.0 + 1e-9)
    for n, why in ((2, "max_impact_m_s"), (1, "does not reach its stop")):
        fewer = vg.optimise_valve_gait(regulators=n)
        assert not fewer.feasible and why in fewer.reason and "simulated" in fewer.reason
    assert vs.level_fault(2, 0.794e6)


def test_user_settings_are_used_as_they_are(three):
    """``levels_Pa`` fixes the settings: the optimum's own set reproduces it; a set whose knees'
    hold falls to the push's setting is served at that cost; a set without a setting for the push
    is refused with what it needs."""
    same = vg.optimise_valve_gait(levels_Pa=three.regulators_Pa)
    assert same.feasible and same.regulators_Pa == three.regulators_Pa
    assert same.gas_per_step_kg == pytest.approx(three.gas_per_step_kg, rel=1e-9)
    top = three.regulators_Pa[2]
    high = vg.optimise_valve_gait(levels_Pa=(0.15e6, 0.5e6, top))
    assert high.feasible and high.holds_Pa["lf_shank_cap"] == pytest.approx(top)
    assert high.gas_per_step_kg > three.gas_per_step_kg
    low = vg.optimise_valve_gait(levels_Pa=(0.15e6, 0.5e6, 0.7e6))
    assert not low.feasible and "stage 4 needs 0.794 MPa" in low.reason


def test_regulator_count_and_the_push_are_checked():
    from phr_sim.params import Params

    with pytest.raises(vg.ParameterError, match="regulators"):
        vg.optimise_valve_gait(params=DEFAULT, regulators=0)
    with pytest.raises(vg.ParameterError, match="give their number or their settings, not both"):
        vg.optimise_valve_gait(params=DEFAULT, regulators=2, levels_Pa=(0.15e6, 0.55e6))
    with pytest.raises(vg.ParameterError, match="outside the valve's range"):
        vg.optimise_valve_gait(params=DEFAULT, levels_Pa=(0.15e6, 0.9e6))
    with pytest.raises(vg.ParameterError, match="pushes with the thigh alone"):
        vg.optimise_valve_gait(params=Params.load("coordinated_push"))


def test_fixed_settings_come_rising_and_distinct():
    """Settings within a pascal of each other are one regulator (the highest of them); the order given does not matter."""
    assert vg.check_levels((0.55e6, 0.15e6, 0.15e6 + 0.5)) == (0.15e6 + 0.5, 0.55e6)


def test_a_push_on_its_time_budget_passes_its_own_simulated_check():
    """A stage solved with its level free ends its stroke on its time budget; the simulated check
    of the same level, run again where a hold differs by a fraction of a pascal, agrees with the
    NLP's arrival to about 5e-5 and so allows the budget CHECK_RTOL more (the closed-gait design
    with a 35 kg trunk: its push at 0.224 MPa arrives at 0.70003 s in the simulation, 0.7 in the
    NLP; the gait was refused as infeasible before)."""
    from dataclasses import replace

    from phr_sim.params import Params

    base = Params.load("closed_gait")
    heavy = replace(base, trunk=replace(base.trunk, mass_kg=35.0))
    push = vs.optimise_valve(4, params=heavy)
    assert push.feasible and push.t_stop_s == pytest.approx(heavy.gait.stage_times_s[3], abs=1e-6)
    assert vs.level_fault(4, push.program.regulators_Pa[0], params=heavy) == ""
    assert vg.optimise_valve_gait(params=heavy).feasible


def test_the_knees_hold_through_the_push():
    """The stance knees' hold (valve_gait.stance_holds): the tripod rule (statics.tripod_holds,
    1.5 times the static need of a foot carrying half the weight: 0.55 MPa on both robots), raised
    to the push's own need over its predicted stroke where that is more (the paper's robot's
    passive-front push: 0.555 MPa on its middle foot at its peak, so 0.56); the same on every knee;
    the thigh caps at the valve's minimum, as the rule has them."""
    from phr_sim.params import Params

    for p, push_need, hold in ((DEFAULT, 0.555e6, 0.56e6), (Params.load("closed_gait"), 0.298e6, 0.55e6)):
        push = vg.push_of(params=p)
        holds = vg.stance_holds(push, params=p)
        rule = tripod_holds(params=p)
        need = vs.push_knee_need_Pa(push, params=p)
        assert need == pytest.approx(push_need, abs=0.002e6)
        assert holds["lf_shank_cap"] == pytest.approx(hold)
        assert max(need, rule["lf_shank_cap"]) <= holds["lf_shank_cap"] < max(need, rule["lf_shank_cap"]) + p.valve.hold_step_Pa
        assert {holds[f"{leg}_shank_cap"] for leg in ("lf", "lm", "lr", "rf", "rm", "rr")} == {hold}
        assert {k: v for k, v in holds.items() if "_thigh_" in k} == {k: v for k, v in rule.items() if "_thigh_" in k and v > 0.0}


def test_the_push_need_is_its_largest_foot_load_on_the_knee():
    """valve_stage.push_knee_need_Pa is the largest knee need (statics.knee_load_N) over the
    push's feet and its predicted stroke, from each foot's floor force (push_foot_forces); the
    knee need of the static loads alone is less (the forward force adds to it)."""
    import numpy as np

    from phr_sim.robot import statics

    push = vg.push_of()
    rig, xs, moving = vs._sampled_push(push, params=DEFAULT)
    forces = vs.push_foot_forces(rig, xs, params=DEFAULT, moving=moving)
    area = DEFAULT.cylinder.cap_area_m2
    by_foot = {leg: float(np.max(-statics.knee_load_N(xs[0], F, N))) / area for leg, (F, N) in forces.items()}
    assert vs.push_knee_need_Pa(push) == pytest.approx(max(by_foot.values()), rel=1e-12)
    assert max(by_foot, key=by_foot.get) == "rm"
    upright = max(float(np.max(-statics.knee_load_N(xs[0], 0.0, N))) for _, N in forces.values()) / area
    assert upright < 0.85 * vs.push_knee_need_Pa(push)


def test_a_push_whose_knees_the_valve_cannot_hold_makes_the_gait_infeasible(monkeypatch):
    """Where the planned push asks more of the knees than the valve's maximum (a stand-in need of
    0.9 MPa here), the gait is infeasible and says so with the need, never a hold above the valve."""
    monkeypatch.setattr(vg, "push_knee_need_Pa", lambda push, params=DEFAULT: 0.9e6)
    with pytest.raises(vg.ParameterError, match="needs more than the valve's maximum pressure"):
        vg.stance_holds(vg.push_of())
    gait = vg.optimise_valve_gait()
    assert not gait.feasible and "holding the stance knees through the push" in gait.reason and "0.900 MPa" in gait.reason
