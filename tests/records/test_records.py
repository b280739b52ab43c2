"""Records: the MCAP log (round trip, recovery, determinism, signals) and the Rerun recording.

Models are built from small XML strings here; one test logs the real hexapod's scene.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import jsonschema
import mujoco
import numpy as np
import pytest
import rerun.chunk
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from phr_sim.errors import RecordError
from phr_sim.records import (
    McapLog,
    RerunLog,
    body_local_poses,
    check_increasing,
    check_writable,
    exit_on_signal,
    quat_wxyz_to_xyzw,
    read_mcap,
    run_metadata,
    scene_from_model,
    transforms_from_data,
)
from phr_sim.records import mcap as rmcap

REPO = Path(__file__).resolve().parents[2]

# A trunk on a free joint with a rotated leg (capsule, hinge), a foot, a mesh and the other
# primitive kinds, and a fixed body, so that every code path of the scene and the tree is used.
TINY_XML = """
<mujoco model="tiny">
  <asset>
    <mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
    <material name="blue" rgba="0 0 1 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="trunk" pos="0 0 0.4">
      <freejoint name="root"/>
      <geom name="trunk_box" type="box" size="0.3 0.15 0.05" rgba="1 0 0 1"/>
      <geom name="trunk_ball" type="ellipsoid" size="0.05 0.04 0.03" pos="0.3 0 0" material="blue"/>
      <geom name="collision_only" type="box" size="0.31 0.16 0.06" group="3"/>
      <body name="lf_thigh" pos="0.3 0.15 0" quat="0.7071067811865476 0 0 0.7071067811865476">
        <joint name="lf_thigh" type="hinge" axis="1 0 0"/>
        <geom name="lf_thigh_link" type="capsule" fromto="0 0 0  0 0 -0.2" size="0.02"/>
        <body name="lf_shank" pos="0 0 -0.2">
          <joint name="lf_shank" type="hinge" axis="1 0 0"/>
          <geom name="lf_shank_link" type="cylinder" size="0.015 0.1" pos="0 0 -0.1"/>
          <body name="lf_foot" pos="0 0 -0.2">
            <geom name="lf_foot" type="sphere" size="0.02"/>
          </body>
        </body>
      </body>
      <body name="box_mount" pos="-0.3 0 0.05">
        <geom name="tet" type="mesh" mesh="tet"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

QUAT_XML = """
<mujoco>
  <worldbody>
    <body name="base" pos="1 2 3" quat="0.7071067811865476 0 0 0.7071067811865476">
      <joint name="hinge" type="hinge" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.1"/>
      <body name="tip" pos="0 0.5 0"><geom type="sphere" size="0.05"/></body>
    </body>
  </worldbody>
</mujoco>
"""

JOINTS = [f"{leg}_{j}" for leg in ("lf", "lm", "lr", "rf", "rm", "rr") for j in ("thigh", "shank")]
CHAMBERS = [f"{n}_{c}" for n in JOINTS for c in ("cap", "rod")]


@pytest.fixture(scope="module")
def tiny():
    return mujoco.MjModel.from_xml_string(TINY_XML)


def _rot_xyzw(q):
    """Rotation matrix of a scalar-last quaternion, written out independently of the module."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _frames(n, seed=0):
    """n frames of joint, chamber, trunk and prediction data (deterministic)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        q = rng.normal(size=4)
        out.append(dict(
            t=k * 1e-3,
            q=rng.normal(size=12), qd=rng.normal(size=12), tau=rng.normal(size=12),
            cyl=rng.uniform(0.0, 1e6, size=(6, 24)),
            pos=rng.normal(size=3), quat=q / np.linalg.norm(q), v=rng.normal(size=3), w=rng.normal(size=3),
            pq=rng.normal(size=12), pqd=rng.normal(size=12),
        ))
    return out


