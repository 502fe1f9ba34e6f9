"""A ROS bag as a log: :func:`read_bag` gives a :class:`BagLog` (a
:class:`~rassor_pin.io.log_format.RobotLog`) through the same cleaning, segmentation and rates
as a CSV log (:func:`~rassor_pin.io.log_reading.log_from_arrays`). Every option and refusal:
docs/ros2.md.

A bag is a rosbag2 folder (MCAP or sqlite3 storage), a ``.mcap`` or ``.db3`` file or a ROS 1
``.bag``, read with the pure-Python ``rosbags``. ``sensor_msgs/msg/JointState``'s ``name`` is
matched to the URDF's joints in any order, message by message (other joints ignored and
listed); time is ``header.stamp`` (the receive time when every stamp is zero, with a note), t in
seconds after :attr:`BagLog.origin_ns`. ``effort="held"`` (the default, the CSV convention):
effort[k] is the torque applied over [t_k, t_k+1); ``"measured"``: the torque measured at stamp
k, the effect of the period before it, so the torque over [t_k, t_k+1) is effort[k + 1] (the
last message's unused). ``effort_topic``: ``std_msgs/msg/Float64MultiArray`` commands (one per
joint, the URDF's order), each held from its receive time (the torque over [t_k, t_k+1) is the
last command received before state k + 1; states before the first command dropped).
``excavating_topics``: ``std_msgs/msg/Bool`` flags, held from each receive time (false before
the first); by default ``/excavating/<link>`` or ``/excavating`` if the bag has them. A broken
bag is a :class:`~rassor_pin.exceptions.LogError` naming the topic, the message (0-based among
the topic's) and its stamp.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import LogError
from .bag_decoding import BOOL, FLOAT64_ARRAY, JOINT_STATE, MessageKind, decode, stamp_text
from .bag_decoding import joint_order as _joint_order
from .log_format import LogColumns, RobotLog, log_columns
from .log_reading import ReadOptions, log_from_arrays

if TYPE_CHECKING:
    from ..model.robot import RobotModel

__all__ = ["BATCH", "EFFORT_CONVENTIONS", "EXCAVATING_TOPIC", "JOINT_STATES_TOPIC", "BagLog"]
__all__ += ["bag_kind", "read_bag"]

JOINT_STATES_TOPIC = "/joint_states"
EXCAVATING_TOPIC = "/excavating"
"""The default flag topic: ``/excavating/<link>`` per payload link, or this one for all."""
EFFORT_CONVENTIONS = ("held", "measured")
"""What JointState's effort at stamp k is (module docstring); the first is the default."""
BATCH = 65536
"""Messages decoded at a time."""
PROGRESS_MIN_MESSAGES = 200_000
"""Bags with fewer messages on the topics read show no progress bar."""
_MAGIC = {b"\x89MCAP": "mcap", b"SQLite format 3\0": "sqlite3", b"#ROSBAG V2.0": "ros1"}
_SUFFIX = {"mcap": ".mcap", "sqlite3": ".db3", "ros1": ".bag"}


@dataclasses.dataclass(frozen=True, eq=False)
class BagLog(RobotLog):
    """A log read from a bag: ``origin_ns``, the bag time [ns] of t = 0 (the first sample's
    stamp); ``topic``, the joint-state topic; ``ignored_joints``, names the model lacks."""

    origin_ns: int = 0
    topic: str = ""
    ignored_joints: tuple[str, ...] = ()


def bag_kind(path: str | Path) -> str | None:
    """``"rosbag2"`` (a folder with ``metadata.yaml``), ``"mcap"``, ``"sqlite3"`` or ``"ros1"``
    (by the file's first bytes), or ``None`` for anything else."""
    p = Path(path)
    if p.is_dir():
        return "rosbag2" if (p / "metadata.yaml").is_file() else None
    if not p.is_file():  # a FIFO or a device is never opened
        return None
    try:
        with p.open("rb") as fh:
            head = fh.read(16)
    except OSError:
        return None
    return next((kind for magic, kind in _MAGIC.items() if head.startswith(magic)), None)


