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

The torque convention is a zero-order hold: the torque in row k is the one applied over
[t_k, t_{k+1}) (what a controller commands after reading the sample at t_k), so the torque
of the last row is not used. Columns may come in any order; other columns are ignored (and
reported); lines starting with ``#`` and blank lines are skipped. Without the rate columns
q̇ is estimated from q by a Savitzky–Golay filter (``scipy.signal.savgol_filter`` with
``deriv=1``), and the choice is reported. The angle of a ``continuous`` joint may be logged
wrapped to (−π, π]: it is unwrapped (``np.unwrap`` within each segment, with a note) before
anything is interpolated or differentiated.

The joint count and units come from the robot the log is read for
(:func:`~rassor_pin.io.log_reading.read_log` with a
:class:`~rassor_pin.model.robot.RobotModel`, or ``n_joints`` / ``joint_units``); without
either a log is the paper's two revolute joints. A log with columns for another number of
joints, or another unit, is refused naming the columns expected and found.

What :func:`~rassor_pin.io.log_reading.read_log` does with imperfect logs (every action is
reported in :attr:`RobotLog.notes` or :attr:`RobotLog.warnings`, nothing is done silently):

* a missing or misnamed column, a non-numeric or empty cell, a row with the wrong number of
  fields, a NaN or infinite value, time going backwards, two rows with the same time stamp
  but different values, or a flag that is not 0 or 1: :class:`~rassor_pin.exceptions.LogError`
  naming the file, column, 1-based data row (and file line), the value, and what to do.
  NaN/inf rows can instead be cut out with ``nonfinite="split"`` (the log is split around
  them); see :mod:`~rassor_pin.io.log_cleaning`;
* rows repeated exactly (same time stamp, same values): the copies are dropped (a note);
* outliers (a spike in a coordinate, rate or torque: further from the running median of
  :data:`~rassor_pin.io.log_cleaning.OUTLIER_WINDOW` samples than
  :data:`~rassor_pin.io.log_cleaning.OUTLIER_SIGMAS` robust σ and the signal's 10–90 %
  spread): those rows are dropped and the log is split there, with a warning naming them
  (``outliers="keep"`` turns the test off); more than
  :data:`~rassor_pin.io.log_cleaning.MAX_OUTLIER_FRACTION` of the rows:
  :class:`~rassor_pin.exceptions.LogError`;
