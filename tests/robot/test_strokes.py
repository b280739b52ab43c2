"""The stages' strokes (phr_sim.robot.strokes): feasibility windows and boundary values from the kinematics."""

import math

import pytest

from phr_sim.robot import kinematics, strokes

PMIN, PMAX = 0.15e6, 0.8e6


def test_windows_bracket_and_order():
    for number in (1, 2, 3, 4):
        st = strokes.stage(number)
        w = strokes.window(st, PMIN, PMAX)
        assert w.fastest.t_s < w.slowest.t_s
    assert math.isinf(strokes.window(strokes.stage(4), PMIN, PMAX).slowest.t_s)  # 0.15 MPa cannot lift the body


def test_boundary_values_come_from_the_kinematics():
    assert strokes.stage(1).theta_start == pytest.approx(kinematics.stance_knee_angle())
    assert math.degrees(strokes.stage(2).theta_end) == pytest.approx(-85.557, abs=1e-3)