def read_bag(
    path: str | Path,
    robot: RobotModel,
    *,
    joint_states: str = JOINT_STATES_TOPIC,
    effort: str = EFFORT_CONVENTIONS[0],
    effort_topic: str | None = None,
    excavating_topics: str | Mapping[str, str] | None = None,
    options: ReadOptions | None = None,
    progress: bool = True,
) -> BagLog:
    """Read a bag's joint states (and commands, flags) of ``robot`` as a log (module
    docstring); ``options`` as for a CSV log (``angles`` must be ``"rad"``); ``progress``: a bar
    on stderr while a large bag is read.

    Raises:
        LogError: an unreadable bag or a broken message.
        ValueError: an option out of its range.
    """
    path, opts = Path(path), options or ReadOptions()
    if effort not in EFFORT_CONVENTIONS:
        raise ValueError(f"effort = {effort!r} must be one of {EFFORT_CONVENTIONS}")
    if opts.angles != "rad":
        raise ValueError("a bag's angles are in radians (ROS REP 103): angles must be 'rad'")
    streams, flags, notes = _read_streams(
        path, robot, joint_states, effort_topic, excavating_topics, opts, progress
    )
    js = streams[joint_states]
    arrays, first, more = _assemble(js, streams, flags, effort, effort_topic, opts)
    cols = log_columns(robot)
    words = _describer(cols, robot.joint_names, js, first, effort_topic, flags)
    log = log_from_arrays(arrays, cols, path, opts, words)
    base = {f.name: getattr(log, f.name) for f in dataclasses.fields(RobotLog)}
    base["notes"] = (*notes, *more, *log.notes)
    origin = int(js.time_ns[first])
    return BagLog(**base, origin_ns=origin, topic=joint_states, ignored_joints=js.ignored)


class _Stream:
    """One topic's messages, decoded a batch at a time into arrays (rows: message indices).

    ``fields`` holds one array per field of the kind, (n, width): JointState's in the robot's
    joint order; ``given[f]`` the first message with field f non-empty, ``empty[f]`` the
    first without (or -1)."""

    def __init__(self, reader: Any, topic: str, kind: MessageKind, capacity: int,
                 joints: Sequence[str], required: Sequence[bool], path: Path) -> None:  # fmt: skip
        deserialize = partial(reader.deserialize, typ=kind.type)
        self.decoder = partial(decode, kind=kind, ros1=not reader.is2, deserialize=deserialize)
        self.topic, self.kind, self.path = topic, kind, path
        self.joints, self.required = tuple(joints), tuple(required)
        cap = max(capacity, 1)
        self.stamp, self.recv = np.zeros(cap, np.int64), np.zeros(cap, np.int64)
        self.fields = [np.empty((cap, 1 if kind is BOOL else len(joints))) for _ in kind.fields]
        self.given, self.empty = [-1] * len(kind.fields), [-1] * len(kind.fields)
        self.raws: list[bytes] = []
        self.times: list[int] = []
        self.n = 0
        self.ignored: tuple[str, ...] = ()

    @property
    def time_ns(self) -> np.ndarray:
        return self.stamp if self.kind.stamped else self.recv

    def where(self, i: int) -> str:
        """``topic '/joint_states', message 12 (stamp 3.012000000 s)``."""
        what = "stamp" if self.kind.stamped else "received at"
        return f"topic {self.topic!r}, message {i} ({what} {stamp_text(self.time_ns[i])})"

    def flush(self) -> int:
        """Decode the pending messages; returns how many."""
        m, n0 = len(self.raws), self.n
        if not m:
            return 0
        if n0 + m > self.recv.shape[0]:
            size = max(n0 + m, int(1.5 * self.recv.shape[0]))
            for a in (self.stamp, self.recv, *self.fields):
                a.resize((size, *a.shape[1:]), refcheck=False)
        self.recv[n0 : n0 + m] = self.times
        for d in self.decoder(self.raws):
            self._take(d, n0 + d.rows)
        self.n += m
        self.raws, self.times = [], []
        return m

    def _take(self, d: Any, rows: np.ndarray) -> None:
        if d.stamp_ns is not None:
            self.stamp[rows] = d.stamp_ns
        order, first = None, int(rows[0])
        if self.kind is JOINT_STATE:
            order, extra = _joint_order(d.names, self.joints, self.where(first), self.path)
            self.ignored = tuple(sorted({*self.ignored, *extra}))
        want = len(d.names) if order is not None else self.fields[0].shape[1]
        for f, a in enumerate(d.arrays):
            if a.shape[1] == 0 and want:
                self.empty[f] = first if self.empty[f] < 0 else min(self.empty[f], first)
                continue
            if a.shape[1] != want:
                per = "JointState.name" if order is not None else "the robot's joints"
                raise LogError(
                    f"{self.where(first)}: {self.kind.fields[f]} has {a.shape[1]} entries but "
                    f"{per} has {want}; every array must give one value per joint",
                    self.path,
                )
            self.given[f] = first if self.given[f] < 0 else min(self.given[f], first)
            self.fields[f][rows] = a if order is None else a[:, order]

    def finish(self, use: Sequence[bool], nonfinite: str) -> None:
        """Trim to the messages read; refuse no messages, an empty required field, a field
        given in some messages only, and (unless ``nonfinite == "split"``) non-finite values."""
        if self.n == 0:
            raise LogError(f"topic {self.topic!r} has no messages", self.path)
        for a in (self.stamp, self.recv, *self.fields):
            a.resize((self.n, *a.shape[1:]), refcheck=False)
        for f, name in enumerate(self.kind.fields):
            if not use[f]:
                continue
            if self.empty[f] >= 0 and (self.required[f] or self.given[f] >= 0):
                what = f"while message {self.given[f]} gives them" if self.given[f] >= 0 else ""
                raise LogError(
                    f"{self.where(self.empty[f])}: {name} is empty {what}; "
                    + _FIX.get(name, _FIX["data"]),
                    self.path,
                )
            bad = ~np.isfinite(self.fields[f]) if nonfinite == "error" else np.zeros(1, bool)
            if self.given[f] >= 0 and bad.any():
                i, j = (int(x) for x in np.argwhere(bad)[0])
                label = self.joints[j] if self.kind is JOINT_STATE else str(j)
                raise LogError(
                    f"{self.where(i)}: {name}[{label}] is {float(self.fields[f][i, j])!r} "
                    f"({int(bad.any(axis=1).sum())} message(s) with NaN or infinity); missing "
                    "samples are not guessed: pass nonfinite='split' (--nonfinite split) to "
                    "cut those messages out",
                    self.path,
                )


