"""Logged robot data: the CSV log format of any robot, and the log as read.

The format
----------
A UTF-8 CSV file (or a gzip-compressed one, e.g. ``run.csv.gz``, recognised by its first
bytes) with one header line and one row per sample. The paper's two-joint arm::

    t_s,q1_rad,q2_rad,dq1_rad_s,dq2_rad_s,tau1_Nm,tau2_Nm
    0,2.2214414690791831,-3.7922377958740794,0,0,6.2571950245402451,0.94051298225338346
    0.001,...

A robot of N joints has one coordinate, one optional rate and one torque column per joint
i = 1 … N (Pinocchio's joint order), each named with the joint's unit: ``rad`` for a revolute
or continuous joint, ``m`` for a prismatic one.

=======================  ==========  ====================================================
column                   unit        meaning
=======================  ==========  ====================================================
``t_s``                  s           sample time t_k, strictly increasing
``q{i}_rad``             rad         angle of revolute (or continuous) joint i
``q{i}_m``               m           displacement of prismatic joint i
``dq{i}_rad_s``          rad/s       optional: q̇_i at t_k (give every joint's rate or none)
``dq{i}_m_s``            m/s         optional: the same for a prismatic joint
``tau{i}_Nm``            N·m         torque of revolute joint i applied from t_k to t_{k+1}
``tau{i}_N``             N           force of prismatic joint i applied from t_k to t_{k+1}
``excavating``           0/1         optional: 1 while the payload links dig or dump (all)
``excavating_<link>``    0/1         optional, instead: one flag per payload link (all or
                                     none; ``<link>`` is the link's name in the URDF)
=======================  ==========  ====================================================

On the paper's arm q1 is the arm angle (0 = arm horizontal, + lifts) and q2 the drum angle
relative to the arm (0 = the drum's centre of mass on the arm's line, pointing away from the
pivot); its payload link is ``regolith``.

The torque in row k is the one applied over [t_k, t_{k+1}) (a zero-order hold: what a
controller commands after reading the sample at t_k), so the last row's torque is not used.
Columns may come in any order; other columns are ignored (and reported); ``#`` lines and
blank lines are skipped. The joint count and units come from the robot the log is read for
(:func:`~rassor_pin.io.log_reading.read_log` with a robot, or ``n_joints`` / ``joint_units``;
by default the paper's two revolute joints); a log with columns for another number of joints,
or another unit, is refused naming the columns expected and found.

Every check and action of :func:`~rassor_pin.io.log_reading.read_log` is reported in
:attr:`RobotLog.notes` or :attr:`RobotLog.warnings` (each warning also issued as a
:class:`LogWarning`; ``strict=True`` makes them errors); a bad log is a
:class:`~rassor_pin.exceptions.LogError` naming the file, column, 1-based data row (and file
line), the value and what to do. In the order they are applied: the input file (a folder,
FIFO, socket or device, a binary file; :mod:`~rassor_pin.io.log_file`), the header
(:mod:`~rassor_pin.io.log_header`), the cells (:mod:`~rassor_pin.io.log_table`), NaN/inf,
flags, time order, repeated rows and outliers (:mod:`~rassor_pin.io.log_cleaning`), torque
magnitude and units (:mod:`~rassor_pin.io.log_units`), gaps longer than ``max_gap_s`` split
into segments, irregular sampling resampled and ``continuous`` angles unwrapped
(:mod:`~rassor_pin.io.log_segments`), q̇ from the rate columns or a Savitzky–Golay derivative
of q (:mod:`~rassor_pin.io.log_rates`). Whether a log excites the robot enough to identify a
mass is decided by the estimator. :func:`~rassor_pin.io.log_writing.write_log` writes this
format. The input is only read, as a stream (memory bounded by the arrays read).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..params import EFFORT_UNITS, JOINT_UNITS, RATE_UNITS, effort_column

if TYPE_CHECKING:
    from ..model.robot import RobotModel


TIME_COLUMN = "t_s"
"""The sample-time column [s]."""
EXCAVATING_COLUMN = "excavating"
"""Optional flag column: 1 while the payload links dig or dump, else 0 (every link)."""
EXCAVATING_PREFIX = "excavating_"
"""Prefix of the per-link flag columns ``excavating_<link>``."""
_TYPE_OF_UNIT = {"rad": "revolute", "m": "prismatic"}
DEG = math.pi / 180.0
"""One degree [rad]."""
PAPER_JOINTS = ("revolute", "revolute")
"""The joints of a log read without a robot: the paper's arm and drum."""
_JOINT_COLUMN = re.compile(r"^(q|dq|tau)(\d+)_(rad|m|rad_s|m_s|Nm|N)$")


class LogWarning(UserWarning):
    """A log that was read, but looks wrong (see :attr:`RobotLog.warnings`)."""


