"""The MJCF model against the parameters: every pivot, length, mass, inertia and area; the frames; the files.

Tolerances: the model compiled from the spec carries the parameters' doubles, so it must equal them
to 1e-12 (round-off of the compiler's frame arithmetic). ``models/*.xml`` are written by MuJoCo with
6 significant digits, so the model compiled from them agrees to 5e-6 relative (half a unit in the
6th digit) and 1e-6 absolute on quantities near zero.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.robot import actions, kinematics, so2, statics
from phr_sim.robot import mass as robot_mass
from phr_sim.twin import model as twin_model
from phr_sim.twin.twin import Twin
from tests import factories

ROOT = Path(__file__).resolve().parents[2]
P = Params()
EXACT = 1e-12


def _compile(params: Params = P, **kw) -> mujoco.MjModel:
    return twin_model.build(params=params, **kw).compile()


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return _compile()


def _id(m, obj, name) -> int:
    i = mujoco.mj_name2id(m, obj, name)
    assert i >= 0, name
    return i


def _site_in(m, site: str, body: str) -> np.ndarray:
    sid = _id(m, mujoco.mjtObj.mjOBJ_SITE, site)
    assert m.site_bodyid[sid] == _id(m, mujoco.mjtObj.mjOBJ_BODY, body), f"{site} is not on {body}"
    return m.site_pos[sid]


# ----- the files -----


def test_committed_files_are_up_to_date():
    """models/phr.xml and models/scene.xml are exactly what mjcf.py writes for the default Params."""
    assert (ROOT / "models" / "phr.xml").read_text(encoding="utf-8") == twin_model.robot_xml(), "run python scripts/build_model.py"
    assert (ROOT / "models" / "scene.xml").read_text(encoding="utf-8") == twin_model.scene_xml(), "run python scripts/build_model.py"


def test_build_script_check_flags_a_stale_file(tmp_path):
    spec = importlib.util.spec_from_file_location("build_model", ROOT / "scripts" / "build_model.py")
    build_model = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build_model)
    assert build_model.main(["--out", str(tmp_path)]) == 0
    assert build_model.main(["--check", "--out", str(tmp_path)]) == 0
    path = tmp_path / "phr.xml"
    # Change the trunk's mass: 18.744 kg since issue 20 (the whole machine 30 kg less six legs; it
    # was 30 kg, and the old replace('mass="30"') found nothing to change, so the file stayed fresh).
    trunk = f'mass="{P.trunk.mass_kg:g}"'
    text = path.read_text()
    assert text.count(trunk) == 1, trunk
    path.write_text(text.replace(trunk, f'mass="{P.trunk.mass_kg + 1:g}"'))
    assert build_model.main(["--check", "--out", str(tmp_path)]) == 1


def test_committed_scene_compiles_to_the_twins_model():
    """The committed scene equals the spec the twin compiles, to the XML's 6 digits."""
    from_file = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "scene.xml"))
    spec = twin_model.build()
    twin_model.add_scene(spec)
    ours = spec.compile()
    for name in ("nq", "nv", "nu", "na", "nbody", "njnt", "ngeom", "nsite", "neq", "nsensor", "nkey"):
        assert getattr(from_file, name) == getattr(ours, name), name
    for field in (
        "body_pos", "body_quat", "body_ipos", "body_mass", "body_inertia", "jnt_axis", "jnt_range", "qpos0",
        "jnt_solref", "jnt_solimp", "geom_size", "geom_friction", "geom_solref", "geom_solimp", "site_pos",
        "eq_data", "eq_solref", "eq_solimp", "actuator_gainprm", "actuator_dynprm", "actuator_ctrlrange",
        "key_qpos", "key_ctrl", "key_act",
    ):
        a, b = getattr(from_file, field), getattr(ours, field)
        np.testing.assert_allclose(a, b, rtol=5e-6, atol=1e-6, err_msg=field)
    for field in ("geom_contype", "geom_conaffinity", "geom_priority", "actuator_dyntype", "jnt_type", "eq_type", "eq_active0"):
        np.testing.assert_array_equal(getattr(from_file, field), getattr(ours, field), err_msg=field)
    assert from_file.opt.timestep == ours.opt.timestep and from_file.opt.integrator == ours.opt.integrator


