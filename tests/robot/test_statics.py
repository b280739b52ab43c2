"""The tripod's floor forces in a push (phr_sim.robot.statics.tripod_foot_forces)."""

import numpy as np
import pytest

from phr_sim.params import Params
from phr_sim.robot import kinematics, statics
from phr_sim.robot.mass import machine_mass
from phr_sim.robot.strokes import stage


@pytest.mark.parametrize("name", ["paper", "closed_gait"])
def test_foot_forces_balance_the_machine_and_the_legs_alike(name):
    """Over the push's range, accelerating: no moment about the centre of mass's lateral position
    (the tripod's roll), a forward push, and each leg's moment about its hip the same (its
    cylinder pulls as the others'); standing still, the loads carry the machine's weight; the paper's robot loads its middle foot with half the weight and its
    front foot least (the twin after its settle: 41.8, 149.3, 112.1 N)."""
    p = Params() if name == "paper" else Params.load(name)
    st = stage(4, params=p, feet="rolling")
    theta = np.linspace(st.theta_start, st.theta_end, 7)
    F = statics.tripod_foot_forces(theta, 2.0, 30.0, params=p)
    forward = sum(v[0] for v in F.values())
    up = sum(v[1] for v in F.values())
    assert np.all(forward > 0.0)
    tip = kinematics.foot_position(theta, kinematics.stance_knee_angle(params=p), params=p)
    ahead, below = -tip[0], p.foot.radius_m - tip[1]
    moments = np.array([below * F[leg][0] + ahead * F[leg][1] for leg in ("lf", "rm", "lr")])
    assert np.max(np.abs(moments - moments.mean(axis=0))) < 1e-9 * np.max(np.abs(moments))
    loads = np.array([F[leg][1] for leg in ("lf", "rm", "lr")])
    half = np.array([p.trunk.hip_half_width_m, -p.trunk.middle_hip_half_width_m, p.trunk.hip_half_width_m])
    assert np.max(np.abs(half @ loads)) < 1e-9 * np.max(up)
    rest = statics.tripod_foot_forces(st.theta_start, 0.0, 0.0, params=p)
    assert sum(float(v[1]) for v in rest.values()) == pytest.approx(machine_mass(params=p) * p.gravity_m_s2, rel=1e-12)
    if name == "paper":
        assert float(rest["rm"][1]) == pytest.approx(0.5 * machine_mass(params=p) * p.gravity_m_s2, rel=1e-9)
        assert float(rest["lf"][1]) < float(rest["lr"][1])


@pytest.mark.parametrize("name", [None, "closed_gait"])
def test_the_knee_load_is_the_floor_force_by_virtual_work(name):
    """statics.knee_load_N against virtual work: the floor's force on the foot, (forward F, up N),
    does ``f . d(contact)/d(theta_knee)`` of work per radian of knee (the contact point, a point
    of the shank, from kinematics.foot_position by central differences; forward is the leg
    plane's -x), the shank's
    weight ``-m g d(y_com)/d(theta_knee)``; over the cylinder's lever ``dl/dtheta``, to 1e-6.
    With no forward force it is static_need_N's knee need (negated), to round-off."""
    p = Params() if name is None else Params.load(name)
    knee = kinematics.stance_knee_angle(params=p)
    h = 1e-6
    com = p.shank.com_m[0] / p.shank.length_m
    for theta in np.linspace(*kinematics.angle_range("thigh", params=p), 5):
        for F, N in ((0.0, 150.0), (60.0, 180.0), (-40.0, 90.0)):
            def work(dk: float) -> float:
                tip = kinematics.foot_position(theta, knee + dk, params=p)
                at_knee = kinematics.knee_position(theta, params=p)
                shank_y = at_knee[1] + com * (tip[1] - at_knee[1])
                # the contact point, the foot sphere's lowest point, turns with the shank
                contact = tip + p.foot.radius_m * np.array([np.sin(dk), -np.cos(dk)])
                return -F * contact[0] + N * contact[1] - p.shank.mass_kg * p.gravity_m_s2 * shank_y
            tau = (work(h) - work(-h)) / (2.0 * h)
            lever = float(kinematics.length_gradient("shank", knee, params=p))
            assert float(statics.knee_load_N(theta, F, N, params=p)) == pytest.approx(tau / lever, rel=1e-6, abs=1e-6)
    need = statics.static_need_N(params=p, loads={"lf": 200.0})["shank"]
    home = float(kinematics.joint_angle("thigh", kinematics.home_lengths(params=p)[0], params=p))
    assert need == pytest.approx(-float(statics.knee_load_N(home, 0.0, 200.0, params=p)), rel=1e-12)
