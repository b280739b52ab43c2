"""Parallel pendulum (eqs. 2-11) and leg/body kinematics (eqs. 12-16) against the paper and
against finite differences of themselves."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from phr_sim.errors import OutOfReach, ParameterError
from phr_sim.params import Params
from phr_sim.robot import kinematics, so2

P = Params()
L_MIN, L_MAX = P.cylinder.length_min_m, P.cylinder.length_max_m
deg = math.degrees


# ----- Sec. 6 values -----

@pytest.mark.parametrize(
    "joint, l, paper_deg, tol_deg",
    [
        # the paper prints two decimals and its thigh pivots are exact: half a unit of 0.01 deg
        ("thigh", 0.198, -62.2, 0.005),
        ("thigh", 0.248, -85.56, 0.005),
        # the shank's pivots are rounded in the paper: our angles sit 0.13-0.15 deg from its printed
        # values (docs/paper-errata.md); we pin our computed values to 1e-3 deg and the paper's within 0.2 deg
        ("shank", 0.248, -60.0, 0.2),
        ("shank", 0.198, -79.64, 0.2),
    ],
)
def test_joint_angles_of_sec6(joint, l, paper_deg, tol_deg):
    assert deg(kinematics.joint_angle(joint, l)) == pytest.approx(paper_deg, abs=tol_deg)


def test_computed_shank_angles_pinned():
    assert deg(kinematics.joint_angle("shank", 0.248)) == pytest.approx(-60.145, abs=1e-3)
    assert deg(kinematics.joint_angle("shank", 0.198)) == pytest.approx(-79.771, abs=1e-3)


@pytest.mark.parametrize(
    "joint, l, paper_deg, tol_deg",
    [
        ("thigh", 0.198, 31.42, 0.005),  # Fig. 11, two decimals
        ("thigh", 0.248, 33.92, 0.005),
        ("shank", 0.248, -25.15, 0.06),  # rounded shank pivots: 0.05 deg off (docs/paper-errata.md: -25.20)
        ("shank", 0.198, -32.03, 0.06),
    ],
)
def test_cylinder_angles_of_fig11(joint, l, paper_deg, tol_deg):
    s = kinematics.parallel_pendulum(joint, l)
    assert deg(kinematics.cylinder_inclination(s.theta2)) == pytest.approx(paper_deg, abs=tol_deg)


def test_start_of_stroke_accelerations_of_fig14_15():
    m = kinematics.sec6_motions()
    # from rest only l a / den survives: the paper's values reproduce to its two decimals (thigh)
    assert m["thigh_swing"].pendulum.alpha1[0] == pytest.approx(-86.99, abs=0.005)
    assert m["thigh_swing"].pendulum.alpha2[0] == pytest.approx(22.45, abs=0.005)
    # shank: rounded pivots, 0.1 % (docs/paper-errata.md: -73.1 and 64.9)
    assert m["shank_lift"].pendulum.alpha1[0] == pytest.approx(-73.17, rel=2e-3)
    assert m["shank_lower"].pendulum.alpha1[0] == pytest.approx(64.88, rel=2e-3)


def test_end_of_stroke_values_differ_and_match_at_0095_s():
    """The paper's end-of-stroke values are 4-5 % below a full stroke; at t = 0.095 s they agree
    within 1.5 % (thigh rate, both shank rates, the thigh cylinder's end acceleration)."""
    m = kinematics.sec6_motions(2001)
    for name, attr, paper in [("thigh_swing", "omega1", 7.552), ("shank_lift", "omega1", 6.192),
                              ("shank_lower", "omega1", 6.898), ("thigh_swing", "alpha2", -29.38)]:
        values = getattr(m[name].pendulum, attr)
        full = abs(values[-1])
        late = abs(np.interp(0.095, m[name].stroke.t, values))
        assert full > abs(paper) * 1.04
        assert late == pytest.approx(abs(paper), rel=0.015)


def test_stroke_profile():
    s = kinematics.stroke(L_MIN, L_MAX)
    assert s.t[-1] == pytest.approx(0.1, abs=1e-12)  # 50 mm at 10 m/s^2 from rest
    assert s.v[-1] == pytest.approx(1.0, abs=1e-12)
    assert s.l[-1] == L_MAX


def test_foot_and_hip_points_of_figs_9_and_16():
    knee = kinematics.stance_knee_angle()
    foot = kinematics.foot_position(kinematics.joint_angle("thigh", L_MIN), knee) * 1e3
    # docs/paper-errata.md: 250 R(-62.2) e1 + 338 R(-122.2) e1 = [-63.5, -507.1] with the paper's round -60 deg;
    # with our -60.145 deg knee the foot moves 0.8 mm: 1 mm tolerance; Fig. 9 reads [-65, (-)506]
    assert foot == pytest.approx([-64.24, -506.70], abs=0.01)
    assert foot == pytest.approx([-65, -506], abs=1.5)
    hip = -kinematics.foot_position(kinematics.joint_angle("thigh", L_MAX), knee) * 1e3
    assert hip == pytest.approx([258.5, 440.9], abs=1.5)  # Fig. 16 start point, read off a plot
    # r_f = [463, 216.5] mm (Sec. 6) and |r_f| = 511 mm: the hip moves on that circle
    assert kinematics.hip_over_foot_vector(knee) * 1e3 == pytest.approx([463, 216.5], abs=0.6)
    assert np.hypot(*hip) == pytest.approx(np.hypot(463, 216.5), abs=0.5)


def test_body_rises_67_mm_per_push():
    knee = kinematics.stance_knee_angle()
    m = kinematics.sec6_motions()["thigh_push"].pendulum
    b = kinematics.body_state(m.theta1, m.omega1, m.alpha1, knee)
    rise = (b.p[1, -1] - b.p[1, 0]) * 1e3
    assert rise == pytest.approx(67.0, abs=0.1)  # the paper's "675 mm" is 67.5 (errata)
    forward = (b.p[0, 0] - b.p[0, -1]) * 1e3
    assert forward == pytest.approx(195.6, abs=0.1)  # towards -X: the robot walks to -X


def test_leg_unit_angle_reproduces_hip_over_foot():
    knee = kinematics.stance_knee_angle()
    for th in np.linspace(kinematics.joint_angle("thigh", L_MAX), kinematics.joint_angle("thigh", L_MIN), 5):
        r = so2.R(kinematics.leg_unit_angle(th, knee)) @ kinematics.hip_over_foot_vector(knee)
        assert r == pytest.approx(-kinematics.foot_position(th, knee), abs=1e-12)


# ----- finite-difference checks of eqs. (7), (9), (10), (11), (13)-(16) -----

def trajectory(joint, t):
    """A smooth stroke l(t) inside the cylinder's range, with its exact derivatives."""
    mid, amp, w = (L_MIN + L_MAX) / 2, 0.024, 7.0
    return mid + amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)


