"""Reading a log: :func:`read_log` runs the steps of :mod:`~rassor_pin.io.log_format`
(1. the file, header and cells, streamed; 2. the rows cleaned; 3. SI units, magnitudes
checked; 4. uniform segments; 5. joint rates; 6. one
:class:`~rassor_pin.io.log_format.RobotLog` with the unit warnings). :func:`log_from_arrays`
runs steps 2–6 for other formats (the ROS bags of :mod:`~rassor_pin.io.bag_reading`).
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
    """Read and check a log (format and handling: :mod:`~rassor_pin.io.log_format`), in SI
    units and the robot's joint order.

    Args:
        path: The CSV file, plain or gzip-compressed (only read).
        robot: The robot the log was recorded on (joints, units, payload links); without it
            ``n_joints`` / ``joint_units`` / ``joint_types`` (:func:`log_columns`) describe
            the joints (default: the paper's two revolute joints).
        payload_links: The payload links the flag columns are for (default: the robot's).
        velocity: ``"auto"``: the rate columns if present, else a Savitzky–Golay derivative
            of q; ``"log"``: require the rate columns; ``"savgol"``: always estimate.
        angles: ``"deg"``: the angle (and angular rate) columns are in degrees.
        max_gap_s: Gaps longer than this [s] split the log (use the estimator's window Δt).
        nonfinite: ``"error"``: NaN/inf cells raise; ``"split"``: their rows are removed and the
            log split there.
        savgol_window_s, savgol_polyorder: The Savitzky–Golay filter (window rounded to an odd
            number of samples, at least ``savgol_polyorder + 2``).
        cut_unreliable_rates: Cut out (splitting the log) the samples where the estimated q̇
            fails its check (:mod:`~rassor_pin.io.log_rates`).
        outliers: ``"drop"``: rows with an outlier (:mod:`~rassor_pin.io.log_cleaning`) are
            dropped with a warning and the log split there; ``"keep"``: no outlier test.
        strict: Raise :class:`LogError` for any warning.
        progress: A progress bar on stderr while a large file is read.

    Raises:
        LogError: an unreadable file or a bad log; ValueError: a bad option.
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
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"{name} = {getattr(self, name)!r} must be "
                    + " or ".join(", ".join(repr(a) for a in allowed).rsplit(", ", 1))
                )
        if not (self.max_gap_s > 0 and math.isfinite(self.max_gap_s)):
            raise ValueError(f"max_gap_s = {self.max_gap_s!r} s must be > 0")


_CHOICES = {
    "velocity": ("auto", "log", "savgol"),
    "angles": ("rad", "deg"),
    "nonfinite": ("error", "split"),
    "outliers": ("drop", "keep"),
}


def log_from_arrays(
    arrays: Mapping[str, np.ndarray],
    cols: LogColumns,
    path: str | Path | None = None,
    options: ReadOptions | None = None,
    describe: Callable[[str], str] | None = None,
) -> RobotLog:
    """A log from arrays shaped as the CSV table's, through the steps of :func:`read_log`.

    ``arrays`` (used in place): ``"t"`` (n,) [s], ``"q"`` and ``"tau"`` (n, N) in SI units (τ
    of row k applied over [t_k, t_{k+1})), optionally ``"dq"`` (n, N) and ``"flags"`` (n, P)
    0/1, one column per payload link of ``cols``; ``path`` names the source in messages;
    ``options`` as :func:`read_log`'s (``angles="rad"``); ``describe`` rewrites the notes,
    warnings and :class:`LogError` messages (CSV columns, 1-based data rows) in the source's
    words.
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
    logged = table.layout.has_rates
    from_log = logged and opts.velocity != "savgol"
    min_rows = MIN_ROWS if from_log else opts.savgol_polyorder + 2
    rates = RateOptions(
        from_log, logged, opts.savgol_window_s, opts.savgol_polyorder,
        opts.cut_unreliable_rates, min_rows,
    )  # fmt: skip
    segs, h, resampled = uniform_segments(raw, h, raw_segments, inside, rates.min_rows, path, rep)
    del raw
    segs = joint_rates(segs, h, rates, cols, path, rep)
    return _robot_log(table, segs, h, rates.from_log, resampled, rep)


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
    table: LogTable, segs: list[Segment], h: float, rates_from_log: bool, resampled: bool,
    rep: ReadReport,
) -> RobotLog:  # fmt: skip
    """The segments joined into one read-only log (the unit warnings added to ``rep``)."""
    cols = table.columns
    t, q, tau = (_join([getattr(s, name) for s in segs]) for name in ("t", "q", "tau"))
    dq = _join([s.dq for s in segs if s.dq is not None])
    flag_parts = [s.flags for s in segs if s.flags is not None]
    flags = _join(flag_parts) if flag_parts else None
    if flags is not None and flags.shape[1] == 1 and len(cols.payload_links) > 1:
        flags = np.repeat(flags, len(cols.payload_links), axis=1)  # one column for every link
    starts = np.cumsum([0] + [s.n for s in segs])
    segments = tuple((int(starts[i]), int(starts[i + 1])) for i in range(len(segs)))
    unit_warnings(q, dq, rates_from_log, cols, rep)
    for arr in (t, q, dq, tau, flags):
        if arr is not None:
            arr.setflags(write=False)
    return RobotLog(
        table.path, t, q, dq, tau, h, segments, "log" if rates_from_log else "savgol",
        resampled, table.rows_read, cols.joint_units, cols.joint_types, cols.payload_links,
        flags, tuple(rep.notes), tuple(rep.warns),
    )  # fmt: skip


def _join(parts: list[np.ndarray]) -> np.ndarray:
    """One array of the segments' pieces (no copy for one contiguous piece)."""
    if len(parts) == 1 and parts[0].flags.c_contiguous:
        return parts[0]
    return np.concatenate(parts)


def issue_warnings(path: Path | None, warns: Sequence[str], strict: bool) -> None:
    """Raise the first warning when ``strict``; else issue each as a :class:`LogWarning`."""
    if strict and warns:
        raise LogError(warns[0] + " (strict=True: read without strict to go on)", path)
    for w in warns:
        warnings.warn(f"{path}: {w}", LogWarning, stacklevel=3)
