"""ROS messages as arrays: ``sensor_msgs/msg/JointState``, ``std_msgs/msg/Float64MultiArray``
and ``std_msgs/msg/Bool`` decoded a batch at a time, and JointState's names matched to the
robot's joints.

Messages of one shape (the same length, frame_id, names and array lengths) share a byte
layout. The first message of each shape is walked field by field (CDR for ROS 2, either byte
order; the ROS 1 serialization) and the walk checked against rosbags' own deserialization;
every message of that shape is then read as numpy views of one (m, length) byte array (stamps
and arrays at the layout's offsets), with no Python work per message. Beyond
:data:`MAX_LAYOUTS` shapes per batch (a frame_id that counts, say), messages are deserialized
by rosbags one at a time. :func:`encode` is the inverse, for writing.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import LogError

__all__ = ["BOOL", "FLOAT64_ARRAY", "JOINT_STATE", "MAX_LAYOUTS", "Decoded", "MessageKind"]
__all__ += ["decode", "encode", "joint_order", "stamp_text"]

MAX_LAYOUTS = 64
"""Shapes per message length and batch read as views; further ones are deserialized singly."""

Region = tuple[int, int, str]
"""(byte offset, element count, numpy kind "f8" or "u1") of one array field."""


@dataclass(frozen=True)
class MessageKind:
    """A message type: its ROS 2 ``type`` name, its array ``fields`` (JointState: position,
    velocity, effort), whether it is ``stamped`` (``header.stamp``: bytes 4–12 in both
    serializations), ``walk`` (names and array regions of one message, from a
    :class:`_Cursor`) and ``read`` ((stamp [ns] or None, names, arrays) of a message
    deserialized by rosbags)."""

    type: str
    fields: tuple[str, ...]
    stamped: bool
    walk: Callable[[_Cursor], tuple[tuple[str, ...], tuple[Region, ...]]]
    read: Callable[[Any], tuple[int | None, tuple[str, ...], list[np.ndarray]]]


@dataclass(frozen=True)
class Decoded:
    """Messages of one shape in a batch: their ``rows`` (indices in the batch, (m,)),
    ``stamp_ns`` ((m,), ``None`` for an unstamped type), JointState's ``names`` (``()`` for
    other types), and one (m, count) array per field of the kind."""

    rows: np.ndarray
    stamp_ns: np.ndarray | None
    names: tuple[str, ...]
    arrays: list[np.ndarray]


class _Cursor:
    """Reads a serialized message: CDR (4-byte encapsulation, aligned) or ROS 1 (packed)."""

    def __init__(self, raw: bytes, ros1: bool) -> None:
        self.raw, self.ros1 = raw, ros1
        self.base = self.pos = 0 if ros1 else 4
        self.order = "<" if ros1 or raw[1] == 1 else ">"

    def align(self, n: int) -> None:
        if not self.ros1:
            self.pos += -(self.pos - self.base) % n

    def u32(self) -> int:
        self.align(4)
        (v,) = struct.unpack_from(self.order + "I", self.raw, self.pos)
        self.pos += 4
        return int(v)

    def string(self) -> str:
        n = self.u32()
        s = bytes(self.raw[self.pos : self.pos + n])
        self.pos += n
        return s.rstrip(b"\0").decode("utf-8", "replace")

    def floats(self) -> Region:
        n = self.u32()
        if n:
            self.align(8)
        at = self.pos
        self.pos += 8 * n
        return at, n, "f8"


def _walk_joint_state(c: _Cursor) -> tuple[tuple[str, ...], tuple[Region, ...]]:
    for _ in range(3 if c.ros1 else 2):  # (ROS 1: seq), stamp sec, nanosec
        c.u32()
    c.string()  # frame_id
    names = tuple(c.string() for _ in range(c.u32()))
    return names, (c.floats(), c.floats(), c.floats())


def _walk_float64_array(c: _Cursor) -> tuple[tuple[str, ...], tuple[Region, ...]]:
    for _ in range(c.u32()):  # layout.dim: label, size, stride
        c.string()
        c.u32()
        c.u32()
    c.u32()  # layout.data_offset
    return (), (c.floats(),)


def _walk_bool(c: _Cursor) -> tuple[tuple[str, ...], tuple[Region, ...]]:
    c.pos += 1
    return (), ((c.pos - 1, 1, "u1"),)


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


JOINT_STATE = MessageKind(
    "sensor_msgs/msg/JointState",
    ("position", "velocity", "effort"),
    True,
    _walk_joint_state,
    lambda m: (_stamp(m), tuple(m.name), [m.position, m.velocity, m.effort]),
)
FLOAT64_ARRAY = MessageKind(
    "std_msgs/msg/Float64MultiArray", ("data",), False, _walk_float64_array,
    lambda m: (None, (), [m.data]),
)  # fmt: skip
BOOL = MessageKind(
    "std_msgs/msg/Bool", ("data",), False, _walk_bool,
    lambda m: (None, (), [np.array([float(m.data)])]),
)  # fmt: skip


@dataclass(frozen=True)
class _Layout:
    names: tuple[str, ...]
    regions: tuple[Region, ...]
    fixed: np.ndarray  # byte indices equal in every message of the shape
    template: np.ndarray  # the first message's bytes
    order: str


def _layout(raw: bytes, kind: MessageKind, ros1: bool, deserialize: Callable) -> _Layout | None:
    """The layout of a message's shape, or ``None`` if the walk disagrees with rosbags."""
    c = _Cursor(raw, ros1)
    try:
        names, regions = kind.walk(c)
    except (struct.error, IndexError):
        return None
    if c.pos != len(raw):
        return None
    free = np.zeros(len(raw), dtype=bool)
    if kind.stamped:
        free[0 if ros1 else 4 : 12] = True  # (ROS 1: seq), stamp
    for at, n, k in regions:
        free[at : at + n * int(k[1])] = True
    lay = _Layout(names, regions, np.flatnonzero(~free), np.frombuffer(raw, np.uint8), c.order)
    stamp, ref_names, ref = kind.read(deserialize(raw))
    mine = _views(lay.template[None], lay, kind)
    same = names == ref_names and (mine.stamp_ns is None or int(mine.stamp_ns[0]) == stamp)
    for a, b in zip(mine.arrays, ref, strict=True):
        same = same and np.array_equal(a[0], np.asarray(b, dtype=float), equal_nan=True)
    return lay if same else None


