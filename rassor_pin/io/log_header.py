"""The header line of a log: its column names checked against the robot's columns.

A header is refused (:class:`~rassor_pin.exceptions.LogError`, row 0) when it is separated by
semicolons or tabs, names a column twice, lacks a column the robot needs (the message names
every missing column, the columns expected and the joint columns found, with the closest
name in the header and a unit hint), has columns of joints the robot does not have, gives
some joint rates or payload-link flags but not all, or gives both the one ``excavating``
column and per-link ones. Columns that are not the robot's are ignored with a note, and with
a warning when one is close to a column the log lacks (a typo, or another unit).
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import LogError
from ..params import JOINT_UNITS
from .log_format import (
    EXCAVATING_COLUMN,
    EXCAVATING_PREFIX,
    LogColumns,
    ReadReport,
    joint_column_index,
    span,
)


@dataclass(frozen=True)
class LogLayout:
    """Which of the robot's ``columns`` a log's ``header`` (names in file order) has: every
    joint's rate (``has_rates``) or none, and the flag columns read (``()``,
    ``("excavating",)`` or one per payload link, in the robot's order)."""

    columns: LogColumns
    header: tuple[str, ...]
    has_rates: bool
    flags: tuple[str, ...]

    @property
    def wanted(self) -> tuple[str, ...]:
        """The columns read, in the order of the table's columns."""
        return (*self.columns.columns(rates=self.has_rates), *self.flags)


def parse_header(line: str, path: Path, cols: LogColumns) -> list[str]:
    """The column names of a header line (quotes and spaces around names removed)."""
    names = [c.strip().strip('"').strip("'") for c in line.rstrip("\r\n").split(",")]
    if len(names) == 1:
        for sep, label in ((";", "semicolons"), ("\t", "tabs")):
            if sep in line:
                msg = (
                    f"the header is separated by {label}, not commas; save the log as "
                    f"comma-separated values with the header {','.join(cols.columns())}"
                )
                raise LogError(msg, path, row=0, value=line.strip())
    return names


def check_header(
    header: Sequence[str], path: Path, cols: LogColumns, velocity: str = "auto"
) -> LogLayout:
    """The layout of a header (LogError for what the module docstring lists)."""
    twice = next((h for k, h in enumerate(header) if h in header[:k]), None)
    if twice is not None:
        msg = f"the header names column {twice!r} twice; rename or remove one"
        raise LogError(msg, path, column=twice)
    _check_missing(header, path, cols)
    _check_extra_joints(header, path, cols)
    has_rates = _check_rates(header, path, cols)
    if velocity == "log" and not has_rates:
        units = sorted({cols.unit(n) for n in cols.dq})
        msg = (
            f"has no rate columns but velocity='log' was asked for; add {span(cols.dq)} "
            f"[{', '.join(units)}] or let q̇ be estimated (velocity='auto')"
        )
        raise LogError(msg, path, column=cols.dq[0])
    return LogLayout(cols, tuple(header), has_rates, _check_flags(header, path, cols))


def _check_missing(header: Sequence[str], path: Path, cols: LogColumns) -> None:
    missing = [c for c in cols.required if c not in header]
    if not missing:
        return
    c = missing[0]
    near = suggest(c, [h for h in header if h not in cols.known])
    hint = f"; did you mean {near!r}? Rename it to {c!r}" if near else ""
    robot = cols.robot()
    msg = (
        f"column {c!r} [{cols.unit(c)}] is missing (missing: {', '.join(missing)}; the header "
        f"has {', '.join(repr(h) for h in header)}){hint}{unit_hint(near, c, cols)}. "
        f"{robot[0].upper()}{robot[1:]} needs the columns t_s, {span(cols.q)}, "
        f"{span(cols.tau)} (and optionally {span(cols.dq)}); {_found(header, cols)}"
    )
    raise LogError(msg, path, column=c, row=0, value=near)


def _found(header: Sequence[str], cols: LogColumns) -> str:
    """The joint columns of a header, and the joint count they suggest."""
    joint = {h: _joint_of(h) for h in header if _joint_of(h)}
    if not joint:
        return "the header has no joint columns"
    n = max(joint.values())
    other = (
        f": the log of a {n}-joint robot? Read it with the robot it was recorded on "
        "(robot=…, --urdf)"
        if n != cols.n_joints
        else ""
    )
    return f"found {', '.join(joint)}{other}"


def _joint_of(name: str) -> int:
    """The 1-based joint of a name shaped like a joint column, else 0."""
    return (joint_column_index(name) or ("", 0))[1]


def _check_extra_joints(header: Sequence[str], path: Path, cols: LogColumns) -> None:
    extra = [h for h in header if _joint_of(h) > cols.n_joints]
    if extra:
        n = max(_joint_of(h) for h in extra)
        msg = (
            f"has columns of joints that {cols.robot()} does not have: "
            f"{', '.join(repr(h) for h in extra)} (the log of a {n}-joint robot?); read it "
            "with the robot it was recorded on (robot=…, --urdf), or remove those columns"
        )
        raise LogError(msg, path, column=extra[0], row=0)