def _write(path, frames, model=None, data=None, metadata=None, on_frame=None, **kw):
    """Write ``frames`` to an MCAP log; with a model, also /tf of its pose, after which
    ``on_frame(frame, data)`` sees the data the log's transforms were taken from."""
    with McapLog(path, metadata=metadata, **kw) as log:
        if model is not None:
            log.scene(model)
        for k, f in enumerate(frames):
            log.joints(f["t"], JOINTS, f["q"], f["qd"], f["tau"])
            log.cylinders(f["t"], CHAMBERS, *f["cyl"])
            log.trunk(f["t"], f["pos"], f["quat"], f["v"], f["w"])
            log.prediction(f["t"], JOINTS, f["pq"], f["pqd"])
            if model is not None:
                data.qpos[7:] = 0.3 * math.sin(0.01 * k) * np.array([1.0, -1.0])
                data.qpos[:3] = f["pos"]
                data.qpos[3:7] = f["quat"]
                mujoco.mj_kinematics(model, data)
                log.transforms(f["t"], model, data)
                if on_frame is not None:
                    on_frame(f, data)
    return path


# --------------------------------------------------------------------------------------------
# MCAP round trip
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("tf_batch", [True, False])
def test_round_trip_every_topic_is_exact(tmp_path, tiny, tf_batch):
    """What goes in comes out bit for bit: JSON floats are written with repr (shortest exact).
    /tf as one FrameTransforms per frame or one FrameTransform per body reads back the same."""
    data = mujoco.MjData(tiny)
    frames = _frames(40)
    frames[3]["tau"][5] = np.nan  # a non-finite value is written as null and read back as NaN
    meta = {"params": {"cylinder": {"bore_m": 0.032}}, "argv": ["phr", "walk"], "note": "x"}
    path = tmp_path / "run.mcap"

    # Reference /tf, computed as the log does it, frame by frame.
    ref_tf = []
    _write(path, frames, tiny, data, meta, tf_batch=tf_batch,
           on_frame=lambda f, d: ref_tf.append(transforms_from_data(tiny, d, f["t"])))

    r = read_mcap(path)
    n_tf = 40 if tf_batch else 40 * (tiny.nbody - 1)
    assert r["status"] == {"complete": True, "error": None, "messages": 4 * 40 + 1 + n_tf}
    assert r["metadata"]["phr"] == meta

    t_ns = np.array([round(f["t"] * 1e9) for f in frames])
    j = r["/phr/joints"]
    np.testing.assert_array_equal(j["t_ns"], t_ns)
    assert j["name"] == JOINTS
    for key, fk in (("position", "q"), ("velocity", "qd"), ("effort", "tau")):
        np.testing.assert_array_equal(j[key], np.array([f[fk] for f in frames]))
    assert np.isnan(j["effort"][3, 5]) and np.isfinite(np.delete(j["effort"].ravel(), 3 * 12 + 5)).all()

    c = r["/phr/cylinders"]
    assert c["name"] == CHAMBERS
    for i, key in enumerate(("length", "velocity", "force", "command_Pa", "pressure_Pa", "gas_kg")):
        np.testing.assert_array_equal(c[key], np.array([f["cyl"][i] for f in frames]))

    tr = r["/phr/trunk"]
    np.testing.assert_array_equal(tr["position"], [f["pos"] for f in frames])
    np.testing.assert_array_equal(tr["orientation"], [f["quat"] for f in frames])  # w first, as given
    np.testing.assert_array_equal(tr["linear_velocity"], [f["v"] for f in frames])
    np.testing.assert_array_equal(tr["angular_velocity"], [f["w"] for f in frames])

    p = r["/phr/prediction"]
    assert p["name"] == JOINTS
    np.testing.assert_array_equal(p["position"], [f["pq"] for f in frames])
    np.testing.assert_array_equal(p["velocity"], [f["pqd"] for f in frames])

    tf = r["/tf"]
    np.testing.assert_array_equal(tf["t_ns"], t_ns)
    assert tf["child_frame_id"] == [m["child_frame_id"] for m in ref_tf[0]]
    assert tf["child_frame_id"] == ["trunk", "lf_thigh", "lf_shank", "lf_foot", "box_mount"]
    assert tf["parent_frame_id"] == ["world", "trunk", "lf_thigh", "lf_shank", "trunk"]
    for k, msgs in enumerate(ref_tf):
        for b, m in enumerate(msgs):
            tl, rot = m["translation"], m["rotation"]
            np.testing.assert_array_equal(tf["translation"][k, b], [tl["x"], tl["y"], tl["z"]])
            np.testing.assert_array_equal(tf["rotation"][k, b], [rot["x"], rot["y"], rot["z"], rot["w"]])

    scene = r["/phr/scene"]
    assert scene["t_ns"].tolist() == [0]
    assert scene["messages"] == [scene_from_model(tiny)]


