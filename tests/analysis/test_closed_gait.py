"""The closed-gait design (phr_sim/designs/closed_gait.toml): its geometry closes the gait, and it walks.

The paper's robot cannot close its tripod gait on flat ground (docs/paper-errata.md): the push raises the
body 67 mm. The design file turns the thigh cylinder's trunk pivot so the push arc straddles the
vertical, loads the tripod's feet equally, lengthens the support and slows the push
(docs/closed-gait.md). These tests hold the file to what its comments claim and check the
cruising targets (distance in 10 steps, simulated against analytic range) on it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from phr_sim import params
from phr_sim.analysis import acceptance, cruise
from phr_sim.robot import actions, kinematics, statics
from tests import factories

P = factories.robot(design="closed_gait")  # params.load("closed_gait")
PAPER = params.Params()


def _push_ends(p: params.Params) -> tuple[np.ndarray, np.ndarray]:
    """The stance foot relative to its hip at the start and at the end of a push (m)."""
    retracted, extended = kinematics.angle_range("thigh", params=p)
    knee = kinematics.stance_knee_angle(params=p)
    return kinematics.foot_position(extended, knee, params=p), kinematics.foot_position(retracted, knee, params=p)


def test_the_thigh_pivot_is_the_papers_turned_about_the_hip():
    r_paper, r = np.array(PAPER.thigh_pendulum.r2_m), np.array(P.thigh_pendulum.r2_m)
    assert np.linalg.norm(r) == pytest.approx(np.linalg.norm(r_paper), abs=1e-5)  # same lever, turned
    turn = math.degrees(math.atan2(r[1], r[0]) - math.atan2(r_paper[1], r_paper[0]))
    assert turn == pytest.approx(18.90, abs=0.01)
    assert P.thigh_pendulum.r1_m == PAPER.thigh_pendulum.r1_m and P.shank_pendulum == PAPER.shank_pendulum


def test_the_push_arc_straddles_the_vertical_and_the_gait_closes():
    start, end = _push_ends(P)
    assert start[0] == pytest.approx(-end[0], abs=0.5e-3)  # 103.4 mm ahead, 103.4 mm behind
    assert abs(start[0]) == pytest.approx(0.1034, abs=0.5e-3)
    assert start[1] == pytest.approx(end[1], abs=0.5e-3)  # the body ends a push where it started
    assert statics.landing_time(params=P) < 0.02  # nothing to wait for: the landing tripod meets the ground
    p_start, p_end = _push_ends(PAPER)
    assert p_end[1] - p_start[1] == pytest.approx(-0.067, abs=0.5e-3)  # the paper's mounting: a 67 mm rise


def test_the_tripod_loads_its_feet_equally_at_mid_push():
    # Feet under their hips (mid-push): statics of the three-foot support with the centre of mass
    # over the middle hips. Equal loads need the middle hip as far out as the other two together.
    legs = actions.TRIPOD_A
    hips = np.array([kinematics.hip_position(leg, params=P)[:2] for leg in legs])
    a = np.vstack([np.ones(3), hips[:, 0], hips[:, 1]])
    loads = np.linalg.solve(a, [1.0, P.trunk.com_forward_m, 0.0])
    assert loads == pytest.approx([1 / 3] * 3, abs=1e-12)
    hips_paper = np.array([kinematics.hip_position(leg, params=PAPER)[:2] for leg in legs])
    paper = np.linalg.solve(np.vstack([np.ones(3), hips_paper[:, 0], hips_paper[:, 1]]), [1.0, 0.0, 0.0])
    assert max(paper) == pytest.approx(0.5)  # the paper's rectangle puts half the weight on the middle foot


def test_the_push_is_optimised_at_the_designs_time(closed_gait_stages, paper_stages):
    r = closed_gait_stages[4]  # stages.optimise(4, params=P)
    assert r.feasible and r.tf_s == pytest.approx(0.7) and r.note == ""
    assert paper_stages[4].tf_s == pytest.approx(0.3)  # stages.optimise(4, params=PAPER)


@pytest.fixture(scope="module")
def results(closed_gait_stages):
    """optimise_gait(P): the design's four stages, optimised once for the session."""
    return closed_gait_stages


