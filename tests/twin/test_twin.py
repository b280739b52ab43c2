"""The MuJoCo twin against the analytic model: kinematics, loop closure, stability, swing and stance dynamics.

Each test states its number and the reason for its tolerance. The cylinders are real mechanisms
(tube hinge, rod slide, pin equality), so everything here is a property of the simulated mechanism,
not of a formula copied into the twin.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from phr_sim.errors import NoDisplay, ParameterError, UnstableSimulation
from phr_sim.params import Params
from phr_sim.robot import actions, dynamics, kinematics, mass, statics, strokes
from phr_sim.robot.actions import ACTIONS, action
from phr_sim.twin import model as twin_model
from phr_sim.twin.twin import Twin
from phr_sim.twin.viewer import view

P = Params()
LO, HI, STROKE = P.cylinder.length_min_m, P.cylinder.length_max_m, P.cylinder.stroke_m


def _trunk_frame(twin: Twin, v: np.ndarray) -> np.ndarray:
    """A world vector in the trunk's frame, then in the paper's plane."""
    _, quat = twin.trunk_pose()
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    return twin_model.from_mj(R.reshape(3, 3).T @ v)


def _servo(twin: Twin, targets: dict[str, float], ramp_steps: int = 40, settle_steps: int = 120) -> None:
    """Drive strokes to ``targets`` with the stroke locks (a stiff position servo) on a smooth
    (half-cosine) ramp, then let them settle."""
    start = twin.extensions()
    for k in range(1, ramp_steps + 1):
        f = 0.5 - 0.5 * math.cos(math.pi * k / ramp_steps)
        for joint, s in targets.items():
            twin.lock(f"{joint}_stroke", start[joint] + (s - start[joint]) * f)
        twin.step()
    twin.step(settle_steps)


# ----- kinematics -----


@pytest.fixture(scope="module")
def sweep():
    """Each joint driven over its whole stroke on the single-leg rig, gravity on, the other held."""
    twin = Twin(rig="single_leg", lag=False)
    twin.set_leg("lf", LO, HI)
    twin.lock("lf_thigh_stroke", 0.0)
    twin.lock("lf_shank_stroke", STROKE)
    twin.step(100)
    rows = []
    for joint in ("thigh", "shank"):
        for s in np.linspace(0.0, STROKE, 11):
            _servo(twin, {f"lf_{joint}": s})
            ext = twin.extensions()
            lt, ls = LO + ext["lf_thigh"], LO + ext["lf_shank"]
            rows.append(
                dict(
                    joint=joint,
                    l=LO + s,
                    ext=ext[f"lf_{joint}"],
                    angles=twin.joint_angles(),
                    tubes=twin.tube_angles(),
                    lengths=twin.cylinder_lengths(),
                    foot=twin_model.from_mj(twin.foot_positions()["lf"] - twin.hip_positions()["lf"]),
                    foot_kin=kinematics.foot_position(
                        kinematics.joint_angle("thigh", np.clip(lt, LO, HI)), kinematics.joint_angle("shank", np.clip(ls, LO, HI))
                    ),
                    pins=max(twin.pin_errors().values()),
                )
            )
    return rows


@pytest.mark.xdist_group("twin_sweep")
def test_joint_angle_follows_the_cylinder_length_over_the_stroke(sweep):
    """Joint angle vs kinematics.joint_angle within 1e-4 rad (brief); the servo holds the stroke to 1 um."""
    for r in sweep:
        assert abs(r["ext"] - (r["l"] - LO)) < 1e-6, r
        theta = float(kinematics.joint_angle(r["joint"], r["l"]))
        assert abs(r["angles"][f"lf_{r['joint']}"] - theta) < 1e-4, (r["joint"], r["l"])
    # the sweep covers the paper's range: -62.2 -> -85.56 deg (thigh), -79.77 -> -60.15 deg (knee)
    thigh = [r["angles"]["lf_thigh"] for r in sweep if r["joint"] == "thigh"]
    assert abs(math.degrees(thigh[0]) + 62.2) < 0.01 and abs(math.degrees(thigh[-1]) + 85.557) < 0.01


@pytest.mark.xdist_group("twin_sweep")
def test_tube_direction_is_theta2_and_length_is_pin_to_pin(sweep):
    """Tube hinge vs parallel_pendulum(...).theta2 within 1e-4 rad; pin-to-pin length within 1 um."""
    for r in sweep:
        key = f"lf_{r['joint']}"
        assert abs(r["tubes"][key] - float(kinematics.parallel_pendulum(r["joint"], r["l"]).theta2)) < 1e-4
        assert abs(r["lengths"][key] - r["l"]) < 1e-6
        assert r["pins"] < 1e-6  # the loop is closed to a micrometre under the leg's weight


@pytest.mark.xdist_group("twin_sweep")
def test_foot_site_follows_the_kinematics(sweep):
    """Foot site relative to the hip vs kinematics.foot_position within 10 um (the links are rigid)."""
    for r in sweep:
        assert np.linalg.norm(r["foot"] - r["foot_kin"]) < 1e-5


def test_stance_move_follows_eq_12():
    """All six thigh strokes driven 248 -> 198 mm quasi-statically, knees held by pressure on the stop.

    At each station the hip relative to the foot, in the trunk frame, matches eq. (12)
    (``body_state(...).p`` with the commanded length and the stance knee) within 0.05 mm (measured
    14 um): the stops, pins and servo give a few micrometres of compliance, amplified by the 0.5 m leg. The trunk rises
    67.4 mm and advances 196.3 mm over the feet (Sec. 6: 67.5 mm, 206.1 mm with the paper's angles),
    plus the foot spheres' rolling, r x 23.36 deg = 6.1 mm, within 0.5 mm.
    """
    twin = Twin()
    trunk0, _ = twin.trunk_pose()
    feet0 = twin.foot_positions()
    knee = kinematics.stance_knee_angle()
    worst = 0.0
    for s in np.linspace(STROKE, 0.0, 6):
        # 10 mm of stroke in 0.5 s: the trunk's peak acceleration stays under 0.1 g, so the knees
        # (held on their stops by pressure alone) and the feet stay put
        _servo(twin, {f"{leg}_thigh": s for leg in twin.legs}, ramp_steps=1000, settle_steps=200)
        p = kinematics.body_state(kinematics.joint_angle("thigh", LO + s), 0.0, 0.0, knee).p
        hips, feet = twin.hip_positions(), twin.foot_positions()
        for leg in twin.legs:
            worst = max(worst, float(np.linalg.norm(_trunk_frame(twin, hips[leg] - feet[leg]) - p)))
    assert worst < 5e-5
    start = kinematics.body_state(kinematics.joint_angle("thigh", HI), 0, 0, knee).p
    end = kinematics.body_state(kinematics.joint_angle("thigh", LO), 0, 0, knee).p
    roll = P.foot.radius_m * float(kinematics.joint_angle("thigh", LO) - kinematics.joint_angle("thigh", HI))
    moved = twin.trunk_pose()[0] - trunk0
    assert abs(moved[0] - ((start[0] - end[0]) + roll)) < 5e-4  # paper -X is MuJoCo +x
    assert abs(moved[2] - (end[1] - start[1])) < 5e-4
    for leg in twin.legs:
        assert abs((twin.foot_positions()[leg] - feet0[leg])[0] - roll) < 5e-4  # rolled, not slipped


# ----- loop closure -----


def test_loop_closes_under_the_full_pressure():
    """0.8 MPa in every cap chamber (standing, 643 N onto each extended stop), then in every rod chamber
    (one leg slamming onto its retracted stops, 553 N): the pins stay within 0.1 mm (brief) throughout.

    The stops are a critically damped cushion of time constant tc = 2 ms: a rod arriving at v sinks
    in by about v tc / e (the unthrottled 0.8 MPa knee arrives at 8 m/s and sinks 4 mm; the valve's
    flow limit will slow it), and rests 5 um deep under the full load.
    """
    p_max = P.valve.p_max_Pa
    tc = twin_model.Options().cushion.stop.timeconst_s
    twin = Twin(lag=False)
    twin.set_pressure({f"{j}_cap": p_max for j in twin.joints})
    worst = 0.0
    for _ in range(100):
        twin.step(10)
        worst = max(worst, max(twin.pin_errors().values()))
    assert max(twin.extensions().values()) - STROKE < 2e-5
    leg = Twin(rig="single_leg", lag=False)
    leg.set_pressure({"lf_thigh_rod": p_max, "lf_shank_rod": p_max})
    speed = {j: 0.0 for j in leg.joints}
    sink = dict(speed)
    for _ in range(400):
        leg.step()
        worst = max(worst, max(leg.pin_errors().values()))
        for j, v in leg.cylinder_velocities().items():
            speed[j] = max(speed[j], -v)
            sink[j] = max(sink[j], -leg.extensions()[j])
    assert worst < 1e-4
    for j in leg.joints:
        assert 0.0 < sink[j] < speed[j] * tc, j  # it reached the stop, and the cushion held it
        assert abs(leg.extensions()[j]) < 2e-5  # resting on the stop


# ----- stability -----


@pytest.fixture(scope="module")
def stance_10s():
    twin = Twin()
    z0 = twin.trunk_pose()[0].copy()
    ctrl_max = max(twin.pressures().values())
    track = []
    for _ in range(int(round(10.0 / (20 * twin.timestep)))):
        twin.step(20)  # raises UnstableSimulation on NaN or any MuJoCo warning
        track.append((twin.time, twin.trunk_pose()[0].copy()))
    return twin, z0, ctrl_max, track


@pytest.mark.xdist_group("twin_stance")
def test_home_holds_for_2_s(stance_10s):
    """From home the trunk stays within 1 mm of its height for 2 s (brief), pressures <= 0.8 MPa."""
    twin, z0, ctrl_max, track = stance_10s
    dz = max(abs(pos[2] - z0[2]) for t, pos in track if t <= 2.0 + 1e-9)
    assert dz < 1e-3
    assert ctrl_max <= P.valve.p_max_Pa
    # the knees did need their pressure: the same stance with vented knees sags
    sag = Twin()
    sag.set_pressure({f"{leg}_shank_cap": 0.0 for leg in sag.legs})
    sag.run(0.3)
    assert z0[2] - sag.trunk_pose()[0][2] > 0.01


@pytest.mark.xdist_group("twin_stance")
def test_ten_seconds_of_stance_without_drift(stance_10s):
    """10 s of stance: no NaN or warning (step raises), trunk within 1 mm of its start (brief)."""
    twin, z0, _, track = stance_10s
    assert track[-1][0] == pytest.approx(10.0)
    drift = max(float(np.linalg.norm(pos - z0)) for _, pos in track)
    assert drift < 1e-3
    assert all(w.number == 0 for w in twin.data.warning)
    assert all(f > 0 for f in twin.foot_contacts().values())  # all six feet still on the floor


# ----- dynamics -----


SWING_ACTIONS = [a.name for a in ACTIONS if a.tripod == "swing"]


def _swing(stage: str, p: float, duration: float, **kw):
    act = action(stage)
    joint, chamber = act.joint, act.drive
    lt, ls = act.start_lengths()
    twin = Twin(rig="single_leg", lag=False, **kw)
    twin.set_leg("lf", lt, ls)
    twin.lock("lf_thigh" if joint == "shank" else "lf_shank")  # the parent held / the knee locked
    twin.set_pressure(f"lf_{joint}_{chamber}", p)
    return (*twin.trace(f"lf_{joint}", duration), twin)


@pytest.mark.parametrize("stage", SWING_ACTIONS)
def test_swing_matches_the_analytic_model(stage):
    """Constant 0.15 MPa swing, lag off, parent held: RMS angle error <= 1 % of the swing range until the
    analytic model reaches the stop (brief). At 0.5 ms it is 0.3-0.7 %: semi-implicit Euler runs half a
    step ahead, an error of omega dt / 2 (docs/twin.md); the models themselves agree to 0.15 % at 0.125 ms.
    """
    p = 0.15e6
    ana, th0, stop = strokes.swing(stage, p)
    t_stop = ana.t_stop
    t, th, twin = _swing(stage, p, t_stop + 0.03)
    inside = t <= t_stop
    err = th[inside] - ana.angle(t[inside])
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms <= 0.01 * abs(stop - th0), f"{stage}: rms {math.degrees(rms):.3f} deg"
    # and the twin's stroke ends on the same stop, within 0.01 deg once the stop has taken the blow
    assert abs(th[-1] - stop) < math.radians(0.01)


@pytest.mark.parametrize("p", [0.5e6, 0.8e6])
def test_stance_stroke_matches_the_analytic_model(p):
    """Constant-pressure stance push (rod chamber, lag off) on the stance rig against
    ``dynamics.stance_model`` integrated by scipy: RMS angle error <= 1 % of the swing range until the
    analytic model reaches the stop (brief). Measured 0.07 % at 0.5 MPa, 0.11 % at 0.8 MPa.

    The rig is one stance leg of the tripod: foot pinned, knee locked on its stance stop (the analytic
    model locks it), trunk translating without rotating, carrying a third of the trunk and of the
    three swinging legs (``statics.stance_trunk_mass``). Its analytic counterpart ``legs=1,
    carried_legs=0`` with that trunk mass has the tripod model's equation of motion exactly (both
    checked here). What remains is semi-implicit Euler's half-step lead (omega dt / 2): the error is
    first order in dt (0.018 / 0.029 % at 0.125 ms); the pins and the lock give micrometres.
    """
    share = statics.stance_trunk_mass(params=P)
    assert share == pytest.approx((P.trunk.mass_kg + 3 * mass.leg_mass(params=P)) / 3, rel=1e-12)
    one = dynamics.stance_model(params=dataclasses.replace(P, trunk=dataclasses.replace(P.trunk, mass_kg=share)), legs=1, carried_legs=0)
    tripod = dynamics.stance_model(params=P)
    th0, stop = float(kinematics.joint_angle("thigh", HI)), float(kinematics.joint_angle("thigh", LO))
    for x in ([th0, 0.0], [0.5 * (th0 + stop), 3.0]):
        np.testing.assert_allclose(one.rhs(x, p), tripod.rhs(x, p), rtol=1e-12)
    ana = strokes.integrate_stroke(one, [th0, 0.0], p, 2.0, stop)
    assert ana.t_stop is not None
    twin = Twin(rig="stance", lag=False)
    assert twin.model.body_mass[twin._trunk] == pytest.approx(share, rel=1e-12)
    twin.set_pressure("lf_thigh_rod", p)
    t, th = twin.trace("lf_thigh", ana.t_stop + 0.002)
    inside = t <= ana.t_stop
    rms = float(np.sqrt(np.mean((th[inside] - ana.angle(t[inside])) ** 2)))
    assert rms <= 0.01 * abs(stop - th0), f"rms {math.degrees(rms):.4f} deg"
    reached = t[np.nonzero(th >= stop)[0][0]]
    assert abs(reached - ana.t_stop) <= 2 * twin.timestep  # 454.5 vs 454.38 ms at 0.5 MPa
    # the rig is the analytic mechanism: foot on its pivot, knee on its stop, trunk level. The slam
    # onto the stop stretches the thigh's pin most (peak 20 / 30 um at 0.5 / 0.8 MPa, within the
    # loop-closure check's 0.1 mm), the foot pin 1.5 / 3.2 um, the knee lock 0.004 / 0.006 deg.
    assert max(twin.pin_errors().values()) < 1e-4
    pivot = twin.model.site_pos[mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_SITE, "lf_foot_pivot")]
    assert np.linalg.norm(twin.foot_positions()["lf"] - pivot) < 2e-5
    assert abs(twin.joint_angles()["lf_shank"] - kinematics.stance_knee_angle()) < 2e-4
    np.testing.assert_allclose(twin.trunk_pose()[1], [1.0, 0.0, 0.0, 0.0], atol=0.0)
    # the trunk rose as eq. (12) says (67.0 mm), within 0.5 mm: 2 ms after the slam the rod is still
    # sinking into the stop's cushion (0.17 / 0.26 mm more rise at 0.5 / 0.8 MPa)
    rise = kinematics.body_state(stop, 0, 0, kinematics.stance_knee_angle()).p[1] - kinematics.body_state(th0, 0, 0, kinematics.stance_knee_angle()).p[1]
    assert abs(twin.trunk_pose()[0][2] - kinematics.hip_height(params=P) - rise) < 5e-4


def test_free_swing_conserves_energy():
    """Independent of dynamics.py: the shank falls freely (pressure 0, no damping, thigh held) from
    mid-stroke to just before its stop; the total energy stays within 1 % of the kinetic energy gained
    (semi-implicit Euler's energy error is O(dt); the pins, servo and tube/rod exchange no energy)."""
    twin = Twin(rig="single_leg", lag=False)
    twin.set_leg("lf", LO, 0.5 * (LO + HI))
    twin.lock("lf_thigh")
    twin.forward()
    ke0, pe0 = twin.energy()
    ke_max, worst = 0.0, 0.0
    while twin.extensions()["lf_shank"] < STROKE - 2e-3:
        twin.step()
        ke, pe = twin.energy()
        ke_max = max(ke_max, ke)
        worst = max(worst, abs((ke + pe) - (ke0 + pe0)))
        assert twin.time < 1.0
    assert ke_max > 0.1  # it did swing (about 0.4 J)
    assert worst < 0.01 * ke_max


# ----- the interface -----


def test_lag_is_first_order_and_can_be_switched_off():
    """With lag the chamber follows p (1 - exp(-t / tau)) exactly (filterexact: 1e-12); without, it is
    the command."""
    tau = P.valve.lag_time_constant_s
    twin = Twin(rig="single_leg")
    twin.set_pressure("lf_shank_rod", 0.0)
    twin.data.act[:] = 0.0
    twin.set_pressure("lf_shank_cap", 0.4e6)
    twin.run(tau)
    assert twin.chamber_pressures()["lf_shank_cap"] == pytest.approx(0.4e6 * (1 - math.exp(-1.0)), rel=1e-12)
    direct = Twin(rig="single_leg", lag=False)
    direct.set_pressure("lf_shank_cap", 0.4e6)
    assert direct.chamber_pressures()["lf_shank_cap"] == 0.4e6
    assert direct.actuator_forces()["lf_shank_cap"] == pytest.approx(0.4e6 * P.cylinder.cap_area_m2, rel=1e-12)


def test_set_pressure_checks_and_nets():
    twin = Twin(rig="single_leg", lag=False)
    twin.set_pressure("lf_thigh", -0.3e6)  # net: the rod side
    assert twin.pressures()["lf_thigh_rod"] == 0.3e6 and twin.pressures()["lf_thigh_cap"] == 0.0
    with pytest.raises(ParameterError):
        twin.set_pressure("lf_thigh_cap", 0.9e6)
    with pytest.raises(ParameterError):
        twin.set_pressure("lf_thigh_cap", -1.0)
    with pytest.raises(ParameterError):
        twin.set_pressure("rf_thigh_cap", 0.1e6)  # no such leg on this rig
    with pytest.raises(ParameterError):
        twin.lock("lf_thigh_tube")


def test_lock_holds_and_releases():
    """A locked knee stays within 1e-4 rad under gravity; released, it falls onto its stance stop."""
    twin = Twin(rig="single_leg", lag=False)
    twin.set_leg("lf", LO, LO)
    target = float(kinematics.joint_angle("shank", 0.22))
    twin.lock("lf_shank", target)
    twin.run(0.1)
    assert abs(twin.joint_angles()["lf_shank"] - target) < 1e-4
    twin.unlock("lf_shank")
    twin.run(0.3)
    assert abs(twin.extensions()["lf_shank"] - STROKE) < 5e-4


def test_twins_of_the_same_build_share_the_compiled_model_not_its_state():
    """Two twins of one build: the same compiled model once (``_compiled``), each its own copy, so
    a lock (which writes to the model) in one leaves the other as built."""
    a, b = Twin(rig="single_leg", lag=False), Twin(rig="single_leg", lag=False)
    assert a.spec is b.spec and a.model is not b.model
    a.lock("lf_shank", 0.3)
    eq = mujoco.mj_name2id(a.model, mujoco.mjtObj.mjOBJ_EQUALITY, "lf_shank_lock")
    assert a.model.eq_data[eq, 0] != b.model.eq_data[eq, 0]
    assert np.array_equal(b.model.eq_data, Twin(rig="single_leg", lag=False).model.eq_data)


def test_positions_alone_need_no_mj_forward():
    """After a step, the trunk's pose, the feet and the pins come from ``mj_kinematics``: the same
    values to the last bit as after ``mj_forward``, and the next step is the same either way
    (``mj_step`` reads the state alone)."""
    twins = Twin(), Twin()
    readings = []
    for twin, full in zip(twins, (False, True)):
        twin.step(20)
        if full:
            twin.forward()
        readings.append((*twin.trunk_pose(), *twin.foot_positions().values(), *twin.pin_errors().values()))
        twin.step(20)
    for x, y in zip(*readings):
        assert np.array_equal(x, y)
    assert np.array_equal(twins[0].data.qpos, twins[1].data.qpos) and np.array_equal(twins[0].data.qvel, twins[1].data.qvel)


def test_reset_and_readings():
    twin = Twin()
    twin.run(0.05)
    twin.reset()
    assert twin.time == 0.0
    pos, quat = twin.trunk_pose()
    assert pos[2] == pytest.approx(kinematics.hip_height(params=P), abs=1e-12)
    np.testing.assert_allclose(quat, [1, 0, 0, 0])
    assert set(twin.joint_angles()) == {f"{leg}_{j}" for leg in actions.LEGS for j in actions.JOINTS}
    assert twin.chamber_pressures() == twin.pressures()  # home starts with the chambers at their commands
    contacts = twin.foot_contacts()
    assert set(contacts) == set(actions.LEGS)
    with pytest.raises(ParameterError):
        twin.reset("nope")


def test_a_blown_up_state_raises(tmp_path, monkeypatch):
    """MuJoCo resets a state with NaN in it; the twin turns that into UnstableSimulation."""
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    twin = Twin(rig="single_leg")
    twin.step(4)
    twin.data.qvel[0] = np.nan
    with pytest.raises(UnstableSimulation):
        twin.step(2)
    twin.reset()
    twin.step(2)  # a reset state runs again


def test_view_needs_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(NoDisplay):
        view(Twin(rig="single_leg"))


def test_view_says_when_its_display_cannot_be_opened(monkeypatch):
    """A display named but not there (no X server on :4242): a clear error before MuJoCo's viewer,
    which would end the process."""
    monkeypatch.setenv("DISPLAY", ":4242")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(NoDisplay, match="cannot open the display"):
        view(Twin(rig="single_leg"))