@settings(max_examples=40)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=12, max_size=12))
def test_any_finite_float_survives_the_round_trip(tmp_path_factory, values):
    """Bit-exact for every finite double, subnormals and -0.0 included."""
    path = tmp_path_factory.mktemp("h") / "h.mcap"
    with McapLog(path) as log:
        log.joints(0.5, JOINTS, values, values, values)
    got = read_mcap(path)["/phr/joints"]["position"][0]
    assert [v.hex() for v in got.tolist()] == [float(v).hex() for v in values]


@pytest.mark.parametrize("tf_batch", [True, False])
def test_messages_follow_the_published_schemas(tmp_path, tiny, tf_batch):
    """Every message validates against the JSON schema stored with its channel."""
    data = mujoco.MjData(tiny)
    path = _write(tmp_path / "s.mcap", _frames(3), tiny, data, tf_batch=tf_batch)
    checked = set()
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            checked.add((channel.topic, schema.name))
    assert checked == {
        ("/phr/joints", "phr.JointState"), ("/phr/cylinders", "phr.CylinderState"),
        ("/phr/trunk", "phr.Trunk"), ("/phr/prediction", "phr.JointPrediction"),
        ("/tf", "foxglove.FrameTransforms" if tf_batch else "foxglove.FrameTransform"),
        ("/phr/scene", "foxglove.SceneUpdate"),
    }
    # A message with a field missing must fail, or the check above proves nothing.
    bad = transforms_from_data(tiny, data)[0]
    del bad["rotation"]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, rmcap.FRAME_TRANSFORM_SCHEMA)


def _foxglove_parse(schema, where="root"):
    """The rules of Foxglove's JSON-schema reader (foxglove/studio,
    packages/mcap-support/src/parseJsonSchema.ts): objects need ``properties``; a field is a
    boolean, string, number, integer, object, array of those, or a ``oneOf`` of numeric
    consts. Anything else (``"type": ["number", "null"]`` for one) makes Foxglove reject the
    channel, so our schemas must pass this."""
    assert schema.get("type") == "object", where
    for name, field in schema["properties"].items():
        here = f"{where}.{name}"
        if "oneOf" in field:
            assert all(isinstance(alt.get("const"), (int, float)) for alt in field["oneOf"]), here
        elif field.get("type") == "object":
            _foxglove_parse(field, here)
        elif field.get("type") == "array":
            item = field["items"]
            assert item.get("type") in ("boolean", "string", "number", "integer", "object"), here
            if item["type"] == "object":
                _foxglove_parse(item, here)
        else:
            assert field.get("type") in ("boolean", "string", "number", "integer"), here


def test_schemas_are_readable_by_foxglove():
    for schema in (*rmcap._SCHEMAS.values(), rmcap.FRAME_TRANSFORMS_SCHEMA):
        _foxglove_parse(schema, schema["title"])
    with pytest.raises(AssertionError):  # the checker does catch what Foxglove rejects
        _foxglove_parse({"type": "object", "properties": {"q": {"type": "array", "items": {"type": ["number", "null"]}}}})


def test_foxglove_layout_refers_to_what_the_log_writes():
    """docs/foxglove_layout.json cannot be opened in Foxglove here; check what can be checked:
    its panel tree, and that every plotted path is a field of a topic we write, with an index
    inside the twin's joint/chamber order (actions.LEGS x JOINTS x CHAMBERS)."""
    from phr_sim.robot import actions

    joints = [f"{leg}_{j}" for leg in actions.LEGS for j in actions.JOINTS]
    chambers = [f"{n}_{c}" for n in joints for c in actions.CHAMBERS]
    assert joints == JOINTS and chambers == CHAMBERS
    layout = json.loads((REPO / "docs" / "foxglove_layout.json").read_text())
    ids = set()

    def walk(node):
        if isinstance(node, str):
            ids.add(node)
        else:
            assert node["direction"] in ("row", "column")
            walk(node["first"])
            walk(node["second"])

    walk(layout["layout"])
    assert ids == set(layout["configById"])
    three_d = layout["configById"]["3D!phr"]
    assert set(three_d["topics"]) <= set(rmcap.TOPICS.values())
    plotted = 0
    for pid, cfg in layout["configById"].items():
        for p in cfg.get("paths", []):
            m = re.fullmatch(r"(/[\w/]+)\.(\w+)\[(\d+)\]", p["value"])
            assert m, p["value"]
            topic, field, idx = m.group(1), m.group(2), int(m.group(3))
            assert field in rmcap._SCHEMAS[topic]["properties"], p["value"]
            names = chambers if topic == "/phr/cylinders" else joints
            assert p["label"].split()[0] == names[idx], p  # the label names the entry plotted
            plotted += 1
    assert plotted >= 12 + 24


