"""The gait's valve program (phr_sim.optimal.valve_gait): the four valve-true stages on shared
regulators, the settings and the stage-to-setting choice searched exactly."""

from __future__ import annotations

import pytest

from phr_sim.optimal import valve_gait as vg
from phr_sim.optimal import valve_stage as vs
from phr_sim.params import DEFAULT
from phr_sim.robot.statics import tripod_holds


@pytest.fixture(scope="module")
def two():
    return vg.optimise_valve_gait(regulators=2)


def test_two_regulators_serve_every_stage_and_hold(two):
    """On the paper's robot two settings serve the gait: the valve's 0.15 MPa minimum for the
    swing stages and the thigh holds, and the push's own level, about 0.79 MPa: its front leg
    passive (every leg pushing, its front foot would lift: valve_gait.push_of), which the knees'
    0.55 MPa hold shares. Every action of every stage lasts at least the valve's 0.1 s, each
    stage's setting is the one it was solved at, and each hold is served at or above its need."""
    g = two
    assert g.feasible and len(g.regulators_Pa) == 2 and g.stages[4].passive == ("f",)
    assert g.regulators_Pa[0] == pytest.approx(0.15e6, rel=1e-5)
    assert g.regulators_Pa[1] == pytest.approx(g.stages[4].driving_action().level_Pa) and 0.7e6 < g.regulators_Pa[1] < 0.8e6
    assert [g.stage_regulator[k] for k in (1, 2, 3, 4)] == [0, 0, 0, 1]
    for k, r in g.stages.items():
        assert r.feasible and r.program.dwell_ok()
        assert r.program.regulators_Pa[0] == pytest.approx(g.regulators_Pa[g.stage_regulator[k]], rel=1e-5)
    needs = {c: p for c, p in tripod_holds().items() if p > 0.0}
    assert set(g.holds_Pa) == set(needs) and all(g.holds_Pa[c] >= p - 1.0 for c, p in needs.items())
    assert g.gas_per_step_kg == pytest.approx(vg.step_gas_kg(g.stages))


def test_more_regulators_never_cost_more_and_one_is_shown_infeasible(two):
    """A third setting gives the knees their own 0.55 MPa hold instead of the push's level; the
    stages draw no more gas (the two-setting sets are among the three-setting search's
    candidates). One setting must be the push's level, and at it the swing strokes hit their
    stops faster than [gait] max_impact_m_s: infeasible, and the reason says so (shown by the
    simulated stroke)."""
    three = vg.optimise_valve_gait(regulators=3)
    assert three.feasible and len(three.regulators_Pa) == 3
    assert three.gas_per_step_kg <= two.gas_per_step_kg * (1.0 + 1e-9)
    assert three.holds_Pa["lf_shank_cap"] == pytest.approx(0.55e6) and 0.55e6 < two.holds_Pa["lf_shank_cap"]
    one = vg.optimise_valve_gait(regulators=1)
    assert not one.feasible and "max_impact_m_s" in one.reason and "simulated" in one.reason
    assert vs.level_fault(1, 0.55e6)


def test_user_settings_are_used_as_they_are(two):
    """``levels_Pa`` fixes the settings: the optimum's own pair reproduces it; a pair without a
    setting for the knees' hold is refused with what it needs."""
    same = vg.optimise_valve_gait(levels_Pa=two.regulators_Pa)
    assert same.feasible and same.regulators_Pa == two.regulators_Pa
    assert same.gas_per_step_kg == pytest.approx(two.gas_per_step_kg, rel=1e-9)
    low = vg.optimise_valve_gait(levels_Pa=(0.15e6, 0.5e6))
    assert not low.feasible and "hold" in low.reason and "0.550 MPa" in low.reason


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
