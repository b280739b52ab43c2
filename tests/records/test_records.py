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

import foxglove.messages as fm
import mujoco
import numpy as np
import pytest
import rerun.chunk
from google.protobuf.json_format import MessageToDict
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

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
)
from phr_sim.records import common as rcommon
from phr_sim.records import mcap as rmcap
from phr_sim.records import scene as rscene
from phr_sim.records.rerun import body_paths as rerun_body_paths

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

def _as_dict(message):
    """An SDK message as read_mcap gives it back: protobuf decoded with its own schema, as a dict."""
    schema = type(message).get_schema()
    decode = DecoderFactory().decoder_for("protobuf", Schema(id=1, name=schema.name, encoding=schema.encoding, data=schema.data))
    return MessageToDict(decode(message.encode()), preserving_proto_field_name=True,
                         always_print_fields_with_no_presence=True)


def test_round_trip_every_topic_is_exact(tmp_path, tiny):
    """What goes in comes out bit for bit (protobuf doubles, non-finite ones included), but the
    trunk's velocities, which the file holds in the trunk's frame (foxglove.Odometry)."""
    data = mujoco.MjData(tiny)
    frames = _frames(40)
    frames[3]["tau"][5] = np.nan  # protobuf keeps a NaN
    frames[4]["cyl"][2][7] = np.inf  # and an infinity, on the channel of our own schema too
    meta = {"params": {"cylinder": {"bore_m": 0.032}}, "argv": ["phr", "walk"], "note": "x"}
    path = tmp_path / "run.mcap"

    # Reference /tf poses, taken from the data the log saw, frame by frame.
    ref_tf = []
    _write(path, frames, tiny, data, meta, on_frame=lambda f, d: ref_tf.append(body_local_poses(tiny, d.xpos, d.xquat)))

    r = read_mcap(path)
    assert r["status"] == {"complete": True, "error": None, "messages": 5 * 40 + 1}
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
    # Turned into the trunk frame and back: a few ulps.
    np.testing.assert_allclose(tr["linear_velocity"], [f["v"] for f in frames], rtol=0, atol=1e-14)
    np.testing.assert_allclose(tr["angular_velocity"], [f["w"] for f in frames], rtol=0, atol=1e-14)

    p = r["/phr/prediction"]
    assert p["name"] == JOINTS
    np.testing.assert_array_equal(p["position"], [f["pq"] for f in frames])
    np.testing.assert_array_equal(p["velocity"], [f["pqd"] for f in frames])

    tf = r["/tf"]
    np.testing.assert_array_equal(tf["t_ns"], t_ns)
    assert tf["child_frame_id"] == ["trunk", "lf_thigh", "lf_shank", "lf_foot", "box_mount"]
    assert tf["parent_frame_id"] == ["world", "trunk", "lf_thigh", "lf_shank", "trunk"]
    for k, (pos, quat) in enumerate(ref_tf):
        np.testing.assert_array_equal(tf["translation"][k], pos[1:])
        np.testing.assert_array_equal(tf["rotation"][k], quat_wxyz_to_xyzw(quat[1:]))

    scene = r["/phr/scene"]
    assert scene["t_ns"].tolist() == [0]
    assert scene["messages"] == [_as_dict(scene_from_model(tiny))]


@settings(max_examples=40)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=12, max_size=12))
def test_any_finite_float_survives_the_round_trip(tmp_path_factory, values):
    """Bit-exact for every finite double, subnormals and -0.0 included."""
    path = tmp_path_factory.mktemp("h") / "h.mcap"
    with McapLog(path) as log:
        log.joints(0.5, JOINTS, values, values, values)
        log.cylinders(0.5, CHAMBERS[:12], values, values, values, values, values, values)
    r = read_mcap(path)
    for got in (r["/phr/joints"]["position"][0], r["/phr/cylinders"]["pressure_Pa"][0]):
        assert [v.hex() for v in got.tolist()] == [float(v).hex() for v in values]