def test_scene_has_each_geom_where_mujoco_puts_it(tiny):
    """Sizes are MuJoCo's half sizes doubled; capsule caps at the fromto ends; mesh in place."""
    scene = scene_from_model(tiny)
    ent = {e["frame_id"]: e for e in scene["entities"]}
    assert set(ent) == {"world", "trunk", "lf_thigh", "lf_shank", "lf_foot", "box_mount"}
    assert all(e["frame_locked"] and e["lifetime"] == {"sec": 0, "nsec": 0} for e in ent.values())
    # The group-3 collision box is not drawn: the trunk has exactly its visual box.
    assert [c["size"] for c in ent["trunk"]["cubes"]] == [{"x": 0.6, "y": 0.3, "z": 0.1}]
    assert ent["trunk"]["spheres"][0]["size"] == {"x": 0.1, "y": 0.08, "z": 0.06}
    assert ent["trunk"]["spheres"][0]["color"] == {"r": 0.0, "g": 0.0, "b": 1.0, "a": 1.0}  # material
    cyl = ent["lf_thigh"]["cylinders"][0]
    assert cyl["size"] == pytest.approx({"x": 0.04, "y": 0.04, "z": 0.2})
    caps = sorted(s["pose"]["position"]["z"] for s in ent["lf_thigh"]["spheres"])
    assert caps == pytest.approx([-0.2, 0.0], abs=1e-12)
    assert ent["lf_shank"]["cylinders"][0]["pose"]["position"]["z"] == pytest.approx(-0.1)
    tri = ent["box_mount"]["triangles"][0]
    pose = tri["pose"]
    o = pose["orientation"]
    r = _rot_xyzw([o["x"], o["y"], o["z"], o["w"]])
    p0 = np.array([pose["position"][a] for a in "xyz"])
    pts = np.array([[v["x"], v["y"], v["z"]] for v in tri["points"]]) @ r.T + p0
    want = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
    # mesh_vert is float32 in MuJoCo: 1e-6 m.
    assert np.abs(pts[:, None, :] - want[None]).max(axis=2).min(axis=0).max() < 1e-6
    assert len(tri["indices"]) == 3 * tiny.mesh_facenum[0]


# --------------------------------------------------------------------------------------------
# Poses and quaternions
# --------------------------------------------------------------------------------------------

def test_local_poses_reproduce_the_model_and_the_world(tiny):
    """At qpos0 each body's pose in its parent is MJCF's pos/quat; composing gives xpos/xquat."""
    data = mujoco.MjData(tiny)
    mujoco.mj_kinematics(tiny, data)
    pos, quat = body_local_poses(tiny, data.xpos, data.xquat)
    np.testing.assert_allclose(pos[2:], tiny.body_pos[2:], atol=1e-12)
    np.testing.assert_allclose(quat[2:], tiny.body_quat[2:], atol=1e-12)

    data.qpos[:7] = [0.1, -0.2, 0.5, 0.9, 0.1, -0.3, 0.2]
    data.qpos[3:7] /= np.linalg.norm(data.qpos[3:7])
    data.qpos[7:] = [0.7, -1.1]
    mujoco.mj_kinematics(tiny, data)
    pos, quat = body_local_poses(tiny, data.xpos, data.xquat)
    for b in range(1, tiny.nbody):
        par = tiny.body_parentid[b]
        rp = _rot_xyzw(quat_wxyz_to_xyzw(data.xquat[par]))
        np.testing.assert_allclose(data.xpos[par] + rp @ pos[b], data.xpos[b], atol=1e-12)
        q = np.empty(4)
        mujoco.mju_mulQuat(q, data.xquat[par], quat[b])
        np.testing.assert_allclose(q, data.xquat[b], atol=1e-12)


