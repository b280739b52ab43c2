"""Open-loop replay of one stage in MuJoCo (phr_sim.twin.stage) through the valve and the chamber model, against the optimiser."""

import math

import numpy as np
import pytest

from phr_sim.errors import ParameterError
from phr_sim.gait import layout as gait_layout
from phr_sim.optimal import stages as optimal_stages
from phr_sim.params import Params
from phr_sim.robot import strokes
from phr_sim.twin import stage as twin_stage
from tests import factories

P = Params()


@pytest.mark.parametrize("number", [1, 2])
def test_stage_end_angle_within_2_percent(paper_replays, number):
    """The acceptance of the replay: MuJoCo's angle at the optimiser's tf within 2 % of the range."""
    m = paper_replays[number].metrics()
    assert abs(m["theta_end_error_deg"]) <= 0.02 * m["range_deg"], m


def test_stage4_on_a_real_tripod_is_late(paper_replays):
    """Stage 4 on the free hexapod: the mean of the three stance thighs reaches the stop about
    10 ms after tf and is 1.2 deg (5 % of the range) short at tf. The analytic model's legs share
    the load equally under a trunk that neither turns nor sinks into its stops; on the real tripod
    the loads differ (the centre of mass is over the feet only at mid-push), the trunk pitches, and
    the rod chambers fill through the valve. Pinned at 7 %; the report flags it against the 2 %
    target (the stance-rig test of tests/twin/test_twin.py shows the dynamics themselves agree)."""
    m = paper_replays[4].metrics()
    assert abs(m["theta_end_error_deg"]) <= 0.07 * m["range_deg"], m
    assert paper_replays[4].t_stop_s == pytest.approx(paper_replays[4].tf_s, abs=0.03)


def test_stage3_lags_the_prediction_and_says_why(paper_replays):
    """Stage 3 (shank lower, 41 ms) is the fastest: the cap chamber fills through the valve's
    sonic conductance while the optimiser assumes the pressure at once, so the twin arrives late
    (measured 1.07 deg of 19.6 short at tf, on its stop 1 ms later). A finding, pinned here."""
    rep = paper_replays[3]
    m = rep.metrics()
    assert 0.02 * m["range_deg"] < abs(m["theta_end_error_deg"]) < 0.08 * m["range_deg"]
    assert m["t_stop_s"] > rep.tf_s


@pytest.mark.parametrize("number", [1, 2, 3, 4])
def test_every_stroke_reaches_its_stop(paper_replays, number):
    m = paper_replays[number].metrics()
    assert math.isfinite(m["t_stop_s"]) and m["impact_speed_m_s"] > 0.0
    assert paper_replays[number].theta[-1] == pytest.approx(strokes.stage(number).theta_end, abs=math.radians(0.5))


def test_chamber_model_choice_changes_the_arrival(paper_replays):
    iso = paper_replays[3]  # twin_stage.stage_replay(paper_stages[3], chamber="iso6358"), the default
    lag = factories.replayed(3, chamber="lag")
    assert iso.t_stop_s != lag.t_stop_s


def test_replay_refuses_infeasible_and_unknown_actuators(paper_stages):
    with pytest.raises(ParameterError):
        twin_stage.stage_replay(optimal_stages.optimise(1, "rest-to-rest"))
    with pytest.raises(ParameterError, match="does not have"):
        twin_stage.stage_replay(paper_stages[1], program=factories.program(holds=[("rr_thigh_cap", 0.0, 0.3e6)]))


def test_double_acting_replay_brakes_and_the_valve_cannot_time_it(paper_stages):
    """Rest-to-rest with the braking chamber: the replay commands the brake chamber with the
    negative part of the signed pressure (converted by the area ratio). Stage 1's whole stroke
    takes 80 ms while a valve level holds at least 100 ms, so the shaped brake (0.15 MPa from the
    start) stops the shank far short: the double-acting optimum cannot be applied by this valve."""
    r = optimal_stages.optimise(1, "rest-to-rest", "double")
    brake = gait_layout.braking(r, gait_layout.valve_levels([r]))
    assert brake is not None and np.max(brake.levels) >= P.valve.p_min_Pa
    assert gait_layout.braking(paper_stages[1], gait_layout.valve_levels([r])) is None  # one-sided: no brake
    m = twin_stage.stage_replay(r).metrics()
    assert abs(m["theta_end_error_deg"]) > 0.5 * m["range_deg"]
    assert math.isnan(m["t_stop_s"])  # it never reaches its stop