def test_every_channel_is_in_foxglove_s_own_schema_or_ours(tmp_path, tiny):
    """Each channel carries the schema the Foxglove SDK publishes for its message type (protobuf)
    and every message decodes with it; /phr/cylinders, for which Foxglove has no schema, carries
    ours (protobuf too) and its messages decode with it to what was written."""
    data = mujoco.MjData(tiny)
    path = tmp_path / "s.mcap"
    frames = _frames(3)
    with McapLog(path) as log:
        log.scene(tiny)
        for f in frames:
            log.joints(f["t"], JOINTS, f["q"], f["qd"], f["tau"])
            log.cylinders(f["t"], CHAMBERS, *f["cyl"])
            log.trunk(f["t"], f["pos"], f["quat"], f["v"], f["w"])
            log.prediction(f["t"], JOINTS, f["pq"], f["pqd"])
            mujoco.mj_kinematics(tiny, data)
            log.transforms(f["t"], tiny, data)
        log.stage(0.0, "step 1: shank_lift", "start")
        log.valve(0.001, "lf_thigh_cap", 3.5e5)
    sdk = {"foxglove.JointStates": fm.JointStates, "foxglove.Odometry": fm.Odometry, "foxglove.Log": fm.Log,
           "foxglove.FrameTransforms": fm.FrameTransforms, "foxglove.SceneUpdate": fm.SceneUpdate}
    checked, cylinders = set(), []
    factory = DecoderFactory()
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            assert schema.name == rmcap.SCHEMAS[channel.topic], channel.topic
            own = sdk[schema.name].get_schema().data if schema.name in sdk else rmcap.CYLINDER_STATE_SCHEMA
            assert (schema.encoding, channel.message_encoding, schema.data) == ("protobuf", "protobuf", own)
            decoded = factory.decoder_for("protobuf", schema)(message.data)
            assert decoded.ByteSize() > 0
            if channel.topic == rmcap.TOPICS["cylinders"]:
                cylinders.append(decoded)
            checked.add(channel.topic)
    assert checked == set(rmcap.TOPICS.values())
    for m, f in zip(cylinders, frames, strict=True):
        assert list(m.name) == CHAMBERS
        for key, values in zip(rmcap.CYLINDER_FIELDS, f["cyl"], strict=True):
            assert list(getattr(m, key)) == values.tolist(), key