# ----- frames -----


def test_frames_hinge_qpos_is_the_papers_angle(model):
    """A positive qpos about +y is a counter-clockwise paper rotation: knee and foot follow R(theta)."""
    d = mujoco.MjData(model)
    th_t, th_s = math.radians(-62.2), math.radians(-60.145)
    d.qpos[model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, "lf_thigh")]] = th_t
    d.qpos[model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, "lf_shank")]] = th_s
    mujoco.mj_kinematics(model, d)
    hip = d.site("lf_hip").xpos
    trunk = d.body("trunk").xpos
    np.testing.assert_allclose(hip - trunk, kinematics.hip_position("lf"), atol=EXACT)
    knee = twin_model.from_mj(d.site("lf_knee").xpos - hip)
    np.testing.assert_allclose(knee, so2.apply(so2.R(th_t), [P.thigh.length_m, 0.0]), atol=EXACT)
    foot = twin_model.from_mj(d.site("lf_foot").xpos - hip)
    np.testing.assert_allclose(foot, kinematics.foot_position(th_t, th_s), atol=EXACT)
    # The paper's start-of-step foot, [-63.5, -507.1] mm (docs/paper-errata.md): in front of the hip, i.e. at +x.
    assert d.site("lf_foot").xpos[0] > hip[0] and d.site("lf_foot").xpos[2] < hip[2] - 0.5


def test_frames_identity_at_zero_and_the_walk_direction(model):
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)  # qpos0: links at angle 0
    thigh = d.body("lf_thigh")
    np.testing.assert_allclose(thigh.xmat.reshape(3, 3), np.eye(3), atol=EXACT)
    # paper +X (the thigh's own x) is MuJoCo -x: the knee lies behind the hip at qpos 0
    np.testing.assert_allclose(d.site("lf_knee").xpos - d.site("lf_hip").xpos, [-P.thigh.length_m, 0, 0], atol=EXACT)
    # left legs at +y, front legs at +x
    assert d.site("lf_hip").xpos[1] > 0 > d.site("rf_hip").xpos[1]
    assert d.site("lf_hip").xpos[0] > d.site("lm_hip").xpos[0] > d.site("lr_hip").xpos[0]
    for name in ("thigh", "shank", "thigh_tube", "shank_tube"):
        np.testing.assert_array_equal(model.jnt_axis[_id(model, mujoco.mjtObj.mjOBJ_JOINT, f"lf_{name}")], [0, 1, 0])


# ----- pivots and lengths -----


