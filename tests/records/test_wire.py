"""The numpy protobuf encoder gives the messages the Foxglove SDK's own encoder gives."""

from __future__ import annotations

import numpy as np
import pytest
from foxglove.messages import (
    FrameTransform,
    FrameTransforms,
    JointState,
    JointStates,
    Odometry,
    Pose,
    Quaternion,
    Timestamp,
    Vector3,
)
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

from phr_sim.records import wire

FACTORY = DecoderFactory()


def _canonical(cls, data: bytes) -> bytes:
    """``data`` decoded with the SDK's schema of ``cls`` and written again (canonical bytes)."""
    s = cls.get_schema()
    decode = FACTORY.decoder_for("protobuf", Schema(id=hash(s.name) & 0xFFFF, name=s.name, encoding=s.encoding, data=s.data))
    return decode(data).SerializeToString()


# Timestamps whose varints take 1 to 5 bytes, zero and a second boundary among them.
STAMPS = [0, 5, 999_999_999, 1_000_000_000, 127_000_000_128, 1_234_567_890_123]


@pytest.mark.parametrize("ns", STAMPS)
def test_frame_transforms_match_the_sdk(ns):
    pairs = [("world", "trunk"), ("trunk", "lf_thigh"), ("lf_thigh", "lf_shank")]
    layout = wire.RepeatedLayout(entries=1, heads=tuple(wire.string(2, p) + wire.string(3, c) for p, c in pairs),
                                 groups=(wire.Group((1, 2, 3), message=4), wire.Group((1, 2, 3, 4), message=5)), entry_stamp=1)
    values = np.random.default_rng(ns % 97).normal(size=(3, 7))
    # Zeros (which the SDK leaves out, and with them the sign of a -0.0: ours keeps it) and a NaN.
    values[0, 2], values[1, 3], values[2, 6] = 0.0, 0.0, np.nan
    sec, nsec = divmod(ns, 1_000_000_000)
    sdk = FrameTransforms(transforms=[
        FrameTransform(timestamp=Timestamp(sec=sec, nsec=nsec), parent_frame_id=p, child_frame_id=c,
                       translation=Vector3(x=v[0], y=v[1], z=v[2]), rotation=Quaternion(x=v[3], y=v[4], z=v[5], w=v[6]))
        for (p, c), v in zip(pairs, values.tolist())]).encode()
    assert _canonical(FrameTransforms, layout.encode(ns, values)) == _canonical(FrameTransforms, sdk)


@pytest.mark.parametrize("ns", STAMPS)
def test_joint_states_match_the_sdk(ns):
    names = ["lf_thigh", "lf_shank", "é"]  # UTF-8 names
    layout = wire.RepeatedLayout(entries=2, heads=tuple(wire.string(1, n) for n in names), groups=(wire.Group((2, 3, 5)),), stamp=1)
    values = np.random.default_rng(ns % 89).normal(size=(3, 3))
    values[1, 1] = 0.0
    sec, nsec = divmod(ns, 1_000_000_000)
    sdk = JointStates(timestamp=Timestamp(sec=sec, nsec=nsec), joints=[
        JointState(name=n, position=a, velocity=b, effort=c) for n, (a, b, c) in zip(names, values.tolist())]).encode()
    assert _canonical(JointStates, layout.encode(ns, values)) == _canonical(JointStates, sdk)


def test_varint_is_protobuf_s():
    """Seven bits a byte, low first, the high bit on all bytes but the last (protobuf.dev's 150)."""
    assert wire.varint(0) == b"\x00" and wire.varint(1) == b"\x01" and wire.varint(150) == b"\x96\x01"
    assert wire.varint(2**63) == bytes([0x80] * 9 + [0x01])


def test_varints_and_timestamps_at_once_are_the_scalar_ones():
    """The vectorised varints and timestamps give, row by row, what :func:`wire.varint` gives
    (zeros after each), and a block of frames whose timestamps differ in size encodes as its
    frames one by one."""
    values = np.array([0, 1, 127, 128, 150, 16383, 16384, 999_999_999, 2**35, 2**63], dtype=np.uint64)
    lengths, rows = wire.varints(values)
    for v, n, row in zip(values.tolist(), lengths.tolist(), rows):
        assert bytes(row[:n]) == wire.varint(v) and not row[n:].any()
    sizes, stamps = wire.timestamps(STAMPS)
    for ns, size, row in zip(STAMPS, sizes.tolist(), stamps):
        sec, nsec = divmod(ns, 1_000_000_000)
        assert bytes(row[:size]) == b"\x08" + wire.varint(sec) + b"\x10" + wire.varint(nsec)
    # Kept for the next topic of the same times: read-only, and keyed by the times' values.
    assert not sizes.flags.writeable and not stamps.flags.writeable
    again = wire.timestamps(np.array(STAMPS[1:], dtype=np.int64))
    assert again[0].tolist() == sizes[1:].tolist() and (again[1] == stamps[1:]).all()
    layout = wire.RepeatedLayout(entries=2, heads=(wire.string(1, "a"), wire.string(1, "b")), groups=(wire.Group((2, 3)),), stamp=1)
    values = np.random.default_rng(3).normal(size=(len(STAMPS), 2, 2))
    assert layout.encode_many(STAMPS, values) == [layout.encode(ns, v) for ns, v in zip(STAMPS, values)]


def test_doubles_keep_their_bits():
    """A double goes into the message as its 8 bytes: a NaN's payload and the sign of -0.0 kept."""
    layout = wire.RepeatedLayout(entries=2, heads=(wire.string(1, "a"),), groups=(wire.Group((2,)),), stamp=1)
    bits = np.array([0x7FF8000000000123, 0x8000000000000000, 0x3FF0000000000001], dtype=np.uint64)
    values = bits.view(np.float64).reshape(3, 1, 1)
    for message, word in zip(layout.encode_many([0, 1, 2], values), bits.tolist()):
        assert message.endswith(word.to_bytes(8, "little"))


@pytest.mark.parametrize("ns", STAMPS)
def test_odometry_matches_the_sdk(ns):
    """A message that is its one entry (``entries`` None), with submessages inside a submessage
    (the pose's position and orientation): the trunk's ``foxglove.Odometry``; with no zero in it
    (which the SDK leaves out) the SDK's own bytes. The layout is the one ``McapLog`` writes
    ``/phr/trunk`` with."""
    from phr_sim.records import mcap as rmcap

    layout = rmcap._ODOMETRY
    sec, nsec = divmod(ns, 1_000_000_000)

    def sdk(v) -> bytes:
        return Odometry(timestamp=Timestamp(sec=sec, nsec=nsec), frame_id=rmcap.ROOT_FRAME, body_frame_id=rmcap.TRUNK_FRAME,
                        pose=Pose(position=Vector3(x=v[0], y=v[1], z=v[2]), orientation=Quaternion(x=v[3], y=v[4], z=v[5], w=v[6])),
                        linear_velocity=Vector3(x=v[7], y=v[8], z=v[9]), angular_velocity=Vector3(x=v[10], y=v[11], z=v[12])).encode()

    v = np.random.default_rng(ns % 83).normal(size=13)
    if sec and nsec:
        assert layout.encode(ns, v[None]) == sdk(v)
    v[8] = 0.0
    assert _canonical(Odometry, layout.encode(ns, v[None])) == _canonical(Odometry, sdk(v))