_FIX = {
    "position": "record every joint's position",
    "velocity": "record every joint's velocity in every message, or read with "
    "velocity='savgol' (--velocity savgol) to estimate q̇ from q",
    "effort": "record the joint efforts, or give the commanded torques' topic "
    "(effort_topic, --effort-topic)",
    "data": "publish one value per joint",
}


def _read_streams(
    path: Path,
    robot: RobotModel,
    joint_states: str,
    effort_topic: str | None,
    excavating_topics: str | Mapping[str, str] | None,
    opts: ReadOptions,
    progress: bool,
) -> tuple[dict[str, _Stream], dict[str, str], list[str]]:
    """Every topic wanted, read in one pass over the bag; the flag topic of each link."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    kind = bag_kind(path)
    if kind is None:
        raise LogError("is not a ROS bag (a rosbag2 folder, .mcap, .db3 or ROS 1 .bag)", path)
    if kind != "rosbag2" and path.suffix != _SUFFIX[kind]:
        raise LogError(f"is a {kind} bag; name it *{_SUFFIX[kind]} to read it", path)
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            have = {name: str(info.msgtype) for name, info in reader.topics.items()}
            counts = {name: info.msgcount for name, info in reader.topics.items()}
            plan, flags, notes = _plan(
                path, robot, have, joint_states, effort_topic, excavating_topics
            )
            js_required = (True, False, effort_topic is None)
            streams = {
                topic: _Stream(reader, topic, k, counts[topic], robot.joint_names,
                               js_required if k is JOINT_STATE else (True,), path)
                for topic, k in plan.items()
            }  # fmt: skip
            _pump(reader, streams, sum(counts[t] for t in plan), progress)
    except LogError:
        raise
    except Exception as exc:  # rosbags' errors on a corrupt or unsupported bag
        raise LogError(f"cannot be read as a ROS bag ({type(exc).__name__}: {exc})", path) from None
    for s in streams.values():
        use = [True, opts.velocity != "savgol", effort_topic is None]
        s.finish(use if s.kind is JOINT_STATE else [True], opts.nonfinite)
    return streams, flags, notes


def _pump(reader: Any, streams: dict[str, _Stream], total: int, progress: bool) -> None:
    """Every message of the topics into its stream, a batch at a time."""
    from tqdm import tqdm

    conns = [c for c in reader.connections if c.topic in streams]
    show = progress and total >= PROGRESS_MIN_MESSAGES
    with tqdm(total=total, unit="msg", desc="read bag", file=sys.stderr, leave=False,
              mininterval=0.5, disable=not show) as bar:  # fmt: skip
        for conn, ts, raw in reader.messages(connections=conns):
            s = streams[conn.topic]
            s.raws.append(raw)
            s.times.append(ts)
            if len(s.raws) >= BATCH:
                bar.update(s.flush())
        for s in streams.values():
            bar.update(s.flush())


def _plan(
    path: Path,
    robot: RobotModel,
    have: dict[str, str],
    joint_states: str,
    effort_topic: str | None,
    excavating: str | Mapping[str, str] | None,
) -> tuple[dict[str, MessageKind], dict[str, str], list[str]]:
    """The topics to read and their kinds (each checked to exist with its type), and the
    flag topic of each payload link."""
    flags, notes = _flag_topics(have, tuple(robot.payload_links), excavating)
    plan = {joint_states: JOINT_STATE}
    if effort_topic is not None:
        plan[effort_topic] = FLOAT64_ARRAY
    plan.update(dict.fromkeys(flags.values(), BOOL))
    option = {
        JOINT_STATE: "--joint-states",
        FLOAT64_ARRAY: "--effort-topic",
        BOOL: "--excavating-topic",
    }
    for topic, kind in plan.items():
        if topic not in have:
            listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(have.items())) or "none"
            raise LogError(
                f"has no topic {topic!r}; its topics (types) are: {listing}. Give the topic "
                f"to read with {option[kind]} TOPIC",
                path,
            )
        if have[topic] != kind.type:
            raise LogError(
                f"topic {topic!r} is of type {have[topic]}, not {kind.type}; give a "
                f"{kind.type} topic with {option[kind]} TOPIC",
                path,
            )
    return plan, flags, notes


def _flag_topics(
    have: dict[str, str], links: tuple[str, ...], excavating: str | Mapping[str, str] | None
) -> tuple[dict[str, str], list[str]]:
    """{link: Bool topic} of the flags: given, or the default topics if the bag has them."""
    if not links:
        return {}, []
    if isinstance(excavating, str):
        return dict.fromkeys(links, excavating), []
    if excavating is not None:
        if set(excavating) != set(links):
            raise ValueError(
                f"excavating topics are for the links {sorted(excavating)}; give one for each "
                f"payload link {list(links)}"
            )
        return dict(excavating), []
    per = {link: f"{EXCAVATING_TOPIC}/{link}" for link in links}
    if all(have.get(t) == BOOL.type for t in per.values()):
        found = per
    elif have.get(EXCAVATING_TOPIC) == BOOL.type:
        found = dict.fromkeys(links, EXCAVATING_TOPIC)
    else:
        return {}, []
    return found, [f"excavation flags from {', '.join(dict.fromkeys(found.values()))}"]


def _assemble(
    js: _Stream,
    streams: dict[str, _Stream],
    flags: dict[str, str],
    effort: str,
    effort_topic: str | None,
    opts: ReadOptions,
) -> tuple[dict[str, np.ndarray], int, list[str]]:
    """The arrays of the CSV table (t, q, q̇, τ held over each period, flags), the first
    joint-state message they start at, and notes on the time and torque sources."""
    notes = [f"joint states from {js.topic} ({js.n} messages)"]
    if js.ignored:
        notes.append(f"JointState joints the model does not have were ignored: {list(js.ignored)}")
    if not js.stamp.any():
        js.stamp = js.recv
        notes.append(
            f"header.stamp is zero in every message of {js.topic}: the bag's receive times are used"
        )
    tau, first, stop, note = _torques(js, streams, effort, effort_topic)
    notes.append(note)
    q, dq, _ = js.fields
    t = js.time_ns[first:stop]
    arrays = {"t": (t - t[0]) * 1e-9, "q": q[first:stop], "tau": tau}
    if js.given[1] >= 0 and opts.velocity != "savgol":
        arrays["dq"] = dq[first:stop]
    elif opts.velocity == "log":
        raise LogError(
            f"{js.where(0)}: velocity is empty but velocity='log' was asked for; "
            + _FIX["velocity"],
            js.path,
        )
    if flags:
        recv = js.recv[first:stop]
        arrays["flags"] = np.zeros((recv.size, len(flags)))
        for k, s in enumerate(
            streams[topic] for topic in flags.values()
        ):  # held from each receive time
            idx = np.searchsorted(s.recv, recv, side="right") - 1
            arrays["flags"][:, k] = np.where(idx >= 0, s.fields[0][np.maximum(idx, 0), 0], 0.0)
    return arrays, first, notes


def _torques(
    js: _Stream, streams: dict[str, _Stream], effort: str, effort_topic: str | None
) -> tuple[np.ndarray, int, int, str]:
    """τ held over each period, the joint-state messages it covers (first, stop), a note."""
    if effort_topic is None and effort == "measured":
        note = (
            "efforts read as measured at each stamp (effort='measured'): the torque over "
            "[t_k, t_k+1) is the next message's effort, the last one unused"
        )
        return js.fields[2][1:], 0, js.n - 1, note
    if effort_topic is None:
        note = (
            "efforts read as held from each stamp to the next (effort='held', the CSV "
            "convention; effort='measured' for efforts measured at each stamp)"
        )
        return js.fields[2], 0, js.n, note
    cmd = streams[effort_topic]
    nxt = np.append(js.recv[1:], np.iinfo(np.int64).max)
    idx = np.searchsorted(cmd.recv, nxt, side="left") - 1
    first = int(np.argmax(idx >= 0)) if idx[-1] >= 0 else js.n
    if js.n - first < 3:
        raise LogError(
            f"topic {effort_topic!r}: no command was received before the last joint states "
            f"of {js.topic}",
            js.path,
        )
    note = f"torques: the commands of {effort_topic}, each held from its receive time"
    dropped = f"; the {first} joint state(s) before the first command were dropped"
    return cmd.fields[0][idx[first:]], first, js.n, note + (dropped if first else "")


def _describer(
    cols: LogColumns,
    joints: Sequence[str],
    js: _Stream,
    first: int,
    effort_topic: str | None,
    flags: dict[str, str],
) -> Callable[[str], str]:
    """Rewrites the shared steps' texts: CSV columns as topic fields, 1-based data rows as
    message indices with their stamps."""
    names = {"t_s": f"{js.topic} header.stamp"}
    for j, joint in enumerate(joints):
        names[cols.q[j]] = f"{js.topic} position[{joint}]"
        names[cols.dq[j]] = f"{js.topic} velocity[{joint}]"
        names[cols.tau[j]] = (
            f"{effort_topic} data[{j}]" if effort_topic else f"{js.topic} effort[{joint}]"
        )
    names.update({f"excavating_{link}": topic for link, topic in flags.items()})
    alt = "|".join(map(re.escape, sorted(names, key=len, reverse=True)))
    column = re.compile(rf"(?:column )?'?\b({alt})\b'?")

    def at(row: int) -> str:
        i = first + row - 1
        return f"{i} (stamp {stamp_text(js.time_ns[i])})" if 0 <= i < js.n else str(row)

    def words(text: str) -> str:
        text = re.sub(r"\bdata row(s?) ", r"message\1 ", text)
        text = re.sub(r"\b(\d+) \(lines? [^)]*\)", lambda m: at(int(m[1])), text)
        text = re.sub(r"\b(messages? )(\d+)\b(?! \()", lambda m: m[1] + at(int(m[2])), text)
        text = re.sub(r"\brow(\(s\)|s)", r"message\1", text)
        return column.sub(lambda m: names[m[1]], text)

    return words