@pytest.mark.parametrize("leg", actions.LEGS)
def test_pivots_and_lengths_are_the_parameters(model, leg):
    tp, sp = P.thigh_pendulum, P.shank_pendulum
    hip = np.array(kinematics.hip_position(leg))
    np.testing.assert_allclose(model.body(f"{leg}_thigh").pos, hip, atol=EXACT)
    np.testing.assert_allclose(_site_in(model, f"{leg}_hip", "trunk"), hip, atol=EXACT)
    # thigh cylinder: O2 on the trunk at hip + r2, O3 on the thigh at r1
    np.testing.assert_allclose(_site_in(model, f"{leg}_thigh_cyl_base", "trunk"), hip + twin_model.to_mj(tp.r2_m), atol=EXACT)
    np.testing.assert_allclose(_site_in(model, f"{leg}_thigh_cyl_end", f"{leg}_thigh"), twin_model.to_mj(tp.r1_m), atol=EXACT)
    # knee at the thigh's length; shank cylinder: O2 on the thigh at knee + r2, O3 on the shank at r1
    knee = np.array(twin_model.to_mj((P.thigh.length_m, 0.0)))
    np.testing.assert_allclose(model.body(f"{leg}_shank").pos, knee, atol=EXACT)
    np.testing.assert_allclose(_site_in(model, f"{leg}_shank_cyl_base", f"{leg}_thigh"), knee + twin_model.to_mj(sp.r2_m), atol=EXACT)
    np.testing.assert_allclose(_site_in(model, f"{leg}_shank_cyl_end", f"{leg}_shank"), twin_model.to_mj(sp.r1_m), atol=EXACT)
    # foot tip at the shank's length; the foot sphere centred on it
    tip = twin_model.to_mj((P.shank.length_m, 0.0))
    np.testing.assert_allclose(_site_in(model, f"{leg}_foot", f"{leg}_shank"), tip, atol=EXACT)
    foot = _id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
    np.testing.assert_allclose(model.geom_pos[foot], tip, atol=EXACT)
    assert model.geom_size[foot][0] == P.foot.radius_m and model.geom_friction[foot][0] == P.foot.friction
    for joint, parent in (("thigh", "trunk"), ("shank", f"{leg}_thigh")):
        tube = model.body(f"{leg}_{joint}_tube")
        assert tube.parentid[0] == _id(model, mujoco.mjtObj.mjOBJ_BODY, parent)
        np.testing.assert_allclose(tube.pos, model.site(f"{leg}_{joint}_cyl_base").pos, atol=EXACT)
        # the rod's pin sits length_min from O2 along the tube's axis; the stroke is its range
        rod = model.body(f"{leg}_{joint}_rod")
        np.testing.assert_allclose(rod.pos, [-P.cylinder.length_min_m, 0, 0], atol=EXACT)
        stroke = model.joint(f"{leg}_{joint}_stroke")
        np.testing.assert_allclose(stroke.range, [0.0, P.cylinder.stroke_m], atol=EXACT)
        np.testing.assert_array_equal(stroke.axis, [-1, 0, 0])
        assert stroke.limited[0] == 1
        np.testing.assert_allclose(model.site(f"{leg}_{joint}_rod_end").pos, 0.0, atol=EXACT)
        assert model.site(f"{leg}_{joint}_rod_end").bodyid[0] == rod.id


def test_tube_reference_points_from_o2_to_o3_at_home(model):
    """The tube hinge's ref is theta2 at home: the tube's axis (-x) points O2 -> O3 there."""
    for joint in actions.JOINTS:
        theta2 = float(kinematics.parallel_pendulum(joint, P.cylinder.length_max_m).theta2)
        j = model.joint(f"lf_{joint}_tube")
        assert abs(model.qpos0[j.qposadr[0]] - theta2) < EXACT
        q = model.body(f"lf_{joint}_tube").quat
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        np.testing.assert_allclose(twin_model.from_mj(R.reshape(3, 3) @ [-1.0, 0, 0]), [math.cos(theta2), math.sin(theta2)], atol=EXACT)


# ----- masses, inertias, areas -----


