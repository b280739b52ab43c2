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
