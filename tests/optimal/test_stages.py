"""The four gait stages (Sec. 7, phr_sim.optimal.stages): the three formulations, and an independent
integration of each solution with scipy."""

import math

import numpy as np
import pytest

from phr_sim import params
from phr_sim.errors import ParameterError
from phr_sim.optimal import stages
from phr_sim.robot import strokes

PMIN, PMAX = 0.15e6, 0.8e6


@pytest.mark.parametrize("number", [1, 2, 3, 4])
def test_paper_formulation_reaches_the_stop_and_replays(paper_stages, number):
    r = paper_stages[number]  # stages.optimise(number), solved once for the session
    assert r.feasible
    st = r.stage
    assert r.theta_end() == pytest.approx(st.theta_end, abs=1e-9)  # terminal constraint (eq. 55)
    # the solved tf lies in the constant-pressure window (which also seeds the default tf)
    assert r.window.fastest.t_s - 1e-9 <= r.tf_s <= r.window.slowest.t_s + 1e-9
    # the applied polynomial control never leaves the valve's range at the nodes
    assert np.all(r.samples["p_Pa"] >= PMIN - 1.0) and np.all(r.samples["p_Pa"] <= PMAX + 1.0)
    # independent check: scipy under the polynomial control hits the optimiser's terminal angle
    # to 1e-6 rad (smooth case); the piecewise-linear control is reported, not required
    x_poly = stages.replay_analytic(r, "polynomial")
    assert abs(x_poly[0] - r.theta_end()) < 1e-6
    assert abs(x_poly[1] - r.omega_end()) < 1e-5 * max(1.0, abs(r.omega_end()))
    assert r.arrival_speed() > 0.0  # the stroke ends on the stop, moving


def test_swing_stages_need_only_the_minimum_pressure(paper_stages):
    """Stages 1-3 at the paper's time moved just inside the window (0.1 % shorter than the slowest
    stroke): within 5 % of 0.15 MPa throughout (the 0.1 % of time costs up to 4.5 % at single nodes)."""
    for number in (1, 2, 3):
        r = paper_stages[number]
        assert np.all(r.samples["p_Pa"] >= PMIN - 1.0) and np.allclose(r.samples["p_Pa"], PMIN, rtol=5e-2)
        assert "outside the feasible window" in r.note  # the paper's tf cannot be met


def test_stage4_at_the_papers_time_is_the_papers_half_megapascal_push(paper_stages):
    """Sec. 7: the body moves on its legs at 0.5 MPa in 0.3 s. That is a constant pressure: the
    one that pushes the default robot (the whole machine 30 kg, issue 20) through stage 4 in 0.3 s
    is 0.489 MPa (0.5 MPa takes 0.2934 s; 0.015 MPa tolerance: the paper's one digit). The paper
    formulation (min integral p^2 dt at tf = 0.3 s) front-loads the push instead, 0.78 MPa at the
    start, on the 0.15 MPa floor from about 0.25 s, and averages 0.363 MPa (0.005 MPa: the
    printed digits). Before issue 20 (the 30 kg trunk alone, `trunk_30kg`) this mean was 0.535
    MPa and the test read it as the paper's 0.5 MPa (0.52 +- 0.03); but there a constant 0.3 s
    push needs 0.69 MPa, so the agreement was a coincidence of two different quantities."""
    r = paper_stages[4]
    assert r.tf_s == 0.3 and r.note == ""
    assert strokes.pressure_for_time(r.stage, 0.3, PMIN, PMAX) == pytest.approx(0.5e6, abs=0.015e6)  # the paper: 0.5 MPa
    assert r.as_dict()["p_mean_MPa"] == pytest.approx(0.363, abs=0.005)
    p = r.pressure(np.array([0.0, 0.25, 0.3]))
    assert p[0] > 0.75e6 and np.allclose(p[1:], PMIN, rtol=5e-2)  # front-loaded, on the floor at the end


def test_rest_to_rest_single_is_infeasible_with_reason():
    for number in (1, 2, 3, 4):
        r = stages.optimise(number, "rest-to-rest", "single")
        assert not r.feasible and "cannot stop the stroke" in r.reason


@pytest.mark.parametrize("number", [1, 3, 4])
def test_rest_to_rest_double_ends_at_rest(number):
    r = stages.optimise(number, "rest-to-rest", "double")
    assert r.feasible
    assert abs(r.omega_end()) < 1e-8 and r.theta_end() == pytest.approx(r.stage.theta_end, abs=1e-9)
    x = stages.replay_analytic(r)
    assert abs(x[0] - r.stage.theta_end) < 1e-6 and abs(x[1]) < 1e-4


def test_rest_to_rest_below_the_minimum_time_is_infeasible():
    st = strokes.stage(4)
    t_min = stages.min_rest_time(st, (-PMAX * st.brake_ratio(params=params.DEFAULT), PMAX))
    assert math.isfinite(t_min) and t_min > strokes.constant_stroke(st, PMAX).t_s
    r = stages.optimise(4, "rest-to-rest", "double", tf=0.9 * t_min)
    assert not r.feasible and "outside the feasible window" in r.reason
    assert stages.optimise(4, "rest-to-rest", "double", tf=1.2 * t_min).feasible


@pytest.mark.parametrize("number", [1, 2, 3, 4])
def test_min_time_is_the_fastest_constant_stroke(number):
    r = stages.optimise(number, "min-time")
    # bang-bang at p_max: the GPM's tf matches the integrated stroke within 1e-3 relative
    assert r.tf_s == pytest.approx(r.window.fastest.t_s, rel=1e-3)


def test_requested_tf_outside_the_window_is_infeasible():
    r = stages.optimise(1, tf=0.08)
    assert not r.feasible and "outside the feasible window" in r.reason


def test_omega_bound_of_sec7_excludes_one_sided_swings():
    r = stages.optimise(1, omega_limit=10.0)
    assert not r.feasible


@pytest.mark.parametrize("kwargs", [dict(number=5), dict(number=1, formulation="fast"), dict(number=1, actuation="triple"),
                                    dict(number=1, nodes=1), dict(number=1, p_max=0.9e6), dict(number=1, tf=-1.0),
                                    dict(number=1, p_min=0.5e6, p_max=0.4e6)])
def test_bad_arguments(kwargs):
    with pytest.raises(ParameterError):
        stages.optimise(**kwargs)


def test_mean_pressure_is_the_time_average_of_the_optimised_pressure(paper_stages):
    # Gauss quadrature of the control polynomial against a dense trapezoid of the same polynomial;
    # the node values' plain mean is not a time average (the nodes crowd towards both ends).
    r = paper_stages[4]
    t = np.linspace(0.0, r.tf_s, 20001)
    dense = np.trapezoid(r.pressure(t), t) / r.tf_s
    assert r.mean_pressure_Pa == pytest.approx(dense, rel=1e-8)
    assert abs(np.mean(r.samples["p_Pa"]) - dense) > 0.01 * dense
    assert r.as_dict()["p_mean_MPa"] == pytest.approx(r.mean_pressure_Pa / 1e6, rel=1e-15)


def test_a_load_no_pressure_moves_is_infeasible_with_its_reason():
    """A 1000 kg trunk: even the valve's maximum cannot push it, so stage 4 is infeasible and says
    why (the feasible window has no fastest stroke), not a solver's error about an infinite tf."""
    res = stages.optimise(4, params=params.with_overrides(params.DEFAULT, {"trunk": {"mass_kg": 1000.0}}))
    assert not res.feasible and "even at 0.8 MPa the cylinder cannot move the joint's load" in res.reason
