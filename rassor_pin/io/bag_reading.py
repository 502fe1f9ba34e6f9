"""A ROS bag as a log: :func:`read_bag` gives a :class:`BagLog` (a
:class:`~rassor_pin.io.log_format.RobotLog`) through the same cleaning, segmentation and rates
as a CSV log (:func:`~rassor_pin.io.log_reading.log_from_arrays`).

A bag is a rosbag2 folder (MCAP or sqlite3 storage), a rosbag2 storage file (``.mcap``,
``.db3``) or a ROS 1 bag (``.bag``), read with the pure-Python ``rosbags`` (no ROS install).

* Joint states: ``sensor_msgs/msg/JointState`` on ``joint_states`` (``/joint_states``).
  ``name`` is matched to the URDF's joints in any order (message by message); joints the model
  does not have (wheels) are ignored and listed in a note. ``position`` and ``effort`` give
  every name, ``velocity`` every name or none (then q̇ is estimated from q).
* Time: ``header.stamp``; when every stamp is zero, the bag's receive time (a note). The log's
  t is in seconds after the first sample's time, :attr:`BagLog.origin_ns`. Irregular and
  repeated stamps are handled as in a CSV log.
* ``effort``: ``"held"`` (the default, the CSV format's convention): effort[k] is the torque
  applied from stamp k to stamp k + 1, as a logger of the commands it sends records them;
  ``"measured"``: effort[k] is the torque measured at stamp k, the effect of the period before
  it (a ``joint_state_broadcaster`` reporting the hardware's effort, read before the
  controller's update): the torque over [t_k, t_{k+1}) is then effort[k + 1], and the last
  message's effort is not used.
* ``effort_topic``: commanded torques, ``std_msgs/msg/Float64MultiArray`` as
  ``forward_command_controller`` publishes them (``data``: one per joint, in the URDF's
  order), each held from its receive time: the torque over [t_k, t_{k+1}) is the last command
  received before joint state k + 1. JointState's effort is then not needed; joint states
  before the first command are dropped (a note).
* ``excavating_topics``: ``std_msgs/msg/Bool``, one topic for every payload link or
  ``{link: topic}``, held from each receive time (false before the first); by default
  ``/excavating/<link>`` (what :mod:`~rassor_pin.io.bag_writing` writes) or ``/excavating``.
* A broken bag is a :class:`~rassor_pin.exceptions.LogError` naming the topic, the message
  (0-based index among the topic's messages, in the bag's order) and its stamp: a topic that
  is missing (the bag's topics and types are listed) or of another type, a model joint missing
  from ``name``, an empty ``effort``, arrays of unequal length, NaN or infinity
  (``nonfinite="split"`` cuts them out, as in a CSV log). The notes and errors of the shared
  steps name message indices and fields instead of CSV rows and columns.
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

__all__ = [
    "BATCH",
    "EFFORT_CONVENTIONS",
    "EXCAVATING_TOPIC",
    "JOINT_STATES_TOPIC",
    "BagLog",
    "bag_kind",
    "read_bag",
]

JOINT_STATES_TOPIC = "/joint_states"
"""The default joint-state topic."""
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
    """A log read from a bag: a :class:`~rassor_pin.io.log_format.RobotLog`, and its clock.

    Attributes:
        origin_ns: The bag time [ns] of t = 0 (the first sample's stamp).
        topic: The joint-state topic.
        ignored_joints: JointState names the model does not have.
    """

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
    """Read a bag's joint states (and commands, flags) as a log (see the module docstring).

    Args:
        path: The bag (only read).
        robot: The robot recorded: its joints' names, types and units, its payload links.
        joint_states: The ``sensor_msgs/msg/JointState`` topic.
        effort: ``"held"`` or ``"measured"``: what JointState's effort at a stamp is.
        effort_topic: A ``std_msgs/msg/Float64MultiArray`` topic of commanded torques to use
            instead of JointState's effort.
        excavating_topics: ``std_msgs/msg/Bool`` topic(s) of the excavation flags.
        options: Cleaning, gaps, rates, as for a CSV log (``angles`` must be ``"rad"``).
        progress: A progress bar on stderr while a large bag is read.

    Raises:
        LogError: an unreadable bag or a broken message (module docstring).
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
    notes += more
    cols = log_columns(robot)
    words = _describer(cols, robot.joint_names, js, first, effort_topic, flags)
    log = log_from_arrays(arrays, cols, path, opts, words)
    base = {f.name: getattr(log, f.name) for f in dataclasses.fields(RobotLog)}
    base["notes"] = (*notes, *log.notes)
    origin = int(js.time_ns[first])
    return BagLog(**base, origin_ns=origin, topic=joint_states, ignored_joints=js.ignored)


class _Stream:
    """One topic's messages, decoded a batch at a time into arrays (rows: message indices).

    ``fields`` holds one array per field of the kind, (n, width): JointState's in the robot's
    joint order; ``given[f]`` the first message with field f non-empty, ``empty[f]`` the
    first without (or -1)."""

    def __init__(
        self,
        topic: str,
        kind: MessageKind,
        capacity: int,
        decoder: Callable[[list[bytes]], list[Any]],
        joints: Sequence[str],
        required: Sequence[bool],
        path: Path,
    ) -> None:
        self.topic, self.kind, self.decoder, self.path = topic, kind, decoder, path
        self.joints, self.required = tuple(joints), tuple(required)
        width = 1 if kind is BOOL else len(joints)
        cap = max(capacity, 1)
        self.stamp = np.zeros(cap, np.int64)
        self.recv = np.zeros(cap, np.int64)
        self.fields = [np.empty((cap, width)) for _ in kind.fields]
        self.given = [-1] * len(kind.fields)
        self.empty = [-1] * len(kind.fields)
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
        order = None
        if self.kind is JOINT_STATE:
            order, extra = _joint_order(d.names, self.joints, self.where(int(rows[0])), self.path)
            self.ignored = tuple(sorted({*self.ignored, *extra}))
        want = len(d.names) if order is not None else self.fields[0].shape[1]
        for f, a in enumerate(d.arrays):
            if a.shape[1] == 0 and want:
                self.empty[f] = int(rows[0]) if self.empty[f] < 0 else min(self.empty[f], rows[0])
                continue
            if a.shape[1] != want:
                self._unequal(int(rows[0]), f, a.shape[1], want)
            self.given[f] = int(rows[0]) if self.given[f] < 0 else min(self.given[f], rows[0])
            self.fields[f][rows] = a if order is None else a[:, order]

    def _unequal(self, i: int, f: int, count: int, want: int) -> None:
        name = self.kind.fields[f]
        per = "JointState.name" if self.kind is JOINT_STATE else "the robot's joints"
        raise LogError(
            f"{self.where(i)}: {name} has {count} entries but {per} has {want}; every array "
            "must give one value per joint",
            self.path,
        )

    def finish(self, use: Sequence[bool], nonfinite: str) -> None:
        """Trim to the messages read; refuse an empty required field, a field given in some
        messages only, and (unless ``nonfinite == "split"``) non-finite values."""
        for a in (self.stamp, self.recv, *self.fields):
            a.resize((self.n, *a.shape[1:]), refcheck=False)
        for f, name in enumerate(self.kind.fields):
            if not use[f]:
                continue
            if self.empty[f] >= 0 and (self.required[f] or self.given[f] >= 0):
                i = self.empty[f]
                what = f"while message {self.given[f]} gives them" if self.given[f] >= 0 else ""
                raise LogError(
                    f"{self.where(i)}: {name} is empty {what}; {_FIX.get(name, _FIX['data'])}",
                    self.path,
                )
            if nonfinite == "error" and self.given[f] >= 0:
                self._refuse_nonfinite(f, name)

    def _refuse_nonfinite(self, f: int, name: str) -> None:
        bad = ~np.isfinite(self.fields[f])
        if bad.any():
            i, j = (int(x) for x in np.argwhere(bad)[0])
            label = self.joints[j] if self.kind is JOINT_STATE else str(j)
            raise LogError(
                f"{self.where(i)}: {name}[{label}] is {float(self.fields[f][i, j])!r} "
                f"({int(bad.any(axis=1).sum())} message(s) with NaN or infinity); missing "
                "samples are not guessed: pass nonfinite='split' (--nonfinite split) to cut "
                "those messages out",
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
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        with reader:
            have = {name: str(info.msgtype) for name, info in reader.topics.items()}
            counts = {name: info.msgcount for name, info in reader.topics.items()}
            plan, flags, notes = _plan(
                path, robot, have, joint_states, effort_topic, excavating_topics
            )
            streams = {
                topic: _stream(reader, path, topic, k, counts[topic], robot, effort_topic)
                for topic, k in plan.items()
            }
            _pump(reader, streams, sum(counts[t] for t in plan), progress)
    except LogError:
        raise
    except Exception as exc:  # rosbags' errors on a corrupt or unsupported bag
        raise LogError(f"cannot be read as a ROS bag ({type(exc).__name__}: {exc})", path) from None
    for topic, s in streams.items():
        if s.n == 0:
            raise LogError(f"topic {topic!r} has no messages", path)
        js = s.kind is JOINT_STATE
        s.finish(
            [True, opts.velocity != "savgol", effort_topic is None] if js else [True],
            opts.nonfinite,
        )
    return streams, flags, notes


def _stream(
    reader: Any,
    path: Path,
    topic: str,
    kind: MessageKind,
    count: int,
    robot: RobotModel,
    effort_topic: str | None,
) -> _Stream:
    deserialize = partial(reader.deserialize, typ=kind.type)
    decoder = partial(decode, kind=kind, ros1=not reader.is2, deserialize=deserialize)
    required = (True, False, effort_topic is None) if kind is JOINT_STATE else (True,)
    return _Stream(topic, kind, count, decoder, robot.joint_names, required, path)


def _pump(reader: Any, streams: dict[str, _Stream], total: int, progress: bool) -> None:
    """Every message of the topics into its stream, a batch at a time."""
    from tqdm import tqdm

    conns = [c for c in reader.connections if c.topic in streams]
    show = progress and total >= PROGRESS_MIN_MESSAGES
    with tqdm(
        total=total,
        unit="msg",
        desc="read bag",
        file=sys.stderr,
        leave=False,
        mininterval=0.5,
        disable=not show,
    ) as bar:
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
    links = tuple(robot.payload_links)
    listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(have.items())) or "none"

    def need(topic: str, kind: MessageKind, option: str) -> None:
        if topic not in have:
            raise LogError(
                f"has no topic {topic!r}; its topics (types) are: {listing}. Give the topic "
                f"to read with {option}",
                path,
            )
        if have[topic] != kind.type:
            raise LogError(
                f"topic {topic!r} is of type {have[topic]}, not {kind.type}; give a "
                f"{kind.type} topic with {option}",
                path,
            )

    plan = {joint_states: JOINT_STATE}
    need(joint_states, JOINT_STATE, "--joint-states TOPIC")
    if effort_topic is not None:
        need(effort_topic, FLOAT64_ARRAY, "--effort-topic TOPIC")
        plan[effort_topic] = FLOAT64_ARRAY
    flags, notes = _flag_topics(have, links, excavating)
    for topic in dict.fromkeys(flags.values()):
        need(topic, BOOL, "--excavating-topic TOPIC")
        plan[topic] = BOOL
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
        missing = [link for link in links if link not in excavating]
        unknown = [link for link in excavating if link not in links]
        if missing or unknown:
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
    q, dq, eff = js.fields
    first, stop = 0, js.n
    if effort_topic is not None:
        cmd = streams[effort_topic]
        nxt = np.append(js.recv[1:], np.iinfo(np.int64).max)
        idx = np.searchsorted(cmd.recv, nxt, side="left") - 1
        first = int(np.argmax(idx >= 0)) if idx[-1] >= 0 else js.n
        if js.n - first < 3:
            raise LogError(
                f"topic {effort_topic!r}: no command was received before the last "
                f"joint states of {js.topic}",
                js.path,
            )
        tau = cmd.fields[0][idx[first:]]
        notes.append(
            f"torques: the commands of {effort_topic}, each held from its receive time"
            + (
                f"; the {first} joint state(s) before the first command were dropped"
                if first
                else ""
            )
        )
    elif effort == "measured":
        stop, tau = js.n - 1, eff[1:]
        notes.append(
            "efforts read as measured at each stamp (effort='measured'): the torque "
            "over [t_k, t_k+1) is the next message's effort, the last one unused"
        )
    else:
        tau = eff
        notes.append(
            "efforts read as held from each stamp to the next (effort='held', the CSV "
            "convention; effort='measured' for efforts measured at each stamp)"
        )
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
        arrays["flags"] = _held_flags(js.recv[first:stop], [streams[t] for t in flags.values()])
    return arrays, first, notes


def _held_flags(recv: np.ndarray, topics: Sequence[_Stream]) -> np.ndarray:
    """Each Bool topic's last value received at or before each joint state (0 before its
    first message), (n, P)."""
    out = np.zeros((recv.size, len(topics)))
    for k, s in enumerate(topics):
        idx = np.searchsorted(s.recv, recv, side="right") - 1
        out[:, k] = np.where(idx >= 0, s.fields[0][np.maximum(idx, 0), 0], 0.0)
    return out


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