@dataclass(frozen=True)
class LogColumns:
    """The columns of a log for one robot.

    Attributes:
        joint_types: ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint.
        payload_links: The payload links, in the robot's order (the flag columns' names).
        robot_name: Shown in messages (e.g. the URDF file's name), or ``""``.
    """

    joint_types: tuple[str, ...] = PAPER_JOINTS
    payload_links: tuple[str, ...] = ()
    robot_name: str = ""

    @classmethod
    def from_units(cls, units: Sequence[str]) -> LogColumns:
        """Revolute joints for ``"rad"``, prismatic for ``"m"``."""
        bad = [u for u in units if u not in _TYPE_OF_UNIT]
        if bad:
            raise ValueError(f"joint units {bad} must be 'rad' or 'm'")
        return cls(tuple(_TYPE_OF_UNIT[u] for u in units))

    def __post_init__(self) -> None:
        if not self.joint_types:
            raise ValueError("a log needs at least one joint")
        bad = [t for t in self.joint_types if t not in JOINT_UNITS]
        if bad:
            raise ValueError(f"joint types {bad} must be one of {sorted(JOINT_UNITS)}")
        if len(set(self.payload_links)) != len(self.payload_links):
            raise ValueError(f"payload links {list(self.payload_links)} repeat a name")

    @property
    def n_joints(self) -> int:
        return len(self.joint_types)

    @property
    def joint_units(self) -> tuple[str, ...]:
        return tuple(JOINT_UNITS[t] for t in self.joint_types)

    @property
    def q(self) -> tuple[str, ...]:
        return tuple(f"q{i}_{u}" for i, u in enumerate(self.joint_units, start=1))

    @property
    def dq(self) -> tuple[str, ...]:
        return tuple(f"dq{i}_{u}_s" for i, u in enumerate(self.joint_units, start=1))

    @property
    def tau(self) -> tuple[str, ...]:
        return tuple(effort_column(j, u) for j, u in enumerate(self.joint_units))

    @property
    def required(self) -> tuple[str, ...]:
        return (TIME_COLUMN, *self.q, *self.tau)

    @property
    def link_flags(self) -> tuple[str, ...]:
        return tuple(EXCAVATING_PREFIX + link for link in self.payload_links)

    @property
    def known(self) -> tuple[str, ...]:
        """Every column a log of this robot may have."""
        return (*self.columns(rates=True), EXCAVATING_COLUMN, *self.link_flags)

    @property
    def continuous(self) -> tuple[int, ...]:
        return tuple(j for j, t in enumerate(self.joint_types) if t == "continuous")

    @property
    def angular(self) -> tuple[int, ...]:
        """Indices of the joints whose coordinate is an angle."""
        return tuple(j for j, u in enumerate(self.joint_units) if u == "rad")

    def columns(self, rates: bool = True) -> tuple[str, ...]:
        """The joint columns in the order :mod:`~rassor_pin.io.log_writing` writes them."""
        return (TIME_COLUMN, *self.q, *(self.dq if rates else ()), *self.tau)

    def unit(self, name: str) -> str:
        """The unit of a column of this robot's log (``""`` if it is not one)."""
        if name == TIME_COLUMN:
            return "s"
        if name == EXCAVATING_COLUMN or name in self.link_flags:
            return "0/1"
        for names, units in ((self.q, None), (self.dq, RATE_UNITS), (self.tau, EFFORT_UNITS)):
            if name in names:
                u = self.joint_units[names.index(name)]
                return u if units is None else units[u]
        return ""

    def effort_unit(self, j: int) -> str:
        return EFFORT_UNITS[self.joint_units[j]]

    def rate_unit(self, j: int) -> str:
        return RATE_UNITS[self.joint_units[j]]

    def robot(self) -> str:
        """``"a 4-joint robot"`` (with the robot's name if known), for messages."""
        name = f" ({self.robot_name})" if self.robot_name else ""
        return f"a {self.n_joints}-joint robot{name}"


def joint_column_index(name: str) -> tuple[str, int] | None:
    """(``"q"``, ``"dq"`` or ``"tau"``, 1-based joint) of a name shaped like a joint column
    of any robot (e.g. ``q3_m``), or ``None``."""
    m = _JOINT_COLUMN.match(name)
    return (m.group(1), int(m.group(2))) if m else None


def span(names: Sequence[str]) -> str:
    """``q1_rad … q4_rad`` for a run of like-named columns (all listed when units differ or
    there are at most three)."""
    if len(names) <= 3 or len({n.split("_", 1)[1] for n in names}) > 1:
        return ", ".join(names)
    return f"{names[0]} … {names[-1]}"