def _cylinder_state_class():
    """The message class protobuf itself builds from ``CYLINDER_STATE_SCHEMA``."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(rmcap.CYLINDER_STATE_SCHEMA).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(rmcap.SCHEMAS[rmcap.TOPICS["cylinders"]]))


def test_the_cylinder_schema_is_proto3_and_our_bytes_are_protobuf_s_own():
    """``phr.CylinderState``: the chambers' names, then a packed array of doubles per field, the
    fields the Foxglove layout plots (``/phr/cylinders.pressure_Pa[i]``); the bytes ``McapLog``
    writes are those protobuf's own encoder writes for the same message (NaN, -0.0 and
    infinities kept), and decode to it."""
    from google.protobuf import descriptor

    cls = _cylinder_state_class()
    fields = cls.DESCRIPTOR.fields
    assert [(f.name, f.number) for f in fields] == [("name", 1)] + [(k, i) for i, k in enumerate(rmcap.CYLINDER_FIELDS, start=2)]
    assert fields[0].type == descriptor.FieldDescriptor.TYPE_STRING
    assert all(f.type == descriptor.FieldDescriptor.TYPE_DOUBLE and f.is_packed for f in fields[1:])
    assert all(f.is_repeated for f in fields)
    rows = np.random.default_rng(3).normal(size=(2, 6, 3))
    rows[0, 1, 2], rows[1, 0, 0], rows[1, 4, 1] = np.nan, -0.0, -np.inf
    names = ["lf_thigh_cap", "", "r\u00e9"]
    layout = rmcap.wire.PackedLayout(head=b"".join(rmcap.wire.string(1, n) for n in names), numbers=(2, 3, 4, 5, 6, 7), count=3)
    for encoded, row in zip(layout.encode_many(rows), rows, strict=True):
        expected = cls(name=names, **{k: v.tolist() for k, v in zip(rmcap.CYLINDER_FIELDS, row)})
        assert encoded == expected.SerializeToString()
        back = cls.FromString(encoded)
        assert [[v.hex() for v in getattr(back, k)] for k in rmcap.CYLINDER_FIELDS] == [[v.hex() for v in r] for r in row.tolist()]


def test_a_file_from_before_the_cylinder_schema_still_reads(tmp_path):
    """Files written before /phr/cylinders had its protobuf schema hold one JSON object per
    message, with ``null`` where a value was not finite: ``read_mcap`` reads them the same way."""
    import foxglove

    path = tmp_path / "old.mcap"
    old = {"name": ["a", "b"], **{k: [float(i), None] for i, k in enumerate(rmcap.CYLINDER_FIELDS)}}
    context = foxglove.Context()
    with foxglove.open_mcap(path, context=context):
        channel = foxglove.Channel(rmcap.TOPICS["cylinders"], schema={"type": "object"}, message_encoding="json", context=context)
        channel.log(json.dumps(old).encode(), log_time=5)
    c = read_mcap(path)[rmcap.TOPICS["cylinders"]]
    assert c["name"] == ["a", "b"] and c["t_ns"].tolist() == [5]
    for i, k in enumerate(rmcap.CYLINDER_FIELDS):
        np.testing.assert_array_equal(c[k], [[float(i), np.nan]])


def test_stage_and_valve_events_are_foxglove_logs_in_time_order(tmp_path):
    """Stage edges and valve commands read back as written; two at one instant are allowed, a
    step back in time is not."""
    path = tmp_path / "e.mcap"
    with McapLog(path) as log:
        log.stage(0.0, "step 1: shank_lift", "start")
        log.valve(0.01, "lf_shank_cap", 350000.0)
        log.valve(0.01, "rf_shank_cap", 0.0)
        log.stage(0.1, "step 1: shank_lift", "end")
        with pytest.raises(RecordError, match="must not decrease"):
            log.valve(0.05, "lf_shank_cap", 0.0)
        with pytest.raises(RecordError, match="start or its end"):
            log.stage(0.2, "x", "middle")
    ev = read_mcap(path)["/phr/events"]
    assert ev["t_ns"].tolist() == [0, 10_000_000, 10_000_000, 100_000_000]
    assert ev["name"] == ["stage", "valve", "valve", "stage"]
    assert ev["message"] == ["step 1: shank_lift start", "lf_shank_cap 350000.0 Pa", "rf_shank_cap 0.0 Pa",
                             "step 1: shank_lift end"]


def test_a_block_of_events_is_written_as_its_events_one_by_one(tmp_path):
    """``events`` (the recorder's block of stage edges and valve commands) gives the messages and
    rows that ``stage`` and ``valve`` give called in turn; a bad row refuses the whole block."""
    rows = [(0.0, "stage", "step 1: shank_lift", "start"), (0.01, "valve", "lf_shank_cap", 350000.0),
            (0.01, "valve", "rf_shank_cap", 0.0), (0.1, "stage", "step 1: shank_lift", "end")]
    for name in ("block", "calls"):
        with McapLog(tmp_path / f"{name}.mcap") as log, RerunLog(tmp_path / f"{name}.rrd") as rl:
            for target in (log, rl):
                if name == "block":
                    target.events(rows)
                else:
                    for t, kind, who, value in rows:
                        getattr(target, kind)(t, who, value)
                with pytest.raises(RecordError, match="stage edge or a valve"):
                    target.events([(0.2, "valve", "lf_shank_cap", 0.0), (0.2, "pump", "p", 1.0)])
    block, calls = (read_mcap(tmp_path / f"{name}.mcap")["/phr/events"] for name in ("block", "calls"))
    assert block["t_ns"].tolist() == calls["t_ns"].tolist() == [0, 10_000_000, 10_000_000, 100_000_000]
    assert block["name"] == calls["name"] and block["message"] == calls["message"]
    for entity in ("/events/stages", "/events/valves"):
        block, calls = (_rrd_rows(tmp_path / f"{name}.rrd", entity, "TextLog:text") for name in ("block", "calls"))
        assert block == calls and len(block) == 2
    assert [r[0][0] for r in _rrd_rows(tmp_path / "block.rrd", "/events/valves", "TextLog:text")] == \
        ["lf_shank_cap 0.350 MPa", "rf_shank_cap 0.000 MPa"]


def test_foxglove_layout_is_the_sdk_s_and_refers_to_what_the_log_writes():
    """docs/foxglove_layout.json is the layout built from the Foxglove SDK's layout types (the
    current format: ``version``, ``content`` split/tab tree, typed panels), and every plotted path
    is a field of a topic we write: joints by name, chambers by an index inside the twin's order
    (actions.LEGS x JOINTS x CHAMBERS) that the series' label names."""
    from phr_sim.records import layout as rlayout
    from phr_sim.robot import actions

    joints = [f"{leg}_{j}" for leg in actions.LEGS for j in actions.JOINTS]
    assert joints == JOINTS and rlayout.chamber_names() == CHAMBERS
    text = (REPO / "docs" / "foxglove_layout.json").read_text()
    assert text == rlayout.layout_json(), "regenerate: python -m phr_sim.records.layout > docs/foxglove_layout.json"
    layout = json.loads(text)
    assert layout["version"] == 1
    panels = []

    def walk(node):
        kind = node["type"]
        if kind == "panel":
            panels.append(node)
        elif kind == "split":
            assert node["direction"] in ("row", "column")
            for item in node["items"]:
                walk(item["content"])
        else:
            assert kind == "tabs"
            for tab in node["tabs"]:
                walk(tab["content"])

    walk(layout["content"])
    assert {p["panelType"] for p in panels} == {"ThreeDee", "Log", "Plot"}
    for p in panels:
        if p["panelType"] == "ThreeDee":
            assert set(p["config"]["topics"]) <= set(rmcap.TOPICS.values()) and p["config"]["followTf"] == "trunk"
        if p["panelType"] == "Log":
            assert p["config"]["topicToRender"] == rmcap.TOPICS["events"]
    plotted = 0
    for p in (p for p in panels if p["panelType"] == "Plot"):
        for series in p["config"]["paths"]:
            value, label = series["value"], series["label"]
            if m := re.fullmatch(r'(/phr/joints|/phr/prediction)\.joints\[:\]\{name=="(\w+)"\}\.(position|velocity)', value):
                assert m.group(2) in JOINTS and label.split()[0] == m.group(2), series
            elif m := re.fullmatch(r"/phr/cylinders\.(\w+)\[(\d+)\]", value):
                assert m.group(1) in rmcap.CYLINDER_FIELDS and label.split()[0] == CHAMBERS[int(m.group(2))], series
            else:
                assert re.fullmatch(r"/phr/trunk\.(pose\.position|linear_velocity)\.[xyz]", value), series
            plotted += 1
    assert plotted >= 12 + 2 * 24


