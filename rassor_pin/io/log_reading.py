"""Reading a log: :func:`read_log`, the format and every check of
:mod:`~rassor_pin.io.log_format` as one pipeline of named steps.

1. the file and its header (:mod:`~rassor_pin.io.log_file`, :mod:`~rassor_pin.io.log_header`)
   and its cells, streamed (:mod:`~rassor_pin.io.log_table`);
2. the rows cleaned (:mod:`~rassor_pin.io.log_cleaning`);
3. the signals in SI units, their magnitude checked (:mod:`~rassor_pin.io.log_units`);
4. uniform segments, continuous angles unwrapped (:mod:`~rassor_pin.io.log_segments`);
5. the joint rates (:mod:`~rassor_pin.io.log_rates`);
6. one :class:`~rassor_pin.io.log_format.RobotLog`, with the unit warnings.

:func:`log_from_arrays` runs steps 2–6 on arrays shaped as step 1's, for other formats (the
ROS bags of :mod:`~rassor_pin.io.bag_reading`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..exceptions import LogError
from .log_cleaning import (
    check_flags,
    drop_nonfinite,
    drop_outliers,
    drop_repeated_rows,
    forced_breaks,
)
from .log_format import LogColumns, LogWarning, ReadReport, RobotLog, log_columns
from .log_header import LogLayout
from .log_rates import RateOptions, joint_rates
from .log_segments import Segment, split_at_gaps, take_signals, uniform_segments, unwrap_continuous
from .log_table import MIN_ROWS, BlockSpan, LogTable, read_table
from .log_units import check_effort_magnitude, unit_warnings

if TYPE_CHECKING:
    from ..model.robot import RobotModel

__all__ = ["ReadOptions", "issue_warnings", "log_from_arrays", "read_log"]


def read_log(
    path: str | Path,
    robot: RobotModel | None = None,
    *,
    n_joints: int | None = None,
    joint_units: Sequence[str] | None = None,
    joint_types: Sequence[str] | None = None,
    payload_links: Sequence[str] = (),
    velocity: Literal["auto", "log", "savgol"] = "auto",
    angles: Literal["rad", "deg"] = "rad",
    max_gap_s: float = 0.2,
    nonfinite: Literal["error", "split"] = "error",
    savgol_window_s: float = 0.051,
    savgol_polyorder: int = 3,
    cut_unreliable_rates: bool = True,
    outliers: Literal["drop", "keep"] = "drop",
    strict: bool = False,
    progress: bool = True,
) -> RobotLog:
    """Read and check a log (format and handling: :mod:`~rassor_pin.io.log_format`).

    Args:
        path: The CSV file, plain or gzip-compressed (only read).
        robot: The robot the log was recorded on: its joints' number, types and units, and
            its payload links (the flag columns). Without it, ``n_joints`` /
            ``joint_units`` / ``joint_types`` describe the joints (default: the paper's two
            revolute joints).
        n_joints: N without a robot.
        joint_units: ``"rad"`` or ``"m"`` per joint without a robot.
        joint_types: Instead: ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint.
        payload_links: The payload links the flag columns are for (default: the robot's).
        velocity: ``"auto"``: the rate columns if present, else a Savitzky–Golay derivative
            of q; ``"log"``: require the rate columns; ``"savgol"``: always estimate.
        angles: Unit of the angle (and angular rate) columns: ``"deg"`` converts degrees to
            radians (a prismatic joint's columns are in m either way).
        max_gap_s: Gaps longer than this [s] split the log into segments (use the estimator's
            window Δt).
        nonfinite: ``"error"``: NaN/inf cells raise; ``"split"``: their rows are removed and the
            log is split there (no window spans them).
        savgol_window_s: Length of the Savitzky–Golay window [s] (rounded to an odd number of
            samples, at least ``savgol_polyorder + 2``).
        savgol_polyorder: Polynomial order of the Savitzky–Golay filter.
        cut_unreliable_rates: Cut out (splitting the log) the samples where the estimated q̇
            fails a consistency check against a filter of half the window (fast transients,
            segment edges); see :mod:`~rassor_pin.io.log_rates`.
        outliers: ``"drop"``: rows with an outlier (a spike in a coordinate, rate or torque,
            see :mod:`~rassor_pin.io.log_cleaning`) are dropped with a warning and the log
            split there; ``"keep"``: no outlier test.
        strict: Raise :class:`LogError` for any warning.
        progress: Show a progress bar on stderr while a large file is read.

    Returns:
        The log, in SI units and the robot's joint order.

    Raises:
        LogError: an unreadable file or a bad log (see :mod:`~rassor_pin.io.log_format`).
        ValueError: an option out of its range, or joints described inconsistently.
    """
    path = Path(path)
    cols = log_columns(robot, n_joints, joint_units, joint_types, payload_links)
    opts = ReadOptions(
        velocity, angles, max_gap_s, nonfinite, savgol_window_s, savgol_polyorder,
        cut_unreliable_rates, outliers, strict,
    )  # fmt: skip
    rep = ReadReport()
    log = _log_of_table(read_table(path, cols, velocity, rep, progress), opts, rep)
    issue_warnings(path, log.warnings, strict)
    return log


@dataclass(frozen=True)
class ReadOptions:
    """How a log's rows are cleaned, segmented and differentiated (:func:`read_log`'s
    arguments of the same names)."""

    velocity: Literal["auto", "log", "savgol"] = "auto"
    angles: Literal["rad", "deg"] = "rad"
    max_gap_s: float = 0.2
    nonfinite: Literal["error", "split"] = "error"
    savgol_window_s: float = 0.051
    savgol_polyorder: int = 3
    cut_unreliable_rates: bool = True
    outliers: Literal["drop", "keep"] = "drop"
    strict: bool = False

    def __post_init__(self) -> None:
        _check_options(self.velocity, self.angles, self.max_gap_s, self.nonfinite, self.outliers)


def log_from_arrays(
    arrays: Mapping[str, np.ndarray],
    cols: LogColumns,
    path: str | Path | None = None,
    options: ReadOptions | None = None,
    describe: Callable[[str], str] | None = None,
) -> RobotLog:
    """A log from arrays shaped as the CSV table's, through the same cleaning, segmentation
    and rates as :func:`read_log` (for readers of other formats).

    Args:
        arrays: ``"t"`` (n,) [s], ``"q"`` and ``"tau"`` (n, N) in SI units (τ of row k applied
            over [t_k, t_{k+1})), optionally ``"dq"`` (n, N) and ``"flags"`` (n, P) 0/1, one
            column per payload link of ``cols``. They are used in place (not copied).
        cols: The robot's columns.
        path: The source, for messages.
        options: As :func:`read_log`'s (``angles`` must be ``"rad"``).
        describe: Rewrites the notes, warnings and errors, which name the CSV format's
            columns and 1-based data rows, in the source's words.

    Raises:
        LogError: a bad log, as :func:`read_log` (its message through ``describe``).
    """
    opts = options or ReadOptions()
    if opts.velocity == "log" and "dq" not in arrays:
        raise ValueError("velocity='log' needs the rates (arrays['dq'])")
    flags = cols.link_flags if "flags" in arrays else ()
    layout = LogLayout(cols, (*cols.columns(rates="dq" in arrays), *flags), "dq" in arrays, flags)
    t = arrays["t"]
    if t.size < MIN_ROWS:
        raise LogError(f"has {t.size} sample(s); a log needs at least {MIN_ROWS}", path)
    spans = [BlockSpan(0, t.size, 2, t.size)]
    table = LogTable(Path(path or "<arrays>"), layout, dict(arrays), 1, False, spans, t.size)
    words = describe or (lambda text: text)
    try:
        log = _log_of_table(table, opts, ReadReport())
    except LogError as exc:
        text = str(exc).removeprefix(f"{exc.path}: ")
        raise LogError(words(text), path, exc.column, exc.row, exc.value) from None
    notes, warns = tuple(map(words, log.notes)), tuple(map(words, log.warnings))
    log = replace(log, path=None if path is None else Path(path), notes=notes, warnings=warns)
    issue_warnings(log.path, log.warnings, opts.strict)
    return log


def _log_of_table(table: LogTable, opts: ReadOptions, rep: ReadReport) -> RobotLog:
    """Steps 2–6 of the module docstring on a table as read."""
    path, cols = table.path, table.columns
    keep, removed = _clean_rows(table, opts.nonfinite, opts.outliers, opts.angles, rep)
    forced = forced_breaks(keep, removed)
    raw = take_signals(table, keep, opts.angles, rep)
    check_effort_magnitude(raw.t, raw.tau, cols, path)
    h, raw_segments, inside = split_at_gaps(raw, opts.max_gap_s, forced, path, rep)
    unwrap_continuous(raw, raw_segments, cols, rep)
    from_log = table.has_rates and opts.velocity != "savgol"
    rates = RateOptions(
        from_log=from_log,
        logged=table.has_rates,
        window_s=opts.savgol_window_s,
        polyorder=opts.savgol_polyorder,
        cut_unreliable=opts.cut_unreliable_rates,
        min_rows=MIN_ROWS if from_log else opts.savgol_polyorder + 2,
    )
    segs, h, resampled = uniform_segments(raw, h, raw_segments, inside, rates.min_rows, path, rep)
    del raw
    segs = joint_rates(segs, h, rates, cols, path, rep)
    return _robot_log(table, segs, h, rates.from_log, resampled, rep)


def _check_options(
    velocity: str, angles: str, max_gap_s: float, nonfinite: str, outliers: str
) -> None:
    if velocity not in ("auto", "log", "savgol"):
        raise ValueError(f"velocity = {velocity!r} must be 'auto', 'log' or 'savgol'")
    if angles not in ("rad", "deg"):
        raise ValueError(f"angles = {angles!r} must be 'rad' or 'deg'")
    if not (max_gap_s > 0 and math.isfinite(max_gap_s)):
        raise ValueError(f"max_gap_s = {max_gap_s!r} s must be > 0")
    if nonfinite not in ("error", "split"):
        raise ValueError(f"nonfinite = {nonfinite!r} must be 'error' or 'split'")
    if outliers not in ("drop", "keep"):
        raise ValueError(f"outliers = {outliers!r} must be 'drop' or 'keep'")


def _clean_rows(
    table: LogTable, nonfinite: str, outliers: str, angles: str, rep: ReadReport
) -> tuple[np.ndarray, np.ndarray]:
    """The rows kept, and those removed that split the log (non-finite, outliers)."""
    keep, removed = drop_nonfinite(table, nonfinite, rep)
    check_flags(table, keep)
    drop_repeated_rows(table, keep, rep)
    if outliers == "drop":
        removed = removed | drop_outliers(table, keep, rep, angles)
    if int(keep.sum()) < MIN_ROWS:
        raise LogError(f"has fewer than {MIN_ROWS} usable rows", table.path)
    return keep, removed


def _robot_log(
    table: LogTable,
    segs: list[Segment],
    h: float,
    rates_from_log: bool,
    resampled: bool,
    rep: ReadReport,
) -> RobotLog:
    """The segments joined into one read-only log (the unit warnings added to ``rep``)."""
    cols = table.columns
    t, q, tau = (_join([getattr(s, name) for s in segs]) for name in ("t", "q", "tau"))
    dq = _join([s.dq for s in segs if s.dq is not None])
    flag_parts = [s.flags for s in segs if s.flags is not None]
    flags = _flags(cols, _join(flag_parts)) if flag_parts else None
    starts = np.cumsum([0] + [s.n for s in segs])
    segments = tuple((int(starts[i]), int(starts[i + 1])) for i in range(len(segs)))
    unit_warnings(q, dq, rates_from_log, cols, rep)
    for arr in (t, q, dq, tau, flags):
        if arr is not None:
            arr.setflags(write=False)
    return RobotLog(
        path=table.path,
        t=t,
        q=q,
        dq=dq,
        tau=tau,
        dt=h,
        segments=segments,
        velocity_source="log" if rates_from_log else "savgol",
        resampled=resampled,
        rows_read=table.rows_read,
        joint_units=cols.joint_units,
        joint_types=cols.joint_types,
        payload_links=cols.payload_links,
        excavating=flags,
        notes=tuple(rep.notes),
        warnings=tuple(rep.warns),
    )


def _join(parts: list[np.ndarray]) -> np.ndarray:
    """One array of the segments' pieces (no copy for one contiguous piece)."""
    if len(parts) == 1 and parts[0].flags.c_contiguous:
        return parts[0]
    return np.concatenate(parts)


def _flags(cols: LogColumns, flags: np.ndarray) -> np.ndarray:
    """The flags per payload link, (n, P): the one ``excavating`` column for every link."""
    if flags.shape[1] == 1 and len(cols.payload_links) > 1:
        return np.repeat(flags, len(cols.payload_links), axis=1)
    return flags


def issue_warnings(path: Path | None, warns: Sequence[str], strict: bool) -> None:
    """Raise the first warning when ``strict``; else issue each as a :class:`LogWarning`."""
    if strict and warns:
        raise LogError(warns[0] + " (strict=True: read without strict to go on)", path)
    for w in warns:
        warnings.warn(f"{path}: {w}", LogWarning, stacklevel=3)