def test_quaternion_convention_mujoco_wxyz_to_foxglove_and_rerun_xyzw(tmp_path):
    """MuJoCo writes w first, Foxglove and Rerun w last: a 90 deg turn about z then a hinge about
    the body's x must arrive as x, y, z, w and move the tip where MuJoCo puts it."""
    assert quat_wxyz_to_xyzw([1.0, 2.0, 3.0, 4.0]).tolist() == [2.0, 3.0, 4.0, 1.0]
    model = mujoco.MjModel.from_xml_string(QUAT_XML)
    data = mujoco.MjData(model)
    a = 0.4
    data.qpos[0] = a
    mujoco.mj_kinematics(model, data)
    want_wxyz = np.empty(4)
    mujoco.mju_mulQuat(want_wxyz, model.body_quat[1], np.array([math.cos(a / 2), math.sin(a / 2), 0, 0]))
    want_xyzw = want_wxyz[[1, 2, 3, 0]]
    # Tip at (0, 0.5, 0) in base: hinge about x -> (0, .5 cos a, .5 sin a); z turn -> (-.5 cos a, 0, .5 sin a).
    tip_world = np.array([1.0 - 0.5 * math.cos(a), 2.0, 3.0 + 0.5 * math.sin(a)])
    np.testing.assert_allclose(data.xpos[2], tip_world, atol=1e-12)

    path = tmp_path / "q.mcap"
    with McapLog(path) as log:
        log.transforms(0.0, model, data)
    tf = read_mcap(path)["/tf"]
    assert tf["child_frame_id"] == ["base", "tip"]
    np.testing.assert_allclose(tf["rotation"][0, 0], want_xyzw, atol=1e-12)
    r = _rot_xyzw(tf["rotation"][0, 0])
    np.testing.assert_allclose(tf["translation"][0, 0] + r @ tf["translation"][0, 1], tip_world, atol=1e-12)

    rrd = tmp_path / "q.rrd"
    with RerunLog(rrd, model) as rl:
        rl.transforms(0.0, model, data)
    rows = _rrd_rows(rrd, "/world/base", "Transform3D:quaternion")
    assert len(rows) == 1
    # Rerun stores float32: 1e-6.
    np.testing.assert_allclose(rows[0][0][0], want_xyzw, atol=1e-6)
    static_tip = _rrd_rows(rrd, "/world/base/tip", "Transform3D:translation", static=True)
    np.testing.assert_allclose(static_tip[0][0], [0.0, 0.5, 0.0], atol=1e-7)


# --------------------------------------------------------------------------------------------
# Time, errors, paths
# --------------------------------------------------------------------------------------------

def test_check_increasing():
    check_increasing([0.0, 1e-9, 1.0])
    check_increasing([])
    with pytest.raises(RecordError, match="index 2"):
        check_increasing([0.0, 0.1, 0.1])
    with pytest.raises(RecordError, match="index 1"):
        check_increasing(np.array([3, 2]))


def test_writer_rejects_bad_input(tmp_path):
    with McapLog(tmp_path / "e.mcap") as log:
        log.joints(0.1, JOINTS, np.zeros(12), np.zeros(12), np.zeros(12))
        with pytest.raises(RecordError, match="time must increase"):
            log.joints(0.1, JOINTS, np.zeros(12), np.zeros(12), np.zeros(12))
        with pytest.raises(RecordError, match="names must stay the same"):
            log.joints(0.2, JOINTS[::-1], np.zeros(12), np.zeros(12), np.zeros(12))
        with pytest.raises(RecordError, match="wrong shape"):
            log.joints(0.3, JOINTS, np.zeros(11), np.zeros(12), np.zeros(12))
        with pytest.raises(RecordError, match="non-negative"):
            log.trunk(-1.0, np.zeros(3), [1, 0, 0, 0], np.zeros(3), np.zeros(3))
    with pytest.raises(RecordError, match="closed"):
        log.joints(1.0, JOINTS, np.zeros(12), np.zeros(12), np.zeros(12))
    with pytest.raises(RecordError, match="cannot be stored as JSON"):
        McapLog(tmp_path / "m.mcap", metadata={"params": object()})