@pytest.mark.parametrize("joint", ["thigh", "shank"])
def test_rates_are_derivatives_of_angles(joint):
    """Eqs. (7), (9): omega = d theta/dt; eqs. (10), (11): alpha = d omega/dt. Central differences
    with h = 1e-6 s have error ~h^2 * third derivative ~ 1e-9; we allow 1e-6 rad/s (rad/s^2)."""
    t = np.linspace(0.0, 1.0, 97)
    h = 1e-6
    states = [kinematics.parallel_pendulum(joint, *trajectory(joint, tt)) for tt in (t - h, t, t + h)]
    lo, mid, hi = states
    for angle, rate in (("theta1", "omega1"), ("theta2", "omega2")):
        fd = so2.wrap(getattr(hi, angle) - getattr(lo, angle)) / (2 * h)
        assert np.max(np.abs(fd - getattr(mid, rate))) < 1e-6
    for rate, acc in (("omega1", "alpha1"), ("omega2", "alpha2")):
        fd = (getattr(hi, rate) - getattr(lo, rate)) / (2 * h)
        assert np.max(np.abs(fd - getattr(mid, acc))) < 1e-5 * (1 + np.max(np.abs(getattr(mid, acc))))


def test_papers_printed_eq10_is_not_the_derivative():
    """The printed eq. (10) has +omega^2 r1^T R1 r2; it differs from the derivative of eq. (6)."""
    t, h = 0.3, 1e-6
    s = kinematics.parallel_pendulum("thigh", *trajectory("thigh", t))
    r1, r2 = np.array(P.thigh_pendulum.r1_m), np.array(P.thigh_pendulum.r2_m)
    R1 = so2.R(s.theta1)
    den = r1 @ so2.S1 @ R1.T @ r2
    printed = (s.v**2 + s.l * s.a + s.omega1**2 * (r1 @ R1 @ r2)) / den
    fd = (kinematics.parallel_pendulum("thigh", *trajectory("thigh", t + h)).omega1
          - kinematics.parallel_pendulum("thigh", *trajectory("thigh", t - h)).omega1) / (2 * h)
    assert abs(s.alpha1 - fd) < 1e-5
    assert abs(printed - fd) > 1e4 * abs(s.alpha1 - fd)  # 0.1 rad/s^2 here, 1e-6 our error


