"""Protobuf wire encoding, with numpy, of the messages written every frame: the Foxglove ones that
repeat one entry per joint or body (``foxglove.JointStates``, ``foxglove.FrameTransforms``), the
trunk's ``foxglove.Odometry`` (one entry, its fields in the message itself), and ours whose
fields are packed arrays of doubles (``phr.CylinderState``, :class:`PackedLayout`).

Building the SDK's message objects costs some 150 Python objects a frame for the hexapod (a
``FrameTransform`` with its ``Vector3`` and ``Quaternion`` per body); here a frame is a copy of a
byte template with the frame's doubles and timestamp put in place. The bytes are protobuf as the
schema defines it (https://protobuf.dev/programming-guides/encoding/): every field written, zeros
included, each double little-endian after its tag; a test decodes them with the SDK's own schema
and compares them with the SDK's own encoding of the same message.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

_LEN, _I64, _VARINT = 2, 1, 0  # wire types


def varint(n: int) -> bytes:
    """``n`` >= 0 as a protobuf varint."""
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def tag(number: int, wire_type: int) -> bytes:
    return varint(number << 3 | wire_type)


def length_delimited(number: int, payload: bytes) -> bytes:
    return tag(number, _LEN) + varint(len(payload)) + payload


@dataclass(frozen=True)
class Group:
    """Doubles of an entry: flat fields (``message`` None) or the fields of a submessage, and after
    them the submessages ``groups`` (inside ``message``; e.g. a pose's position and orientation)."""

    fields: tuple[int, ...]
    message: int | None = None
    groups: tuple[Group, ...] = ()


def _doubles(groups: tuple[Group, ...]) -> tuple[bytes, list[int]]:
    """The double fields of ``groups`` with zero values, and where in them each double's 8 bytes start."""
    out, starts = bytearray(), []
    for g in groups:
        inner, offsets = bytearray(), []
        for number in g.fields:
            inner += tag(number, _I64)
            offsets.append(len(inner))
            inner += bytes(8)
        nested, nested_starts = _doubles(g.groups)
        offsets += [len(inner) + o for o in nested_starts]
        inner += nested
        head = b"" if g.message is None else tag(g.message, _LEN) + varint(len(inner))
        starts += [len(out) + len(head) + o for o in offsets]
        out += head + inner
    return bytes(out), starts


@dataclass(frozen=True)
class RepeatedLayout:
    """A message whose field ``entries`` repeats one submessage per name.

    Each entry holds its constant ``heads`` bytes (e.g. its name fields), optionally the frame's
    timestamp as field ``entry_stamp``, and its doubles in ``groups``; the message holds the frame's
    timestamp as field ``stamp`` if given. With ``entries`` None the message is its one entry's
    fields themselves (one head: e.g. ``foxglove.Odometry``, its frame ids and its pose and twist).
    """

    entries: int | None
    heads: tuple[bytes, ...]
    groups: tuple[Group, ...]
    stamp: int | None = None
    entry_stamp: int | None = None
    _templates: dict = field(default_factory=dict, compare=False, repr=False)

    def _template(self, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The message with zero doubles and a timestamp of ``size`` bytes (its length is what
        shapes the message), where each double's 8 bytes start, (entries * width,), and the index
        of every copy of the timestamp's bytes, (copies, size)."""
        doubles, starts = _doubles(self.groups)
        stamp_head = b"" if self.stamp is None else tag(self.stamp, _LEN) + varint(size)
        out = bytearray(stamp_head)
        stamps = [len(out)] if self.stamp is not None else []
        out += bytes(size) if self.stamp is not None else b""
        index = []
        entry_stamp = b"" if self.entry_stamp is None else tag(self.entry_stamp, _LEN) + varint(size)
        for head in self.heads:
            length = len(entry_stamp) + (size if self.entry_stamp is not None else 0) + len(head) + len(doubles)
            if self.entries is not None:
                out += tag(self.entries, _LEN) + varint(length)
            if self.entry_stamp is not None:
                out += entry_stamp
                stamps.append(len(out))
                out += bytes(size)
            out += head
            index.append([len(out) + s for s in starts])
            out += doubles
        stamp_offsets = np.asarray(stamps, dtype=np.int64)[:, None] + np.arange(size)
        return np.frombuffer(bytes(out), dtype=np.uint8), np.asarray(index, dtype=np.int64).reshape(-1), stamp_offsets

    def encode(self, ns: int, values: np.ndarray) -> bytes:
        """The message at time ``ns`` with ``values`` (entries, width) as its doubles."""
        return self.encode_many([ns], np.asarray(values)[None])[0]

    def encode_many(self, ns, values: np.ndarray) -> list[bytes]:
        """One message per time of ``ns`` (n,), frame ``k`` with ``values[k]`` (entries, width) as
        its doubles: the frames whose timestamps take as many bytes share a template, filled for
        all of them at once."""
        sizes, stamps = timestamps(ns)
        doubles = np.asarray(values, dtype=float).reshape(len(sizes), -1)
        out: list[bytes] = [b""] * len(sizes)
        for size in np.unique(sizes).tolist():
            if size not in self._templates:
                self._templates[size] = self._template(size)
            template, starts, stamp_offsets = self._templates[size]
            rows = np.flatnonzero(sizes == size)
            block = np.tile(template, (len(rows), 1))
            width = block.shape[1]
            # every byte offset of a row seen as the start of a little-endian double (unaligned,
            # overlapping): one index per double puts its 8 bytes in place, its bits unchanged
            at = np.ndarray((len(rows), width - 7), dtype="<f8", buffer=block, strides=(width, 1))
            at[:, starts] = doubles[rows]
            block[:, stamp_offsets.reshape(-1)] = np.tile(stamps[rows, :size], (1, stamp_offsets.shape[0]))
            data = block.tobytes()
            for i, k in enumerate(rows.tolist()):
                out[k] = data[i * width:(i + 1) * width]
        return out


@dataclass(frozen=True)
class PackedLayout:
    """A message of constant ``head`` bytes (e.g. its names) followed by the repeated double fields
    ``numbers``, packed (proto3's encoding of a repeated number: one tag and length, then the
    values' 8 bytes each, little-endian), ``count`` values each; all fields written, as
    :class:`RepeatedLayout` writes them."""

    head: bytes
    numbers: tuple[int, ...]
    count: int

    @functools.cached_property
    def _template(self) -> tuple[np.ndarray, list[int]]:
        """The message's bytes with every value zero, and where each field's values start."""
        fields = [tag(number, _LEN) + varint(8 * self.count) for number in self.numbers]
        starts = np.cumsum([len(self.head) + len(fields[0])] + [8 * self.count + len(f) for f in fields[1:]])
        template = np.frombuffer(self.head + b"".join(f + bytes(8 * self.count) for f in fields), dtype=np.uint8)
        return template, starts.tolist()

    def encode_many(self, values: np.ndarray) -> list[bytes]:
        """One message per row of ``values`` (n, fields, count): field ``numbers[i]`` holding
        ``values[k, i]``, bit for bit."""
        values = np.asarray(values, dtype="<f8")
        template, starts = self._template
        block = np.tile(template, (len(values), 1))
        width = block.shape[1]
        for i, start in enumerate(starts):
            block[:, start:start + 8 * self.count] = np.ascontiguousarray(values[:, i]).view(np.uint8)
        data = block.tobytes()
        return [data[k * width:(k + 1) * width] for k in range(len(values))]


def varints(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`varint` of each of ``v`` (n,) >= 0 at once: the lengths (n,) and the bytes, (n, 10)
    uint8, each row's varint first and zeros after it."""
    groups = (np.asarray(v, dtype=np.uint64)[:, None] >> (7 * np.arange(10, dtype=np.uint64))) & np.uint64(0x7F)
    used = groups != 0
    lengths = np.where(used.any(axis=1), 10 - np.argmax(used[:, ::-1], axis=1), 1)  # past the last group in use
    more = np.arange(10) < lengths[:, None] - 1
    return lengths, (groups | (more * 0x80).astype(np.uint64)).astype(np.uint8)


def timestamps(ns) -> tuple[np.ndarray, np.ndarray]:
    """The ``foxglove.Timestamp`` of each of ``ns`` (n,) nanoseconds: ``sec`` (field 1) and
    ``nsec`` (field 2), both written, zeros included. Returns the sizes (n,) and the bytes, (n,
    22) uint8, each row's timestamp first (read-only: the topics of a block of frames, which share
    their times, share them)."""
    return _timestamps(np.asarray(ns, dtype=np.int64).reshape(-1).tobytes())


@functools.lru_cache(maxsize=8)
def _timestamps(key: bytes) -> tuple[np.ndarray, np.ndarray]:
    """:func:`timestamps` of the int64 times whose bytes are ``key``."""
    sec, nsec = np.divmod(np.frombuffer(key, dtype=np.int64), 1_000_000_000)
    (ls, sb), (ln, nb) = varints(sec), varints(nsec)
    out = np.zeros((len(ls), 22), dtype=np.uint8)
    out[:, 0] = tag(1, _VARINT)[0]
    for length in np.unique(ls).tolist():  # the seconds' varint places the rest
        rows = ls == length
        out[rows, 1:1 + length] = sb[rows, :length]
        out[rows, 1 + length] = tag(2, _VARINT)[0]
        out[rows, 2 + length:12 + length] = nb[rows]
    sizes = 2 + ls + ln
    sizes.setflags(write=False)
    out.setflags(write=False)
    return sizes, out


def string(number: int, text: str) -> bytes:
    """Field ``number`` holding ``text`` (UTF-8)."""
    return length_delimited(number, text.encode())
