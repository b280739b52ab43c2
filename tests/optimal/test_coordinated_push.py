"""The coordinated stance push (issue 16, ``[gait] push = "thigh+knee"``): the two-joint body-moving
model, the hip band held over the push by the optimiser and by an independent integration, the
load shares that scale each leg's pressures, and the walk of the paper's robot with it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from phr_sim import params as params_mod
from phr_sim.errors import ParameterError
from phr_sim.optimal import stages
from phr_sim.params import DEFAULT, MPA
from phr_sim.pneumatics import supply
from phr_sim.robot import dynamics, kinematics, statics

KNEE = replace(DEFAULT, gait=replace(DEFAULT.gait, push="thigh+knee"))


def test_two_joint_model_reduces_to_the_thigh_push_with_the_knee_on_its_stop():
    """At the stance knee, the (thigh, thigh) entry of the mass matrix and the thigh's gravity
    torque are those of the one-joint stance model (same parts, knee locked), to 1e-9 relative."""
    two, one = dynamics.stance_knee_model(), dynamics.stance_model()
    knee = kinematics.stance_knee_angle()
    for theta in np.linspace(*sorted(kinematics.angle_range("thigh")), 5):
        assert float(two.mass([theta, knee])[0, 0]) == pytest.approx(float(one.mass(theta)), rel=1e-9)
        assert float(two.gravity([theta, knee])[0]) == pytest.approx(float(one.gravity(theta)), rel=1e-9)
        assert np.allclose(np.asarray(two.hip([theta, knee])).ravel(), -kinematics.foot_position(theta, knee), atol=1e-12)


def test_two_joint_model_conserves_energy_without_pressure():
    """Unpowered, the body falls over its three legs with T + V constant to 1e-8 relative over 0.2 s."""
    m = dynamics.stance_knee_model()
    x0 = [kinematics.angle_range("thigh")[1], 0.0, kinematics.stance_knee_angle() - 0.1, 0.0]
    sol = solve_ivp(lambda t, x: m.rhs(x, [0.0, 0.0]), (0.0, 0.2), x0, rtol=1e-11, atol=1e-12)
    e0, e1 = float(m.energy(sol.y[:, 0])), float(m.energy(sol.y[:, -1]))
    assert abs(e1 - e0) <= 1e-8 * abs(e0)


@pytest.fixture(scope="module")
def push():
    return stages.optimise_push(params=KNEE)


def test_push_holds_the_hip_band_in_the_analytic_model(push):
    """The optimised push reaches the thigh's retracted stop with the hip height within the 10 mm
    band at the collocation points (IPOPT's 1e-8), and an independent scipy integration of the
    two-joint model under the optimised pressures keeps it within the band + 1 mm (between the
    nodes) and ends within 0.3 deg of the thigh's stop."""
    assert push.feasible, push.reason
    band = DEFAULT.gait.hip_band_m
    sol = push.solution
    h0 = float(stages.push_hip_height([push.stage.theta_start, kinematics.stance_knee_angle()]))
    h_nodes = stages.push_hip_height(sol.x[[0, 2]][:, 1:-1]) - h0
    assert np.max(np.abs(h_nodes)) <= band + 1e-7
    model = dynamics.stance_knee_model()
    run = solve_ivp(lambda t, x: model.rhs(x, MPA * np.asarray(sol.control(t)).ravel()), (0.0, sol.tf),
                    [push.stage.theta_start, 0.0, kinematics.stance_knee_angle(), 0.0], method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True)
    x = run.sol(np.linspace(0.0, sol.tf, 301))
    assert np.max(np.abs(stages.push_hip_height(x[[0, 2]]) - h0)) <= band + 1e-3
    assert abs(math.degrees(x[0, -1] - push.stage.theta_end)) <= 0.3


def test_push_travels_at_least_the_kinematic_stop_to_stop_step(push):
    """The push moves the trunk forward at least the 110.2 mm of both cylinders stop to stop."""
    s = push.samples
    travel = kinematics.foot_position(s["theta"][-1], s["theta_knee"][-1])[0] - kinematics.foot_position(s["theta"][0], s["theta_knee"][0])[0]
    assert supply.push_step_length(params=KNEE) == pytest.approx(0.1102, abs=1e-4)
    assert travel >= supply.push_step_length(params=KNEE) - 1e-6


def test_push_rise_and_load_shares():
    """The coordinated push ends 10.3 mm low (the thigh push: 67 mm high), so nothing waits for a
    landing; a tripod on the paper's rectangle puts half its load on the middle foot, the shares
    sum to 1, and the closed-gait design loads its three feet equally (to 1e-5)."""
    assert statics.push_rise_m(params=KNEE) == pytest.approx(-0.01034, abs=1e-5)
    assert statics.push_rise_m() == pytest.approx(0.0670, abs=1e-4)
    assert statics.landing_time(params=KNEE) == 0.0
    shares = statics.tripod_load_shares(params=KNEE)
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-12)
    assert shares["m"] == pytest.approx(0.5, abs=1e-12)
    closed = statics.tripod_load_shares(params=params_mod.load("closed_gait"))
    assert all(v == pytest.approx(1 / 3, abs=1e-5) for v in closed.values())


def test_push_parameter():
    """``[gait] push`` defaults to the thigh push (for now: the coordinated push does not yet hold
    the hips level in the twin), the closed-gait design pins it, and an unknown push is refused."""
    assert DEFAULT.gait.push == "thigh" and DEFAULT.gait.hip_band_m == 0.010
    assert params_mod.load("closed_gait").gait.push == "thigh"
    with pytest.raises(ParameterError, match="gait.push"):
        replace(DEFAULT.gait, push="knee")


def test_the_coordinated_gait_is_a_program_the_valve_can_run():
    """The gait program of the coordinated push passes the valve's check (every dwell >= the minimum
    action time, every level a supply level): the knee schedules' short last segments are merged,
    not left as a 13.8 ms dwell before the next hold (found on the 30 kg default robot)."""
    from phr_sim.gait import layout as gait_layout
    from phr_sim.pneumatics.program import check_program

    results = stages.optimise_gait(KNEE)
    lay = gait_layout.gait_layout(results, params=KNEE)
    assert lay.push_legs, "the coordinated push schedules the knees"
    program = gait_layout.gait_program(lay, 4, params=KNEE)  # checks itself; and again here:
    check_program(program, gait_layout.program_levels(lay.levels_Pa, params=KNEE), params=KNEE, end=4 * lay.step_s)
    knees = [name for name in program.times if name.endswith("_shank_cap")]
    assert knees and all(len(program.times[k]) > 2 for k in knees)  # the knees do switch during the push