@pytest.fixture(scope="module")
def walk10(results):
    return cruise.walk(results, 10, params=P)


@pytest.mark.slow
@pytest.mark.xdist_group("closed_gait_walk10")  # one worker walks the 10 steps
def test_ten_steps_walk_1_6_to_2_4_m(walk10):
    # the target: `phr walk --steps 10` walks 1.6-2.4 m. The paper's robot walks 0.8 m (docs/closed-gait.md).
    assert 1.6 <= walk10.distance_m <= 2.4
    assert min(walk10.step_displacement_m) > 0.5 * walk10.kinematic_step_m  # every step, not a lucky few
    assert abs(walk10.heading_drift_deg) < 3.0
    assert walk10.note == "" and walk10.range_m is not None
    assert walk10.balance_rel_error <= 1e-9


@pytest.mark.slow
@pytest.mark.xdist_group("closed_gait_walk10")
def test_simulated_range_agrees_with_the_count_as_applied(results, walk10):
    out = cruise.cruise(params=P, steps=10, results=results, walk_result=walk10)
    cmp = out["comparison"]
    assert cmp["within_20_percent_as_applied"] is True
    assert abs(cmp["range_simulated_to_as_applied"] - 1.0) <= acceptance.RANGE_TOLERANCE
    g = cmp["gas"]
    # the knees' holding charge, counted, against what the simulated holds drew
    assert g["analytic_holds_per_step_kg"] == pytest.approx(g["simulated_holds_per_step_kg"], rel=0.2)
    applied = out["corrected"]["as_applied"]
    assert applied["gas_per_step_kg"] == pytest.approx(applied["strokes_kg"] + applied["holds_kg"], rel=1e-12)
    assert applied["range_m"] < out["corrected"]["range_m"]  # the valve draws more than the optimum


@pytest.mark.slow
def test_walk_until_the_bottle_is_empty_meets_the_extrapolated_range(results):
    # A 0.5 L bottle (79 g usable) empties in about 35 steps: the distance walked to each floor and
    # the range extrapolated from the gas per metre must agree (they measure the same thing).
    small = factories.robot(design="closed_gait", bottle_volume_m3=0.5e-3)
    r = cruise.walk(results, 100, params=small, until_empty=True)
    iso, adiabatic = r.bottle_empty["isothermal"], r.bottle_empty["adiabatic"]
    assert 20 < adiabatic["steps"] < iso["steps"] < r.steps < 100  # stopped at the end of the step
    assert r.steps == math.ceil(iso["steps"])
    assert iso["distance_m"] == pytest.approx(r.range_m, rel=0.05)
    assert adiabatic["distance_m"] == pytest.approx(r.range_adiabatic_m, rel=0.05)
    assert r.bottle["loss_kg"] >= r.bottle["usable_isothermal_kg"] and r.balance_rel_error <= 1e-9


@pytest.mark.slow
def test_a_valve_true_walk_stops_when_the_bottle_is_empty():
    """The valve-true gait's step is not a whole number of 10 ms frames (its actions end where
    the optimiser put them): the walk still stops at the end of the step the bottle ran out in."""
    from phr_sim.gait import layout
    from phr_sim.optimal.valve_gait import optimise_valve_gait

    small = factories.robot(design="closed_gait", bottle_volume_m3=0.5e-3)
    gait = optimise_valve_gait(params=small)
    lay = layout.valve_gait_layout(gait, params=small)
    assert abs(lay.step_s / 0.01 - round(lay.step_s / 0.01)) > 1e-6  # the case in point
    r = cruise.walk(gait.stages, 100, params=small, until_empty=True, layout=lay)
    iso = r.bottle_empty["isothermal"]
    assert iso is not None and r.steps == math.ceil(iso["steps"]) < 100