@pytest.mark.parametrize("leg", actions.LEGS)
def test_masses_and_inertias_are_the_parameters(model, leg):
    cyl = P.cylinder
    for body, link in ((f"{leg}_thigh", P.thigh), (f"{leg}_shank", P.shank)):
        b = model.body(body)
        assert abs(b.mass[0] - link.mass_kg) < EXACT
        np.testing.assert_allclose(b.ipos, twin_model.to_mj(link.com_m), atol=EXACT)
        np.testing.assert_allclose(b.iquat, [1, 0, 0, 0], atol=EXACT)
        assert abs(b.inertia[1] - link.inertia_kg_m2) < EXACT  # the planar one, about the hinge axis y
        assert abs(b.inertia[2] - link.inertia_kg_m2) < EXACT  # the same about z
        # about the link's own axis a tube of the link's radius, m r^2 / 2, compiled as written:
        # the diagonal keeps the triangle inequality 1 % inside (0.1 % outside, MuJoCo refuses it)
        assert abs(b.inertia[0] - link.mass_kg * link.radius_m**2 / 2.0) < EXACT
        assert 0 < b.inertia[0] <= 0.99 * (b.inertia[1] + b.inertia[2]) + EXACT
        if link is P.shank:
            assert b.inertia[0] < 0.05 * link.inertia_kg_m2  # a slender rod: small about its axis
        else:
            # the thigh fitted to the paper's lumped bodies (issue 20, scripts/fit_links.py) is a
            # short lump, its planar inertia on the fit's lower bound 1.01 m r^2 / 4: the axial
            # one is 2 / 1.01 times it, not small
            assert b.inertia[0] == pytest.approx(2.0 / 1.01 * link.inertia_kg_m2, rel=2e-3)
    for joint in actions.JOINTS:
        tube, rod = model.body(f"{leg}_{joint}_tube"), model.body(f"{leg}_{joint}_rod")
        assert abs(tube.mass[0] - cyl.tube_mass_kg) < EXACT and abs(rod.mass[0] - cyl.rod_mass_kg) < EXACT
        assert abs(tube.inertia[1] - cyl.tube_inertia_kg_m2) < EXACT and abs(rod.inertia[1] - cyl.rod_inertia_kg_m2) < EXACT
        # tube's centre tube_com from O2 along the axis; rod's rod_com from O3 back towards O2
        np.testing.assert_allclose(tube.ipos, [-cyl.tube_com_m, 0, 0], atol=EXACT)
        np.testing.assert_allclose(rod.ipos, [cyl.rod_com_m, 0, 0], atol=EXACT)


def test_trunk_mass_and_box_inertia(model):
    t = model.body("trunk")
    m, (a, b, h) = P.trunk.mass_kg, P.trunk.size_m
    assert t.mass[0] == m
    np.testing.assert_allclose(t.inertia, [m * (b * b + h * h) / 12, m * (a * a + h * h) / 12, m * (a * a + b * b) / 12], rtol=EXACT)
    np.testing.assert_allclose(t.ipos, [P.trunk.com_forward_m, 0, P.trunk.com_height_m], atol=EXACT)
    np.testing.assert_allclose(model.geom("trunk").size, [a / 2, b / 2, h / 2], atol=EXACT)
    total = P.trunk.mass_kg + 6 * (P.thigh.mass_kg + P.shank.mass_kg + 2 * (P.cylinder.tube_mass_kg + P.cylinder.rod_mass_kg))
    assert abs(model.body_subtreemass[t.id] - total) < 1e-9


def test_actuators_are_the_piston_areas_and_the_lag(model):
    cyl, valve = P.cylinder, P.valve
    assert model.nu == 24 and model.na == 24
    for leg in actions.LEGS:
        for joint in actions.JOINTS:
            stroke = model.joint(f"{leg}_{joint}_stroke").id
            for chamber, area in (("cap", cyl.cap_area_m2), ("rod", -cyl.rod_area_m2)):
                a = model.actuator(f"{leg}_{joint}_{chamber}")
                assert a.trnid[0] == stroke and a.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
                assert abs(a.gainprm[0] - area) < EXACT and a.biastype[0] == mujoco.mjtBias.mjBIAS_NONE
                np.testing.assert_array_equal(a.ctrlrange, [0.0, valve.p_max_Pa])
                assert a.dyntype[0] == mujoco.mjtDyn.mjDYN_FILTEREXACT and a.dynprm[0] == valve.lag_time_constant_s
    assert abs(cyl.cap_area_m2 - math.pi * 0.032**2 / 4) < EXACT  # 8.04 cm^2: the 32 mm bore
    rk4 = _compile(options=twin_model.Options(integrator="rk4"))  # filterexact is not exact under RK4
    assert set(rk4.actuator_dyntype.tolist()) == {int(mujoco.mjtDyn.mjDYN_FILTER)}
    no_lag = _compile(lag=False)
    assert no_lag.na == 0 and set(no_lag.actuator_dyntype.tolist()) == {int(mujoco.mjtDyn.mjDYN_NONE)}


