"""The stages' strokes (phr_sim.robot.strokes): feasibility windows and boundary values from the kinematics."""

import dataclasses
import math

import pytest

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.robot import kinematics, strokes

PMIN, PMAX = 0.15e6, 0.8e6
P = Params()


def test_windows_bracket_and_order():
    for number in (1, 2, 3, 4):
        st = strokes.stage(number)
        w = strokes.window(st, PMIN, PMAX)
        assert w.fastest.t_s < w.slowest.t_s
    assert math.isinf(strokes.window(strokes.stage(4), PMIN, PMAX).slowest.t_s)  # 0.15 MPa cannot lift the body


def test_boundary_values_come_from_the_kinematics():
    assert strokes.stage(1).theta_start == pytest.approx(kinematics.stance_knee_angle())
    assert math.degrees(strokes.stage(2).theta_end) == pytest.approx(-85.557, abs=1e-3)


def test_a_stage_is_shared_by_the_parameters_its_model_does_not_read():
    """A trunk 5 kg heavier gives the swing stages the same object (their models do not read the
    trunk: built with it, their constants are unchanged) and the stance stage a new one."""
    heavy = dataclasses.replace(P, trunk=dataclasses.replace(P.trunk, mass_kg=P.trunk.mass_kg + 5.0))
    for number in (1, 2, 3):
        assert strokes.stage(number, params=heavy) is strokes.stage(number)
        assert strokes._stage(number, "links", params=heavy).model.constants == strokes.stage(number).model.constants
    assert strokes.stage(4, params=heavy) is not strokes.stage(4)
    assert strokes.stage(4, params=heavy).model.constants != strokes.stage(4).model.constants
    with pytest.raises(ParameterError, match="unknown stage"):
        strokes.stage(5)


def test_rolling_feet_change_only_the_push_and_only_its_inertia():
    """``feet="rolling"`` (the free hexapod's spherical feet rolling on the floor) gives the swing
    stages their pinned object (a swing's foot is in the air) and the push a model whose gravity
    and lever are the pinned one's (the foot's centre rolls at its height) but whose mass is larger,
    with either inertia model: the hips (and the paper's lumped leg) advance ``r`` farther per
    radian."""
    for number in (1, 2, 3):
        assert strokes.stage(number, feet="rolling") is strokes.stage(number)
    for inertia in ("links", "paper"):
        pinned, rolling = strokes.stage(4, inertia=inertia), strokes.stage(4, inertia=inertia, feet="rolling")
        assert rolling.feet == "rolling" and pinned.feet == "pinned"
        assert (rolling.theta_start, rolling.theta_end) == (pinned.theta_start, pinned.theta_end)
        for theta in (pinned.theta_start, 0.5 * (pinned.theta_start + pinned.theta_end), pinned.theta_end):
            assert float(rolling.model.gravity(theta)) == pytest.approx(float(pinned.model.gravity(theta)), rel=1e-12)
            assert float(rolling.model.generalized_force(theta, 1.0)) == pytest.approx(float(pinned.model.generalized_force(theta, 1.0)), rel=1e-12)
            assert float(rolling.model.mass(theta)) > float(pinned.model.mass(theta))
    with pytest.raises(ParameterError, match="unknown stance feet"):
        strokes.stage(4, feet="sliding")


def test_a_stage_s_lever_is_its_own_geometry():
    """``Stage.lever`` is the derivative of the stage's own cylinder length (the closed-gait
    design's thigh pivot, not the paper's: there the paper's lever is 31 % short at the push's end)."""
    import casadi as ca

    closed = Params.load("closed_gait")
    for params in (P, closed):
        for number in (2, 4):
            st = strokes.stage(number, params=params)
            th = ca.SX.sym("theta")
            dl = ca.Function("dl", [th], [ca.jacobian(st.model.length(th), th)])
            for theta in (st.theta_start, st.theta_end):
                assert st.lever(theta) == pytest.approx(float(dl(theta)), rel=1e-9)
    st = strokes.stage(4, params=closed)
    assert kinematics.length_gradient("thigh", st.theta_end) / st.lever(st.theta_end) < 0.7