def test_scene_has_each_geom_where_mujoco_puts_it(tiny):
    """Sizes are MuJoCo's half sizes doubled; capsule caps at the fromto ends; mesh in place."""
    scene = _as_dict(scene_from_model(tiny))
    ent = {e["frame_id"]: e for e in scene["entities"]}
    assert set(ent) == {"world", "trunk", "lf_thigh", "lf_shank", "lf_foot", "box_mount"}
    assert all(e["frame_locked"] and e["lifetime"] == "0s" for e in ent.values())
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

def test_trunk_twist_turns_into_its_frame_as_mujoco_turns_it():
    """``/phr/trunk``'s velocities, turned into the trunk's frame for all frames at once, are
    ``mju_rotVecQuat(v, mju_negQuat(q))`` to the bit: random turns and vectors of any size, the
    null rotation (which MuJoCo takes a shortcut for: a NaN stays in its own component, -0.0
    comes out 0.0) and NaNs."""
    rng = np.random.default_rng(7)
    q = rng.normal(size=(5000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.normal(size=(5000, 3)) * 10.0 ** rng.uniform(-9, 3, size=(5000, 1))
    q[:3], v[0], v[1, 2], v[4, 1], v[5, 0] = [1.0, 0.0, 0.0, 0.0], -0.0, np.nan, -0.0, np.nan
    expected, inverse = np.empty_like(v), np.empty(4)
    for qi, vi, out in zip(q, v, expected):
        mujoco.mju_negQuat(inverse, qi)
        mujoco.mju_rotVecQuat(out, vi, inverse)
    assert rmcap._into_frame(q, v).tobytes() == expected.tobytes()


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
    """/dev/full accepts the open and fails every write with ENOSPC (Linux): the first call that
    reaches the disk, or at the latest close, says which file it could not write."""
    with pytest.raises(RecordError, match="cannot write /dev/full.*MCAP error"):
        log = McapLog("/dev/full")
        try:
            log.joints(0.0, JOINTS, np.zeros(12), np.zeros(12), np.zeros(12))
        finally:
            log.close()
    assert log.closed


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


def test_run_metadata_versions_are_importlib_s():
    """The project's and the packages' versions are what ``importlib.metadata.version`` reads
    (a source checkout's egg-info included: its file is PKG-INFO, not METADATA); a package not
    installed is None."""
    import importlib.metadata

    meta = run_metadata(params={}, argv=[])
    assert meta["version"] == importlib.metadata.version("phr-sim")
    versions = meta["versions"]
    assert versions == {d: importlib.metadata.version(d) for d in versions} and len(versions) == 5
    assert rcommon._version("no-such-distribution-here") is None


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
            with rcommon.critical():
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
            if k % 20 == 0:
                rl.stage(f["t"], f"step {k // 20 + 1}: shank_lift", "start")
                rl.valve(f["t"], "lf_thigh_cap", 3.5e5 * (k % 40 == 0))
    rerun_cli = [sys.executable, "-m", "rerun"]
    out = subprocess.run([*rerun_cli, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "verified without error" in out.stdout + out.stderr, out

    reader = rerun.chunk.RrdReader(str(path))
    assert len(reader.blueprints()) == 1  # the default blueprint went into the file

    # One entity per leg and quantity, the leg's series side by side (float64: exact).
    twin = _rrd_rows(path, "/plots/joint_rad/lf/twin", "Scalars:scalars")
    pred = _rrd_rows(path, "/plots/joint_rad/lf/prediction", "Scalars:scalars")
    assert [r[0] for r in twin] == [list(f["q"][:2]) for f in frames]
    assert [r[0][1] for r in pred] == [f["pq"][1] for f in frames]
    assert [r[1].total_seconds() for r in twin] == pytest.approx([f["t"] for f in frames], abs=1e-9)
    assert _rrd_rows(path, "/plots/joint_rad/lf/twin", "SeriesLines:names", static=True) == [["lf_thigh", "lf_shank"]]
    rate = _rrd_rows(path, "/plots/joint_rate_rad_s/lf", "Scalars:scalars")
    assert [r[0] for r in rate] == [list(f["qd"][:2]) for f in frames]
    # rr's chambers are the last four of the 24: rr_thigh_cap, rr_thigh_rod, rr_shank_cap, rr_shank_rod.
    for entity, i in (("pressure_Pa/rr/measured", 4), ("pressure_Pa/rr/command", 3), ("force_N/rr", 2),
                      ("length_m/rr", 0), ("gas_kg/rr", 5)):
        rows = _rrd_rows(path, f"/plots/{entity}", "Scalars:scalars")
        assert [r[0] for r in rows] == [list(f["cyl"][i][20:]) for f in frames], entity
    gas = _rrd_rows(path, "/plots/gas_kg/total", "Scalars:scalars")
    np.testing.assert_allclose([r[0][0] for r in gas], [f["cyl"][5].sum() for f in frames], rtol=1e-15)
    speed = _rrd_rows(path, "/plots/trunk/speed_m_s", "Scalars:scalars")
    np.testing.assert_allclose([r[0] for r in speed], [[np.linalg.norm(f["v"]), np.hypot(*f["v"][:2])] for f in frames])
    stages = _rrd_rows(path, "/events/stages", "TextLog:text")
    assert [r[0][0] for r in stages] == ["step 1: shank_lift start", "step 2: shank_lift start", "step 3: shank_lift start"]
    valves = _rrd_rows(path, "/events/valves", "TextLog:text")
    assert [r[0][0] for r in valves] == ["lf_thigh_cap 0.350 MPa", "lf_thigh_cap 0.000 MPa", "lf_thigh_cap 0.350 MPa"]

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
    n_prims = len(rscene.geoms_of(model))
    assert n_prims >= 12  # at least a link per joint
    with McapLog(tmp_path / "phr.mcap") as log:
        log.scene(model)
        log.transforms(0.0, model, data)
    r = read_mcap(tmp_path / "phr.mcap")
    msg = r["/phr/scene"]["messages"][0]
    frames = set(r["/tf"]["child_frame_id"]) | {"world"}
    assert {e["frame_id"] for e in msg["entities"]} <= frames  # every entity hangs on a /tf frame
    with RerunLog(tmp_path / "phr.rrd", model) as rl:
        rl.transforms(0.0, model, data)
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(tmp_path / "phr.rrd")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out
    geoms = {ch.entity_path for ch in rerun.chunk.RrdReader(str(tmp_path / "phr.rrd")).stream()
             if "/geoms/" in ch.entity_path}
    infinite_planes = sum(1 for g in rscene.geoms_of(model) if g.kind == "plane" and g.size[0] == 0)
    assert len(geoms) == n_prims - infinite_planes
    # The feet are collision geoms (group 3), drawn all the same: what touches the ground.
    feet = {p.rsplit("/", 1)[1] for p in geoms if p.endswith("_foot")}
    assert feet == {f"{leg}_foot" for leg in ("lf", "lm", "lr", "rf", "rm", "rr")}
    spheres = sum({"sphere": 1, "ellipsoid": 1, "capsule": 2}.get(g.kind, 0) for g in rscene.geoms_of(model))
    assert sum(len(e["spheres"]) for e in msg["entities"]) == spheres  # the feet among them



def test_columns_built_a_component_at_a_time_hold_each_entity_s_rows(tiny):
    """``arrow.columns`` builds the columns of one component for all entities at once, each a
    slice of one array: every column holds its entity's rows of instances (in the component's
    Arrow type: float32 for the poses) under the field that names its entity and component in
    Rerun's metadata; the tiny model's scene, series of two widths and body poses among them."""
    import rerun as rr

    from phr_sim.records import arrow
    from phr_sim.records import rerun as rrerun

    rows = [(f"world/geoms/{g.name}", d, [v]) for g in rscene.geoms_of(tiny) for _, d, v in rrerun._geom_rows("", g)]
    rows += [("plots/a", rr.SeriesLines.descriptor_names(), [["lf_thigh", "lf_shank"]]),
             ("plots/b", rr.SeriesLines.descriptor_names(), [["x"]])]
    rng = np.random.default_rng(5)
    rows += [("plots/c", rr.Scalars.descriptor_scalars(), rng.normal(size=(7, 2))),
             ("plots/d", rr.Scalars.descriptor_scalars(), rng.normal(size=(7, 4))),
             ("world/trunk", rr.Transform3D.descriptor_translation(), rng.normal(size=(7, 1, 3)))]
    columns = arrow.columns(rows)
    assert len(columns) == len(rows) > 20
    by_field = {c.field.name: c for c in columns}
    for entity, descriptor, values in rows:
        got = by_field[f"{entity}:{descriptor.component}"]
        assert dict(got.field.metadata) == {b"rerun:kind": b"data", b"rerun:entity_path": entity.encode(),
                                            b"rerun:archetype": descriptor.archetype.encode(),
                                            b"rerun:component": descriptor.component.encode(),
                                            b"rerun:component_type": descriptor.component_type.encode()}
        assert got.rows.to_pylist() == np.asarray(values, dtype=arrow._arrow_type(descriptor.component_type)[2]).tolist()


def test_local_poses_write_what_body_poses_write(tmp_path, tiny):
    """The recorder hands both logs the relative poses it computed once (``local_poses``): the
    files hold what ``body_poses`` writes from the world poses."""
    data = mujoco.MjData(tiny)
    frames = _frames(5)
    xpos, xquat = [], []
    for f in frames:
        data.qpos[7:] = f["q"][:2]
        mujoco.mj_kinematics(tiny, data)
        xpos.append(data.xpos.copy())
        xquat.append(data.xquat.copy())
    t, xpos, xquat = np.array([f["t"] for f in frames]), np.array(xpos), np.array(xquat)
    pos, quat = body_local_poses(tiny, xpos, xquat)
    for name, local in (("world", False), ("local", True)):
        with McapLog(tmp_path / f"{name}.mcap") as log, RerunLog(tmp_path / f"{name}.rrd", tiny) as rl:
            for one in (log, rl):
                if local:
                    one.local_poses(t[:2], tiny, pos[:2], quat[:2])
                    one.local_poses(t[2:], tiny, pos[2:], quat[2:])
                else:
                    one.body_poses(t, tiny, xpos, xquat)
    a, b = read_mcap(tmp_path / "world.mcap")["/tf"], read_mcap(tmp_path / "local.mcap")["/tf"]
    np.testing.assert_array_equal(a["translation"], b["translation"])
    np.testing.assert_array_equal(a["rotation"], b["rotation"])
    assert a["child_frame_id"] == b["child_frame_id"] and a["t_ns"].tolist() == b["t_ns"].tolist()
    entity = rerun_body_paths(tiny)[int(np.flatnonzero(rcommon.moving_bodies(tiny))[-1])]
    entity = "/" + entity
    for column in ("Transform3D:translation", "Transform3D:quaternion"):
        rows = _rrd_rows(tmp_path / "world.rrd", entity, column)
        assert len(rows) == len(frames) and rows == _rrd_rows(tmp_path / "local.rrd", entity, column)


def test_recorder_refuses_a_prediction_of_other_joints(tmp_path):
    """A prediction that names other joints than the first frame's (here as many of them) is a
    RecordError, not a KeyError."""
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin.chambers import Pneumatics
    from phr_sim.twin.twin import Twin

    twin = Twin(rig="single_leg", lag=False, legs=("lf",))
    pn = Pneumatics(twin)
    with McapLog(tmp_path / "p.mcap") as log:
        recorder = TwinRecorder(log)
        twin.forward()
        recorder.frame(0.01, twin, pn, {"lf_thigh": (0.0, 0.0)})
        with pytest.raises(RecordError, match="names must stay the same"):
            recorder.frame(0.02, twin, pn, {"lf_shank": (0.0, 0.0)})


def test_recorder_evaluates_a_block_s_prediction_at_once(tmp_path, paper_stages):
    """A frame's :class:`phr_sim.twin.loop.Prediction` of a predictor with a vectorised form is
    not read: the recorder evaluates its block's times at once (``many``) and writes those values;
    a plain dict is written as given; a predictor without ``many`` is read frame by frame."""
    from phr_sim.gait import layout as gait_layout
    from phr_sim.records.recorder import TwinRecorder
    from phr_sim.twin.chambers import Pneumatics
    from phr_sim.twin.loop import Prediction
    from phr_sim.twin.twin import Twin

    predict = gait_layout.gait_prediction(paper_stages, gait_layout.gait_layout(paper_stages))
    twin = Twin(rig="single_leg", lag=False, legs=("lf",))
    pn = Pneumatics(twin)
    t = np.arange(1, 31) * 0.01
    read = []

    def scalar(at):
        read.append(at)
        return predict(at)

    for name, wrap in (("many", lambda at: Prediction(predict, at)), ("dict", predict), ("scalar", lambda at: Prediction(scalar, at))):
        with McapLog(tmp_path / f"{name}.mcap") as log:
            recorder = TwinRecorder(log, block_s=0.1)
            twin.forward()
            for at in t:
                recorder.frame(float(at), twin, pn, wrap(float(at)))
        got = read_mcap(tmp_path / f"{name}.mcap")["/phr/prediction"]
        assert got["name"] == ["lf_thigh", "lf_shank"] and got["t"] == pytest.approx(t)
        want = predict.many(t) if name == "many" else {j: np.array([predict(float(at))[j] for at in t]) for j in ("lf_thigh", "lf_shank")}
        tol = 1e-14 if name == "many" else 0.0  # a block's batch rounds as it sums (GaitPrediction.many)
        for k, joint in enumerate(got["name"]):
            np.testing.assert_allclose(got["position"][:, k], want[joint][:, 0], rtol=tol, atol=tol)
            np.testing.assert_allclose(got["velocity"][:, k], want[joint][:, 1], rtol=tol, atol=tol)
    assert read == [float(at) for at in t]