def test_feet_touch_the_floor_parts_each_other_and_visuals_nothing(model):
    parts = 0
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        collides = model.geom_contype[g] or model.geom_conaffinity[g]
        if name.endswith("_foot"):
            assert model.geom_contype[g] == 1 and model.geom_conaffinity[g] == 0  # the floor, never another foot
        elif name.endswith("_part"):
            # links, tubes, rods and the trunk: each other (PART_BIT), never the floor (bit 1)
            assert model.geom_contype[g] == model.geom_conaffinity[g] == twin_model.PART_BIT, name
            assert model.geom_group[g] == 3, name
            parts += 1
        else:
            assert not collides, name
            assert model.geom_group[g] == 2, name
    assert parts == 1 + 6 * 6  # the trunk, and per leg thigh, shank, two tubes, two rods
    # a link collides with its parent too, less the hinged and pinned pairs (and the tube on the trunk)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    assert model.nexclude == 6 * len(twin_model.part_excludes("lf"))


def test_pins_connect_the_rod_end_to_the_driven_link(model):
    for leg in actions.LEGS:
        for joint in actions.JOINTS:
            eq = model.equality(f"{leg}_{joint}_pin")
            assert eq.type[0] == mujoco.mjtEq.mjEQ_CONNECT and model.eq_objtype[eq.id] == mujoco.mjtObj.mjOBJ_SITE
            assert eq.obj1id[0] == model.site(f"{leg}_{joint}_rod_end").id
            assert eq.obj2id[0] == model.site(f"{leg}_{joint}_cyl_end").id
            assert model.site(f"{leg}_{joint}_cyl_end").bodyid[0] == model.body(f"{leg}_{joint}").id
            assert model.eq_active0[eq.id]
            assert not model.eq_active0[model.equality(f"{leg}_{joint}_lock").id]


def test_cushion_and_options_reach_the_model():
    stop = twin_model.Soft(timeconst_s=0.005, dampratio=0.7, dmin=0.9, dmax=0.95, width=0.002)
    opts = twin_model.Options(timestep_s=0.00025, integrator="rk4", cushion=twin_model.Cushion(stop=stop, margin_m=0.001))
    m = _compile(options=opts)
    j = m.joint("lf_thigh_stroke")
    np.testing.assert_allclose(j.solref, [0.005, 0.7])
    np.testing.assert_allclose(j.solimp[:3], [0.9, 0.95, 0.002])
    assert j.margin[0] == 0.001
    assert m.opt.timestep == 0.00025 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(ParameterError):
        twin_model.Options(integrator="verlet")


def test_other_parameters_change_the_model():
    """The build reads Params, not constants: change a few and find them in the compiled model."""
    p = dataclasses.replace(
        P,
        cylinder=dataclasses.replace(P.cylinder, bore_m=0.040, tube_mass_kg=0.3),
        thigh=dataclasses.replace(P.thigh, length_m=0.26),
        trunk=dataclasses.replace(P.trunk, hip_pitch_m=0.45, mass_kg=25.0),
    )
    m = _compile(p)
    assert abs(m.actuator("lf_thigh_cap").gainprm[0] - math.pi * 0.04**2 / 4) < EXACT
    assert m.body("lf_thigh_tube").mass[0] == 0.3 and m.body("trunk").mass[0] == 25.0
    np.testing.assert_allclose(m.body("lf_shank").pos, [-0.26, 0, 0], atol=EXACT)
    np.testing.assert_allclose(m.body("lf_thigh").pos, [0.45, P.trunk.hip_half_width_m, 0], atol=EXACT)