def test_a_full_disk_is_a_record_error():
    """/dev/full accepts the open and fails every write with ENOSPC (Linux)."""
    log = McapLog("/dev/full")
    log.joints(0.0, JOINTS, np.zeros(12), np.zeros(12), np.zeros(12))
    with pytest.raises(RecordError, match="cannot write /dev/full.*No space left"):
        log.close()


def test_check_writable_fails_before_work_with_path_and_reason(tmp_path):
    (tmp_path / "afile").write_text("keep")
    cases = {
        tmp_path / "missing" / "run.mcap": "does not exist",
        tmp_path: "directory",
        tmp_path / "afile" / "run.mcap": "not a directory",
    }
    for path, reason in cases.items():
        with pytest.raises(RecordError) as ei:
            check_writable(path)
        assert str(path) in str(ei.value) and reason in str(ei.value)
    good = tmp_path / "run.mcap"
    assert check_writable(good) == good and not good.exists()  # the probe leaves nothing behind
    assert check_writable(tmp_path / "afile") and (tmp_path / "afile").read_text() == "keep"
    with pytest.raises(RecordError, match="cannot write"):
        McapLog(tmp_path / "missing" / "run.mcap")
    with pytest.raises(RecordError, match="does not exist"):
        RerunLog(tmp_path / "missing" / "run.rrd")


def test_run_metadata_has_version_argv_commit_and_fails_quietly_without_git(monkeypatch):
    meta = run_metadata(params={"a": np.float64(1.5), "b": {"c": np.arange(2)}}, argv=["phr", "walk", "--json"])
    assert meta["params"] == {"a": 1.5, "b": {"c": [0, 1]}}
    assert meta["argv"] == ["phr", "walk", "--json"]
    assert isinstance(meta["version"], str) and meta["version"]
    assert meta["git_commit"] is None or (len(meta["git_commit"]) == 40 and int(meta["git_commit"], 16) >= 0)
    json.dumps(meta)  # storable as it is
    monkeypatch.setenv("PATH", "")
    assert run_metadata(params={}, argv=[])["git_commit"] is None


# --------------------------------------------------------------------------------------------
# Crash safety and determinism
# --------------------------------------------------------------------------------------------

def test_same_inputs_give_byte_identical_files(tmp_path, tiny):
    meta = run_metadata(params={"seed": 1}, argv=["phr", "replay"])
    frames = _frames(300)
    a = _write(tmp_path / "a.mcap", frames, tiny, mujoco.MjData(tiny), meta).read_bytes()
    b = _write(tmp_path / "b.mcap", frames, tiny, mujoco.MjData(tiny), meta).read_bytes()
    assert a == b
    assert len(make_reader(io.BytesIO(a)).get_summary().chunk_indexes) > 3  # boundaries exercised
    frames[-1]["q"][0] += 1e-12  # and a change anywhere shows
    assert _write(tmp_path / "c.mcap", frames, tiny, mujoco.MjData(tiny), meta).read_bytes() != a