def _views(buf: np.ndarray, lay: _Layout, kind: MessageKind, rows: Any = None) -> Decoded:
    """The stamps and arrays of messages of one layout, (m, length) bytes."""
    o = lay.order
    stamp = None
    if kind.stamped:
        sec = np.ascontiguousarray(buf[:, 4:8]).view(o + "i4")
        nsec = np.ascontiguousarray(buf[:, 8:12]).view(o + "u4")
        stamp = sec[:, 0].astype(np.int64) * 1_000_000_000 + nsec[:, 0]
    arrays = []
    for at, n, k in lay.regions:
        block = np.ascontiguousarray(buf[:, at : at + n * int(k[1])])
        arrays.append(block.view(o + k if k != "u1" else k).reshape(buf.shape[0], n).astype(float))
    idx = np.arange(buf.shape[0]) if rows is None else rows
    return Decoded(idx, stamp, lay.names, arrays)


def decode(
    raws: Sequence[bytes], kind: MessageKind, ros1: bool, deserialize: Callable[[bytes], Any]
) -> list[Decoded]:
    """The messages of a batch, one :class:`Decoded` per shape, in the order of their first
    message (``deserialize``: rosbags' deserializer of the kind's type)."""
    lens = np.fromiter(map(len, raws), np.int64, len(raws))
    out: list[Decoded] = []
    for length in np.unique(lens).tolist():
        idx = np.flatnonzero(lens == length)
        part = raws if idx.size == len(raws) else [raws[i] for i in idx.tolist()]
        buf = np.frombuffer(b"".join(part), np.uint8).reshape(idx.size, length)
        left = np.arange(idx.size)
        for _ in range(MAX_LAYOUTS):
            lay = _layout(raws[int(idx[left[0]])], kind, ros1, deserialize) if left.size else None
            if lay is None:
                break
            sub = buf if left.size == idx.size else buf[left]
            same = (sub[:, lay.fixed] == lay.template[lay.fixed]).all(axis=1)
            out.append(_views(sub[same], lay, kind, idx[left[same]]))
            left = left[~same]
        out += [_single(raws[i], i, kind, deserialize) for i in idx[left].tolist()]
    return sorted(out, key=lambda d: int(d.rows[0]))


def _single(raw: bytes, i: int, kind: MessageKind, deserialize: Callable) -> Decoded:
    stamp, names, arrays = kind.read(deserialize(raw))
    rows = np.array([i])
    stamps = None if stamp is None else np.array([stamp], dtype=np.int64)
    return Decoded(rows, stamps, names, [np.asarray(a, dtype=float)[None] for a in arrays])


def encode(
    template: bytes,
    kind: MessageKind,
    stamp_ns: np.ndarray | None,
    arrays: Sequence[np.ndarray],
    deserialize: Callable,
) -> np.ndarray:
    """Messages shaped as ``template`` (a serialized CDR message of the kind, its arrays of
    the lengths wanted) with other stamps and array values: (m, length) bytes."""
    lay = _layout(template, kind, False, deserialize)
    assert lay is not None, "the template does not walk"
    m = len(arrays[0]) if arrays else len(stamp_ns)  # type: ignore[arg-type]
    buf = np.repeat(lay.template[None], m, axis=0)
    if stamp_ns is not None:
        sec, nsec = np.divmod(np.asarray(stamp_ns, dtype=np.int64), 1_000_000_000)
        buf[:, 4:8] = sec.astype("<i4")[:, None].view(np.uint8)
        buf[:, 8:12] = nsec.astype("<u4")[:, None].view(np.uint8)
    for (at, n, k), a in zip(lay.regions, arrays, strict=True):
        width = n * int(k[1])
        buf[:, at : at + width] = np.asarray(a, dtype="<" + k).reshape(m, n).view(np.uint8)
    return buf


def stamp_text(ns: int) -> str:
    """``1700000000.012000000 s`` for a stamp in ns."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return f"{sec}.{nsec:09d} s"


def joint_order(
    names: tuple[str, ...], joints: Sequence[str], where: str, path: Any
) -> tuple[np.ndarray, tuple[str, ...]]:
    """The index in ``names`` of each of the robot's ``joints``, and the names it lacks (the
    joints the model does not have, ignored).

    Raises:
        LogError: a name given twice, or a joint of the robot missing (``where`` names the
            topic, message and stamp).
    """
    seen = {n: i for i, n in enumerate(names)}
    if len(seen) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise LogError(f"{where}: JointState.name gives {twice} twice; name each joint once", path)
    missing = [j for j in joints if j not in seen]
    if missing:
        raise LogError(
            f"{where}: JointState.name {list(names)} lacks the robot's joint(s) {missing} (the "
            f"URDF's joints are {list(joints)}); record every joint of the model, or load the "
            "URDF of the robot that was recorded",
            path,
        )
    extra = tuple(n for n in names if n not in set(joints))
    return np.array([seen[j] for j in joints], dtype=np.intp), extra