def test_middle_hips_stand_at_their_own_half_width():
    p = dataclasses.replace(P, trunk=dataclasses.replace(P.trunk, hip_half_width_m=0.2, middle_hip_half_width_m=0.4))
    m = _compile(p)
    np.testing.assert_allclose(m.body("lm_thigh").pos, [0, 0.4, 0], atol=EXACT)
    np.testing.assert_allclose(m.body("rm_thigh").pos, [0, -0.4, 0], atol=EXACT)
    np.testing.assert_allclose(m.body("rf_thigh").pos, [P.trunk.hip_pitch_m, -0.2, 0], atol=EXACT)


# ----- the home keyframe -----


def test_home_keyframe_is_the_start_of_step_stance(model):
    key = model.key("home")
    q = key.qpos
    lt, ls = P.cylinder.length_max_m, P.cylinder.length_max_m
    for leg in actions.LEGS:
        adr = lambda name: model.jnt_qposadr[model.joint(f"{leg}_{name}").id]  # noqa: E731
        assert abs(q[adr("thigh")] - math.radians(-85.557)) < 1e-5  # Sec. 6: -85.56 deg at 248 mm
        assert abs(q[adr("shank")] - math.radians(-60.145)) < 1e-5  # the stance stop, 248 mm
        assert abs(q[adr("thigh_stroke")] - P.cylinder.stroke_m) < EXACT and abs(q[adr("shank_stroke")] - P.cylinder.stroke_m) < EXACT
        assert abs(q[adr("thigh_tube")] - float(kinematics.parallel_pendulum("thigh", lt).theta2)) < EXACT
        assert abs(q[adr("shank_tube")] - float(kinematics.parallel_pendulum("shank", ls).theta2)) < EXACT
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, key.id)
    mujoco.mj_kinematics(model, d)
    for leg in actions.LEGS:
        # the feet touch the floor: sphere centre one radius up (to round-off)
        assert abs(d.site(f"{leg}_foot").xpos[2] - P.foot.radius_m) < 1e-12
        for joint in actions.JOINTS:
            assert np.linalg.norm(d.site(f"{leg}_{joint}_rod_end").xpos - d.site(f"{leg}_{joint}_cyl_end").xpos) < 1e-12
    np.testing.assert_allclose(key.act, key.ctrl)
    assert key.ctrl.max() <= P.valve.p_max_Pa


def test_holding_pressures_hold_with_margin():
    """The knee's cap pressure covers the static need of the most loaded (rear) leg 1.5 times over."""
    hold = statics.holding_pressures(params=P)
    loads = statics.foot_loads(params=P)
    W = (P.trunk.mass_kg + 6 * 1.876) * P.gravity_m_s2
    assert abs(sum(loads.values()) - W) < 1e-9
    assert loads["lr"] > loads["lm"] > loads["lf"]  # the feet stand 260 mm ahead of the hips
    knee, thigh = hold["lr_shank_cap"], hold["lr_thigh_cap"]
    th_t, th_s = (float(kinematics.joint_angle(j, P.cylinder.length_max_m)) for j in ("thigh", "shank"))
    foot = kinematics.foot_position(th_t, th_s)
    knee_pos = kinematics.knee_position(th_t)
    torque = (foot[0] - knee_pos[0]) * loads["lr"]  # the floor's push about the knee, clockwise
    force = -torque / float(kinematics.length_gradient("shank", th_s))
    assert 1.4 * force < knee * P.cylinder.cap_area_m2 < 1.8 * force
    assert thigh == P.valve.p_min_Pa  # the load presses the thigh cylinder onto its stop by itself
    assert all(v == 0.0 for k, v in hold.items() if k.endswith("_rod"))
    assert max(hold.values()) <= P.valve.p_max_Pa
    heavy = dataclasses.replace(P, trunk=dataclasses.replace(P.trunk, mass_kg=150.0))
    with pytest.raises(ParameterError):
        statics.holding_pressures(params=heavy)