def log_columns(
    robot: RobotModel | None = None,
    n_joints: int | None = None,
    joint_units: Sequence[str] | None = None,
    joint_types: Sequence[str] | None = None,
    payload_links: Sequence[str] = (),
) -> LogColumns:
    """The columns of a log for a robot (its joint types, payload links and name), or for
    joints given by count (default the paper's 2), units (``"rad"``/``"m"``) or types; the
    payload links default to the robot's.

    Raises:
        ValueError: counts or units that disagree with each other or with the robot.
    """
    links = tuple(payload_links)
    if robot is not None:
        types = tuple(robot.joint_types)
        for given, what, theirs in (
            (joint_types, "joint_types", types),
            (joint_units, "joint_units", tuple(robot.joint_units)),
        ):
            if given is not None and tuple(given) != theirs:
                raise ValueError(f"{what} = {list(given)} disagree with the robot's {theirs}")
        if n_joints is not None and n_joints != len(types):
            raise ValueError(f"n_joints = {n_joints} but the robot has {len(types)} joints")
        name = getattr(robot, "name", "") or ""
        return LogColumns(types, links or tuple(robot.payload_links), str(name))
    if joint_types is not None:
        types = tuple(joint_types)
        if joint_units is not None and tuple(JOINT_UNITS.get(t, "") for t in types) != tuple(
            joint_units
        ):
            raise ValueError(f"joint_units {list(joint_units)} disagree with {list(types)}")
    elif joint_units is not None:
        types = LogColumns.from_units(joint_units).joint_types
    else:
        if n_joints is not None and (isinstance(n_joints, bool) or n_joints < 1):
            raise ValueError(f"n_joints = {n_joints!r} must be a positive integer")
        types = PAPER_JOINTS if n_joints is None else ("revolute",) * int(n_joints)
    if n_joints is not None and len(types) != n_joints:
        raise ValueError(f"n_joints = {n_joints} but {len(types)} joints are described")
    return LogColumns(types, links)


PAPER = LogColumns()
"""The columns of a log read without a robot."""
REQUIRED_COLUMNS: tuple[str, ...] = PAPER.required
"""Columns every log of the paper's arm has."""
OPTIONAL_COLUMNS: tuple[str, ...] = PAPER.dq
"""Its joint rates: both or neither."""
COLUMNS: tuple[str, ...] = PAPER.columns(rates=True)
"""Its columns in the order :func:`~rassor_pin.io.log_writing.write_log` writes them."""


@dataclass(frozen=True, eq=False)
class RobotLog:
    """A log read by :func:`~rassor_pin.io.log_reading.read_log`, in SI units (read-only
    arrays): t (n,) [s], uniform with period ``dt`` inside each of the ``segments`` ([start,
    stop) rows, split at gaps); q, dq (logged or estimated: ``velocity_source`` ``"log"`` or
    ``"savgol"``) and tau (applied over [t_k, t_{k+1})), (n, N) [rad or m, N·m or N];
    ``excavating`` bool (n, P) per ``payload_links`` (one column for a single ``excavating``
    column read without payload links), or ``None`` without flag columns; ``rows_read`` data
    rows in the file (``path``, ``None`` if built from arrays); ``notes`` what was done,
    ``warnings`` what looks wrong (also issued as :class:`LogWarning`)."""

    path: Path | None
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    dt: float
    segments: tuple[tuple[int, int], ...]
    velocity_source: str
    resampled: bool
    rows_read: int
    joint_units: tuple[str, ...]
    joint_types: tuple[str, ...] = ()
    payload_links: tuple[str, ...] = ()
    excavating: np.ndarray | None = None
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n, N = self.t.shape[0], len(self.joint_units)
        for name in ("q", "dq", "tau"):
            shape = getattr(self, name).shape
            if shape != (n, N):
                raise ValueError(f"RobotLog.{name} has shape {shape}, expected ({n}, {N})")
        if self.excavating is not None and self.excavating.shape[0] != n:
            raise ValueError(f"RobotLog.excavating has {self.excavating.shape[0]} rows, not {n}")
        if not self.joint_types:
            types = tuple(_TYPE_OF_UNIT[u] for u in self.joint_units)
            object.__setattr__(self, "joint_types", types)

    @property
    def n_joints(self) -> int:
        return len(self.joint_units)

    @property
    def n_samples(self) -> int:
        """Samples in all segments."""
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Time covered by the segments (gaps excluded) [s]."""
        return float(sum((b - a - 1) * self.dt for a, b in self.segments))

    @property
    def rate(self) -> float:
        """Sampling rate 1/h [Hz]."""
        return 1.0 / self.dt

    def excavating_of(self, link: str) -> np.ndarray | None:
        """The flags of one payload link, bool (n,), or ``None`` without flag columns
        (KeyError if ``link`` is not one of :attr:`payload_links`)."""
        if self.excavating is None:
            return None
        if link not in self.payload_links:
            raise KeyError(f"{link!r} is not a payload link of this log {self.payload_links}")
        return self.excavating[:, self.payload_links.index(link)]


@dataclass
class ReadReport:
    """What reading a log did (notes) and what looks wrong (warnings), in order."""

    notes: list[str] = field(default_factory=list)
    warns: list[str] = field(default_factory=list)