def test_body_velocity_and_acceleration_are_derivatives():
    """Eqs. (14), (16) against central differences of eq. (12), with both joints moving."""
    t = np.linspace(0, 1, 41)
    h = 1e-6

    def joints(tt):
        return (-1.3 + 0.2 * np.sin(3 * tt), 0.6 * np.cos(3 * tt), -1.8 * np.sin(3 * tt),
                -1.2 + 0.1 * np.cos(5 * tt), -0.5 * np.sin(5 * tt), -2.5 * np.cos(5 * tt))

    lo, mid, hi = (kinematics.body_state(*joints(tt)) for tt in (t - h, t, t + h))
    assert np.max(np.abs((hi.p - lo.p) / (2 * h) - mid.v)) < 1e-7
    assert np.max(np.abs((hi.v - lo.v) / (2 * h) - mid.a)) < 1e-6


# ----- properties over the stroke -----

lengths = st.floats(L_MIN, L_MAX)


@given(st.sampled_from(["thigh", "shank"]), lengths)
def test_length_angle_round_trip(joint, l):
    assert kinematics.cylinder_length(joint, kinematics.joint_angle(joint, l)) == pytest.approx(l, abs=1e-12)


@given(st.sampled_from(["thigh", "shank"]), st.lists(lengths, min_size=1, max_size=8),
       st.floats(-2, 2), st.floats(-20, 20))
def test_vectorised_equals_scalar(joint, ls, v, a):
    vec = kinematics.parallel_pendulum(joint, np.array(ls), v, a)
    for i, l in enumerate(ls):
        one = kinematics.parallel_pendulum(joint, l, v, a)
        for name in ("theta1", "omega1", "alpha1", "theta2", "omega2", "alpha2"):
            assert getattr(vec, name)[i] == pytest.approx(float(getattr(one, name)), rel=1e-12, abs=1e-12)


@given(st.sampled_from(["thigh", "shank"]), lengths)
def test_length_gradient_matches_eq7(joint, l):
    """dl/dtheta from eq. (2) is 1/(d theta/dl) of eq. (7)."""
    s = kinematics.parallel_pendulum(joint, l, 1.0)
    assert float(kinematics.length_gradient(joint, s.theta1)) == pytest.approx(1.0 / float(s.omega1), rel=1e-10)


# ----- bad input -----

@pytest.mark.parametrize("l", [0.197, 0.2481, 0.0, -1.0, 1.0])
def test_out_of_reach_lengths(l):
    with pytest.raises(OutOfReach, match=r"allowed \[198, 248\] mm"):
        kinematics.parallel_pendulum("thigh", l)


def test_out_of_reach_angle():
    with pytest.raises(OutOfReach, match="deg"):
        kinematics.cylinder_length("thigh", 0.0)


def test_nan_and_unknown_joint():
    with pytest.raises(ParameterError):
        kinematics.parallel_pendulum("thigh", float("nan"))
    with pytest.raises(ParameterError):
        kinematics.parallel_pendulum("thigh", 0.2, v=float("inf"))
    with pytest.raises(ParameterError, match="unknown joint"):
        kinematics.joint_angle("knee", 0.2)