def test_stance_rig_is_the_stance_models_mechanism():
    """rig="stance": trunk on x and z slides only (it cannot rotate), one leg's share of the tripod's
    load, the foot pinned at its home position and off the floor, the knee locked on its stance stop."""
    m = _compile(rig="stance")
    O = mujoco.mjtObj
    trunk = _id(m, O.mjOBJ_BODY, "trunk")
    assert m.body_mass[trunk] == pytest.approx((P.trunk.mass_kg + 3 * robot_mass.leg_mass(params=P)) / 3, rel=EXACT)
    slides = [j for j in range(m.njnt) if m.jnt_bodyid[j] == trunk]
    assert [mujoco.mj_id2name(m, O.mjOBJ_JOINT, j) for j in slides] == ["root_x", "root_z"]
    assert all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE for j in slides)
    np.testing.assert_array_equal(m.jnt_axis[slides], [[1, 0, 0], [0, 0, 1]])
    assert m.nbody == 1 + 1 + 6  # world, trunk, one leg
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, _id(m, O.mjOBJ_KEY, "home"))
    mujoco.mj_forward(m, d)
    pivot, foot = _id(m, O.mjOBJ_SITE, "lf_foot_pivot"), _id(m, O.mjOBJ_SITE, "lf_foot")
    assert m.site_bodyid[pivot] == 0
    np.testing.assert_allclose(d.site_xpos[foot], d.site_xpos[pivot], atol=1e-12)
    assert d.site_xpos[pivot][2] == pytest.approx(P.foot.radius_m, abs=1e-12)  # the foot on the floor
    pin = _id(m, O.mjOBJ_EQUALITY, "lf_foot_pin")
    assert m.eq_type[pin] == mujoco.mjtEq.mjEQ_CONNECT and m.eq_active0[pin]
    knee = _id(m, O.mjOBJ_EQUALITY, "lf_shank_lock")
    assert m.eq_active0[knee] and m.eq_data[knee, 0] == pytest.approx(kinematics.stance_knee_angle(), abs=EXACT)
    assert not any(m.eq_active0[_id(m, O.mjOBJ_EQUALITY, n)] for n in ("lf_thigh_lock", "lf_thigh_stroke_lock", "lf_shank_stroke_lock"))
    assert m.geom_contype[_id(m, O.mjOBJ_GEOM, "lf_foot")] == 0
    with pytest.raises(ParameterError):
        twin_model.build(rig="stance", legs=("lf", "lm"))


def test_islands_off_by_default():
    """The robot is one constraint island: finding islands each step is switched off unless asked for."""
    flag = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    assert _compile().opt.disableflags & flag
    assert not _compile(options=twin_model.Options(islands=True)).opt.disableflags & flag


def test_links_collide_with_the_trunk_and_each_other():
    # The closed-gait legs on the paper's 1.9 m trunk box: the front and rear thighs stand 65 mm in
    # it. The model makes those contacts (before #17 only the feet had any); the hinged and pinned
    # pairs of part_excludes make none, and the paper's robot makes none at home.
    def part_contacts(params):
        twin = Twin(params=params, lag=False)
        m, d = twin.model, twin.data
        mujoco.mj_forward(m, d)
        name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g))  # noqa: E731
        return {(name(c.geom[0]), name(c.geom[1])): c.dist for c in d.contact[: d.ncon]
                if m.geom_contype[c.geom[0]] & twin_model.PART_BIT and m.geom_contype[c.geom[1]] & twin_model.PART_BIT}

    old = part_contacts(factories.robot(design="closed_gait", size_m=(1.90, 0.56, 0.10)))
    for leg in ("lf", "rf", "lr", "rr"):
        assert old[(f"{leg}_thigh_part", "trunk_part")] == pytest.approx(-0.065, abs=0.5e-3)
    assert not any("thigh_tube" in a or "thigh_tube" in b for a, b in old)  # excluded: hinged on the trunk
    assert part_contacts(factories.robot()) == {}