def test_truncated_or_damaged_file_gives_back_what_came_before(tmp_path, tiny):
    """Cut at many offsets: never an exception, always an exact prefix, growing with the cut;
    cutting only the footer loses nothing."""
    frames = _frames(400)
    full_path = _write(tmp_path / "full.mcap", frames, tiny, mujoco.MjData(tiny), {"run": "t"})
    blob = full_path.read_bytes()
    full = read_mcap(full_path)
    n_full = len(full["/phr/joints"]["t"])
    assert full["status"]["complete"] and n_full == 400

    cut = tmp_path / "cut.mcap"
    counts = []
    for frac in (0.0, 0.001, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99):
        size = int(frac * len(blob))
        cut.write_bytes(blob[:size])
        r = read_mcap(cut)
        assert not r["status"]["complete"] and r["status"]["error"]
        j = r.get("/phr/joints", {"t": np.zeros(0), "position": np.zeros((0, 12))})
        n = len(j["t"])
        counts.append(n)
        np.testing.assert_array_equal(j["position"], full["/phr/joints"]["position"][:n])
        check_increasing(j["t"], "joint times")
        if "/tf" in r:
            k = len(r["/tf"]["t"])
            np.testing.assert_array_equal(r["/tf"]["rotation"], full["/tf"]["rotation"][:k])
        if frac >= 0.25:
            assert r["metadata"] == {"phr": {"run": "t"}}
            # Loss is bounded by one chunk plus the flush interval, far from everything.
            assert n >= 0.5 * frac * n_full
    assert counts == sorted(counts) and counts[0] == 0 and counts[-1] > 0

    # Only the end (summary, footer) cut: the data are all there.
    cut.write_bytes(blob[: len(blob) - 8])
    assert len(read_mcap(cut)["/phr/joints"]["t"]) == n_full

    # A flipped byte in the middle fails the chunk CRC: reading stops there, quietly.
    bad = bytearray(blob)
    bad[len(blob) // 2] ^= 0xFF
    cut.write_bytes(bytes(bad))
    r = read_mcap(cut)
    n = len(r["/phr/joints"]["t"])
    assert not r["status"]["complete"] and 0 < n < n_full
    np.testing.assert_array_equal(r["/phr/joints"]["position"], full["/phr/joints"]["position"][:n])


_CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from phr_sim.records import McapLog, exit_on_signal
    names = [f"j{i}" for i in range(12)]
    with McapLog(sys.argv[1], metadata={"argv": sys.argv[1:]}) as log, exit_on_signal(log):
        k = 0
        while True:
            t = k * 1e-3
            q = np.sin(t + np.arange(12))
            log.joints(t, names, q, -q, 2 * q)
            k += 1
            if k == 300:
                print("ready", flush=True)
""")


@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_finishes_the_file_and_exits_with_128_plus_signum(tmp_path, sig, code):
    path = tmp_path / "sig.mcap"
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=REPO)
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == code, err
    assert err == ""  # no traceback: a clean exit
    r = read_mcap(path)
    assert r["status"]["complete"], r["status"]
    j = r["/phr/joints"]
    assert len(j["t"]) >= 300
    check_increasing(j["t"], "joint times")
    np.testing.assert_array_equal(j["velocity"], -j["position"])


@pytest.mark.slow
def test_signal_inside_a_write_waits_for_the_write(tmp_path):
    """In-process: a SIGINT raised while the log is writing is held until the write is done."""
    path = tmp_path / "d.mcap"
    log = McapLog(path)
    before = signal.getsignal(signal.SIGINT)
    reached = False
    with pytest.raises(SystemExit) as ei:
        with exit_on_signal(log):
            log.joints(0.0, JOINTS, np.zeros(12), np.zeros(12), np.zeros(12))
            with rmcap._critical():
                signal.raise_signal(signal.SIGINT)
                reached = True
            pytest.fail("the deferred signal was not raised")
    assert ei.value.code == 130 and reached and log.closed
    assert signal.getsignal(signal.SIGINT) is before  # handlers restored
    assert read_mcap(path)["status"]["complete"]


# --------------------------------------------------------------------------------------------
# Rerun
# --------------------------------------------------------------------------------------------

def _rrd_rows(path, entity, column, static=False):
    rows = []
    for ch in rerun.chunk.RrdReader(str(path)).stream():
        if ch.entity_path == entity and ch.is_static == static:
            d = ch.to_record_batch().to_pydict()
            if column in d:
                t = d.get("sim_time", [None] * len(d[column]))
                rows.extend(zip(d[column], t))
    rows.sort(key=lambda r: (r[1] is not None, r[1]))
    return [r[0] for r in rows] if static else rows


def test_rrd_recording_verifies_and_holds_the_series(tmp_path, tiny):
    data = mujoco.MjData(tiny)
    path = tmp_path / "run.rrd"
    frames = _frames(60)
    names = ["lf_thigh", "lf_shank"]
    with RerunLog(path, tiny, flush_every_s=0.02) as rl:
        for k, f in enumerate(frames):
            data.qpos[7:] = f["q"][:2]
            mujoco.mj_kinematics(tiny, data)
            rl.joints(f["t"], names, f["q"][:2], f["qd"][:2], f["tau"][:2])
            rl.prediction(f["t"], names, f["pq"][:2], f["pqd"][:2])
            rl.cylinders(f["t"], CHAMBERS, *f["cyl"])
            rl.trunk(f["t"], f["pos"], f["quat"], f["v"], f["w"])
            rl.transforms(f["t"], tiny, data)
    rerun_cli = [sys.executable, "-m", "rerun"]
    out = subprocess.run([*rerun_cli, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "verified without error" in out.stdout + out.stderr, out

    reader = rerun.chunk.RrdReader(str(path))
    assert len(reader.blueprints()) == 1  # the default blueprint went into the file

    twin = _rrd_rows(path, "/plots/joint_rad/lf_shank/twin", "Scalars:scalars")
    pred = _rrd_rows(path, "/plots/joint_rad/lf_shank/prediction", "Scalars:scalars")
    assert [r[0][0] for r in twin] == [f["q"][1] for f in frames]  # float64: exact
    assert [r[0][0] for r in pred] == [f["pq"][1] for f in frames]
    assert [r[1].total_seconds() for r in twin] == pytest.approx([f["t"] for f in frames], abs=1e-9)
    p = _rrd_rows(path, "/plots/pressure_Pa/rr_shank_rod/measured", "Scalars:scalars")
    assert [r[0][0] for r in p] == [f["cyl"][4][23] for f in frames]

    # Joint angle in the 3D tree: lf_shank's rotation about its hinge (x) is the logged angle.
    rot = _rrd_rows(path, "/world/trunk/lf_thigh/lf_shank", "Transform3D:quaternion")
    assert len(rot) == 60
    angles = [2 * math.atan2(r[0][0][0], r[0][0][3]) for r in rot]
    np.testing.assert_allclose(angles, [f["q"][1] for f in frames], atol=1e-6)
    # Fixed bodies are static, moving ones are not.
    assert _rrd_rows(path, "/world/trunk/box_mount", "Transform3D:translation", static=True)
    assert not _rrd_rows(path, "/world/trunk/box_mount", "Transform3D:translation")
    geoms = {ch.entity_path for ch in reader.stream() if "/geoms/" in ch.entity_path}
    assert geoms == {"/world/geoms/floor", "/world/trunk/geoms/trunk_box", "/world/trunk/geoms/trunk_ball",
                     "/world/trunk/lf_thigh/geoms/lf_thigh_link", "/world/trunk/lf_thigh/lf_shank/geoms/lf_shank_link",
                     "/world/trunk/lf_thigh/lf_shank/lf_foot/geoms/lf_foot", "/world/trunk/box_mount/geoms/tet"}


def test_real_hexapod_scene_logs_to_both(tmp_path):
    """The robot's own model: every visual geom reaches the Foxglove scene and the recording."""
    xml = REPO / "models" / "phr.xml"
    if xml.exists():
        model = mujoco.MjModel.from_xml_path(str(xml))
    else:
        from phr_sim.twin import model as twin_model

        model = twin_model.build().compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n_prims = len(rmcap.geoms_of(model))
    assert n_prims >= 12  # at least a link per joint
    with McapLog(tmp_path / "phr.mcap") as log:
        log.scene(model)
        log.transforms(0.0, model, data)
    r = read_mcap(tmp_path / "phr.mcap")
    msg = r["/phr/scene"]["messages"][0]
    jsonschema.validate(msg, rmcap.SCENE_UPDATE_SCHEMA)
    frames = set(r["/tf"]["child_frame_id"]) | {"world"}
    assert {e["frame_id"] for e in msg["entities"]} <= frames  # every entity hangs on a /tf frame
    with RerunLog(tmp_path / "phr.rrd", model) as rl:
        rl.transforms(0.0, model, data)
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(tmp_path / "phr.rrd")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out
    geoms = {ch.entity_path for ch in rerun.chunk.RrdReader(str(tmp_path / "phr.rrd")).stream()
             if "/geoms/" in ch.entity_path}
    infinite_planes = sum(1 for g in rmcap.geoms_of(model) if g.kind == "plane" and g.size[0] == 0)
    assert len(geoms) == n_prims - infinite_planes