def _check_rates(header: Sequence[str], path: Path, cols: LogColumns) -> bool:
    """Whether every joint's rate column is there (refused when only some are)."""
    present = [c for c in cols.dq if c in header]
    if len(present) in (0, cols.n_joints):
        return bool(present)
    absent = [c for c in cols.dq if c not in header]
    near = suggest(absent[0], [h for h in header if h not in cols.known])
    hint = f" (did you mean {near!r}?{unit_hint(near, absent[0], cols)})" if near else ""
    both = (
        "give both joint rates or neither"
        if cols.n_joints == 2
        else f"give all {cols.n_joints} joint rates or none"
    )
    msg = (
        f"{_are(present, 'there')} but {_are(absent, 'missing')}{hint}; {both} (then q̇ is "
        "estimated from q)"
    )
    raise LogError(msg, path, column=absent[0], row=0)


def _check_flags(header: Sequence[str], path: Path, cols: LogColumns) -> tuple[str, ...]:
    """The flag columns: the one ``excavating`` column, one per payload link, or none."""
    per_link = [c for c in cols.link_flags if c in header]
    single = EXCAVATING_COLUMN in header
    if single and per_link:
        msg = (
            f"has both the column {EXCAVATING_COLUMN!r} and per-link flags "
            f"({', '.join(repr(c) for c in per_link)}); give one {EXCAVATING_COLUMN!r} column "
            "for every payload link, or one column per link"
        )
        raise LogError(msg, path, column=EXCAVATING_COLUMN, row=0)
    if per_link and len(per_link) < len(cols.link_flags):
        absent = [c for c in cols.link_flags if c not in header]
        msg = (
            f"{_are(per_link, 'there')} but {_are(absent, 'missing')}; give a flag column for "
            f"every payload link ({', '.join(cols.payload_links)}; 0 where a link never digs), "
            f"or one {EXCAVATING_COLUMN!r} column for all"
        )
        raise LogError(msg, path, column=absent[0], row=0)
    return cols.link_flags if per_link else (EXCAVATING_COLUMN,) * single


def _are(names: Sequence[str], what: str) -> str:
    """``column 'a' is there`` / ``columns 'a', 'b' are there``."""
    listed = ", ".join(repr(n) for n in names)
    return f"column {listed} is {what}" if len(names) == 1 else f"columns {listed} are {what}"


def report_unknown_columns(header: Sequence[str], cols: LogColumns, rep: ReadReport) -> None:
    """Note the columns that are not the robot's (they are ignored); warn about those close to
    a column the log lacks, and about flags of links the robot does not have."""
    unknown = [h for h in header if h not in cols.known]
    for col in unknown:
        if col.startswith(EXCAVATING_PREFIX):
            links = ", ".join(cols.payload_links) or "none named: give the robot, or payload_links"
            near = suggest(col, cols.link_flags)
            rep.warns.append(
                f"column {col!r} is not the flag of a payload link of {cols.robot()} "
                f"(payload links: {links}) and is ignored"
                + (f"; did you mean {near!r}?" if near and near not in header else "")
            )
            continue
        near = suggest(col, cols.known)
        if near is not None and near not in header:
            rep.warns.append(
                f"column {col!r} is not a log column and is ignored; did you mean {near!r}?"
                + unit_hint(col, near, cols)
            )
    if unknown:
        rep.notes.append(f"ignored columns: {', '.join(repr(c) for c in unknown)}")


def suggest(name: str, candidates: Sequence[str]) -> str | None:
    """The candidate closest to ``name`` (case-insensitive), or ``None``."""
    lower = {h.lower(): h for h in candidates}
    match = difflib.get_close_matches(name.lower(), list(lower), n=1, cutoff=0.5)
    return lower[match[0]] if match else None


def unit_hint(name: str | None, wanted: str, cols: LogColumns) -> str:
    """What a column's name says about its unit, when it is close to the column ``wanted``."""
    if not name:
        return ""
    low = name.lower()
    if "deg" in low:
        return (
            " (the log's angles must be in radians: multiply degrees by π/180, or rename the "
            "column and read with angles='deg' / --angles deg)"
        )
    if low.endswith("ms") or "_ms" in low or "msec" in low:
        return " (times must be in seconds: divide milliseconds by 1000)"
    if "rpm" in low:
        return " (rates must be in rad/s: multiply rpm by 2π/60)"
    if "nmm" in low or "mnm" in low:
        return " (torques must be in N·m)"
    return _joint_unit_hint(name, wanted, cols)


def _joint_unit_hint(name: str, wanted: str, cols: LogColumns) -> str:
    """`` (joint 3 is prismatic: …)`` when ``name`` is joint 3's column in the other unit."""
    a, b = joint_column_index(name), joint_column_index(wanted)
    if a is None or b is None or a != b or not 1 <= b[1] <= cols.n_joints:
        return ""
    kind = cols.joint_types[b[1] - 1]
    what = "a displacement in m" if JOINT_UNITS[kind] == "m" else "an angle in rad"
    effort = cols.effort_unit(b[1] - 1)
    return f" (joint {b[1]} is {kind}: its coordinate is {what}, its effort in {effort})"