* torques beyond :data:`~rassor_pin.io.log_units.MAX_TORQUE_NM` (forces beyond
  :data:`~rassor_pin.io.log_units.MAX_FORCE_N`; no excavator joint produces them: a scale or
  unit error), or a Savitzky–Golay window longer than the log's longest stretch:
  :class:`~rassor_pin.exceptions.LogError` with the numbers;
  :func:`~rassor_pin.io.log_units.check_torque_scale` (which the estimator calls with the
  URDF's numbers) compares the torques with the effort limits and the gravity torque
  (mN·m, kN·m);
* a folder, FIFO or device given as the log, or a binary file (other than gzip):
  :class:`~rassor_pin.exceptions.LogError` saying so;
* gaps longer than ``max_gap_s`` (default 0.2 s, the paper's window): the log is split there
  into segments; an integral window never spans a gap (segments shorter than needed are
  dropped, with a note); see :mod:`~rassor_pin.io.log_segments`;
* irregular sampling (period jitter above 1e-6 relative): each segment is resampled onto a
  uniform grid at the median period: q and q̇ by linear interpolation, τ by averaging the
  zero-order-hold torque exactly over each new period (so ∫τ dt is conserved exactly), the
  excavation flags as a zero-order hold;
* angles that look like degrees (|q| above 1.5 turns, or rates above 100 rad/s),
  displacements that look like millimetres, logged rates that are not the derivative of
  the coordinates (a unit factor such as 57.3 or a flipped sign), or a period longer than
  50 ms (milliseconds in ``t_s``?): a warning with the factor (``angles="deg"`` converts the
  angles of a log in degrees; ``strict=True`` turns warnings into errors); see
  :mod:`~rassor_pin.io.log_units`. A Python :class:`LogWarning` is also issued for each
  warning.

Whether a log excites the robot enough to identify a mass is decided by the estimator,
which reports "not identifiable" with advice instead of a number.

:func:`~rassor_pin.io.log_writing.write_log` writes the measured signals of a simulation in
this format (gzip-compressed when the name ends in ``.gz``). The input file of ``read_log``
is only ever opened for reading, and read as a stream (memory bounded by the arrays read).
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

__all__ = [
    "COLUMNS",
    "DEG",
    "EXCAVATING_COLUMN",
    "EXCAVATING_PREFIX",
    "OPTIONAL_COLUMNS",
    "PAPER_JOINTS",
    "REQUIRED_COLUMNS",
    "TIME_COLUMN",
    "LogColumns",
    "LogWarning",
    "ReadReport",
    "RobotLog",
    "joint_column_index",
    "log_columns",
    "span",
]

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
    """The columns of a log for one robot (its joints' types and its payload links).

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
        """``"rad"`` or ``"m"`` per joint."""
        return tuple(JOINT_UNITS[t] for t in self.joint_types)

    @property
    def q(self) -> tuple[str, ...]:
        """``q{i}_rad`` / ``q{i}_m`` per joint."""
        return tuple(f"q{i}_{u}" for i, u in enumerate(self.joint_units, start=1))

    @property
    def dq(self) -> tuple[str, ...]:
        """``dq{i}_rad_s`` / ``dq{i}_m_s`` per joint."""
        return tuple(f"dq{i}_{u}_s" for i, u in enumerate(self.joint_units, start=1))

    @property
    def tau(self) -> tuple[str, ...]:
        """``tau{i}_Nm`` / ``tau{i}_N`` per joint."""
        return tuple(effort_column(j, u) for j, u in enumerate(self.joint_units))

    @property
    def required(self) -> tuple[str, ...]:
        """The columns every log of this robot has."""
        return (TIME_COLUMN, *self.q, *self.tau)

    @property
    def link_flags(self) -> tuple[str, ...]:
        """``excavating_<link>`` per payload link."""
        return tuple(EXCAVATING_PREFIX + link for link in self.payload_links)

    @property
    def known(self) -> tuple[str, ...]:
        """Every column a log of this robot may have."""
        return (*self.columns(rates=True), EXCAVATING_COLUMN, *self.link_flags)

    @property
    def continuous(self) -> tuple[int, ...]:
        """Indices of the continuous joints."""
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
        for names, units in (
            (self.q, self.joint_units),
            (self.dq, [RATE_UNITS[u] for u in self.joint_units]),
            (self.tau, [EFFORT_UNITS[u] for u in self.joint_units]),
        ):
            if name in names:
                return units[names.index(name)]
        return ""

    def effort_unit(self, j: int) -> str:
        """``"N·m"`` or ``"N"`` for joint index j."""
        return EFFORT_UNITS[self.joint_units[j]]

    def rate_unit(self, j: int) -> str:
        """``"rad/s"`` or ``"m/s"`` for joint index j."""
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
    """The columns of a log for a robot, or for joints given explicitly.

    Args:
        robot: The robot (its joint types, payload links and name); or ``None``.
        n_joints: N without a robot (default: the paper's 2).
        joint_units: ``"rad"`` or ``"m"`` per joint without a robot (default all ``"rad"``).
        joint_types: Instead of the units: each joint's type (``"continuous"`` angles are
            unwrapped).
        payload_links: The payload links' names (default: the robot's).

    Raises:
        ValueError: counts or units that disagree with each other or with the robot.
    """
    links = tuple(payload_links)
    if robot is not None:
        types = tuple(robot.joint_types)
        for given, what in ((joint_types, "joint_types"), (joint_units, "joint_units")):
            theirs = types if what == "joint_types" else tuple(robot.joint_units)
            if given is not None and tuple(given) != theirs:
                raise ValueError(f"{what} = {list(given)} disagree with the robot's {theirs}")
        if n_joints is not None and n_joints != len(types):
            raise ValueError(f"n_joints = {n_joints} but the robot has {len(types)} joints")
        name = getattr(robot, "name", "") or ""
        return LogColumns(types, links or tuple(robot.payload_links), str(name))
    types = _types_from(n_joints, joint_units, joint_types)
    return LogColumns(types, links)


def _types_from(
    n_joints: int | None, joint_units: Sequence[str] | None, joint_types: Sequence[str] | None
) -> tuple[str, ...]:
    """Joint types from explicit arguments (the paper's two revolute joints by default)."""
    if joint_types is not None:
        types = tuple(joint_types)
        if joint_units is not None and tuple(JOINT_UNITS.get(t, "") for t in types) != tuple(
            joint_units
        ):
            raise ValueError(f"joint_units {list(joint_units)} disagree with {list(types)}")
    elif joint_units is not None:
        bad = [u for u in joint_units if u not in _TYPE_OF_UNIT]
        if bad:
            raise ValueError(f"joint units {bad} must be 'rad' or 'm'")
        types = tuple(_TYPE_OF_UNIT[u] for u in joint_units)
    else:
        if n_joints is not None and (isinstance(n_joints, bool) or n_joints < 1):
            raise ValueError(f"n_joints = {n_joints!r} must be a positive integer")
        types = PAPER_JOINTS if n_joints is None else ("revolute",) * int(n_joints)
    if n_joints is not None and len(types) != n_joints:
        raise ValueError(f"n_joints = {n_joints} but {len(types)} joints are described")
    return types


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
    """A log read by :func:`~rassor_pin.io.log_reading.read_log`: uniformly sampled segments
    in SI units, N joints.

    Attributes:
        path: The file read (``None`` if built from arrays).
        t: Sample times t_k [s], shape (n,); uniform with period ``dt`` inside each segment.
        q: Joint coordinates [rad or m], shape (n, N).
        dq: Joint rates [rad/s or m/s], shape (n, N) (logged, or estimated:
            ``velocity_source``).
        tau: Joint torques [N·m] (forces [N]) applied over [t_k, t_{k+1}), shape (n, N).
        dt: Sampling period h [s].
        segments: [start, stop) row ranges of the contiguous pieces (split at gaps).
        velocity_source: ``"log"`` (the rate columns) or ``"savgol"`` (estimated from q).
        resampled: Whether any segment was resampled onto a uniform grid.
        rows_read: Data rows in the file.
        joint_units: ``"rad"`` or ``"m"`` per joint.
        joint_types: ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint.
        payload_links: The payload links the flags are for (in ``excavating``'s column order).
        excavating: Whether each payload link digs or dumps, bool (n, P), or ``None`` when the
            file has no flag column (a single ``excavating`` column read without payload
            links gives one column).
        notes: What was done (informational).
        warnings: What looks wrong (also issued as :class:`LogWarning`).
    """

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
        """N."""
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
        """The flags of one payload link, bool (n,), or ``None`` without flag columns.

        Raises:
            KeyError: ``link`` is not one of :attr:`payload_links`.
        """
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
