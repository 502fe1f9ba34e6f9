"""Logged robot data: the CSV log format, and reading it safely.

The format
----------
A UTF-8 CSV file with one header line and one row per sample::

    t_s,q1_rad,q2_rad,dq1_rad_s,dq2_rad_s,tau1_Nm,tau2_Nm
    0,2.2214414690791831,-3.7922377958740794,0,0,6.2571950245402451,0.94051298225338346
    0.001,...

=============  ========  ===========================================================
column         unit      meaning
=============  ========  ===========================================================
``t_s``        s         sample time t_k, strictly increasing
``q1_rad``     rad       arm angle q1 (paper convention: 0 = arm horizontal, + lifts)
``q2_rad``     rad       drum angle q2 relative to the arm (0 = drum's centre of mass on
                         the arm's line, pointing away from the pivot)
``dq1_rad_s``  rad/s     optional: q̇1 at t_k
``dq2_rad_s``  rad/s     optional: q̇2 at t_k (give both rates or neither)
``tau1_Nm``    N·m       torque of the arm joint applied from t_k to t_{k+1}
``tau2_Nm``    N·m       torque of the drum joint applied from t_k to t_{k+1}
=============  ========  ===========================================================

The torque convention is a zero-order hold: the torque in row k is the one applied over
[t_k, t_{k+1}) (what a controller commands after reading the sample at t_k), so the torque
of the last row is not used. Columns may come in any order; other columns are ignored (and
reported); lines starting with ``#`` and blank lines are skipped. Without the rate columns
q̇ is estimated from q by a Savitzky–Golay filter (``scipy.signal.savgol_filter`` with
``deriv=1``), and the choice is reported.

What :func:`read_log` does with imperfect logs (every action is reported in
:attr:`RobotLog.notes` or :attr:`RobotLog.warnings`, nothing is done silently):

* a missing or misnamed column, a non-numeric or empty cell, a row with the wrong number of
  fields, a NaN or infinite value, time going backwards, or two rows with the same time stamp
  but different values: :class:`~rassor_pin.exceptions.LogError` naming the file, column,
  1-based data row (and file line), the value, and what to do. NaN/inf rows can instead be cut
  out with ``nonfinite="split"`` (the log is split around them);
* rows repeated exactly (same time stamp, same values): the copies are dropped (a note);
* outliers (a spike in an angle, rate or torque: further from the running median of
  :data:`OUTLIER_WINDOW` samples than :data:`OUTLIER_SIGMAS` robust σ and the signal's
  10–90 % spread): those rows are dropped and the log is split there, with a warning naming
  them (``outliers="keep"`` turns the test off); more than :data:`MAX_OUTLIER_FRACTION` of
  the rows: :class:`~rassor_pin.exceptions.LogError`;
* torques beyond :data:`MAX_TORQUE_NM` (no excavator joint produces them: a scale or unit
  error), or a Savitzky–Golay window longer than the log's longest stretch:
  :class:`~rassor_pin.exceptions.LogError` with the numbers; :func:`check_torque_scale`
  compares the torques with a URDF's effort limits and gravity torque (mN·m, kN·m);
* a folder, FIFO or device given as the log, or a binary file: :class:`LogError` saying so;
* gaps longer than ``max_gap_s`` (default 0.2 s, the paper's window): the log is split there
  into segments; an integral window never spans a gap (segments shorter than needed are
  dropped, with a note);
* irregular sampling (period jitter above 1e-6 relative): each segment is resampled onto a
  uniform grid at the median period: q and q̇ by linear interpolation, and τ by averaging the
  zero-order-hold torque exactly over each new period (so ∫τ dt is conserved exactly);
* angles that look like degrees (|q| above 1.5 turns, or rates above 100 rad/s), logged rates
  that are not the derivative of the angles (a unit factor such as 57.3 or a flipped sign),
  or a period longer than 50 ms (milliseconds in ``t_s``?): a warning with the factor
  (``angles="deg"`` converts a log in degrees; ``strict=True`` turns warnings into errors).
  A Python :class:`LogWarning` is also issued for each warning.

Whether a log excites the robot enough to identify the mass is decided by the estimator
(:mod:`rassor_pin.estimation.log`), which reports "not identifiable" with advice instead of a
number.

:func:`write_log` writes the measured signals of a simulation in this format. The input file
of :func:`read_log` is only ever opened for reading.
"""

from __future__ import annotations

import csv
import difflib
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..exceptions import LogError, input_file_problem

__all__ = [
    "ANGLE_LIMIT_RAD",
    "COLUMNS",
    "OPTIONAL_COLUMNS",
    "RATE_LIMIT_RAD_S",
    "REQUIRED_COLUMNS",
    "LogWarning",
    "RobotLog",
    "check_torque_scale",
    "read_log",
    "write_log",
    "write_log_arrays",
]

REQUIRED_COLUMNS: tuple[str, ...] = ("t_s", "q1_rad", "q2_rad", "tau1_Nm", "tau2_Nm")
"""Columns every log must have."""
OPTIONAL_COLUMNS: tuple[str, ...] = ("dq1_rad_s", "dq2_rad_s")
"""Joint rates: both or neither."""
COLUMNS: tuple[str, ...] = (
    "t_s",
    "q1_rad",
    "q2_rad",
    "dq1_rad_s",
    "dq2_rad_s",
    "tau1_Nm",
    "tau2_Nm",
)
"""The columns in the order :func:`write_log` writes them."""
_UNITS = {
    "t_s": "s",
    "q1_rad": "rad",
    "q2_rad": "rad",
    "dq1_rad_s": "rad/s",
    "dq2_rad_s": "rad/s",
    "tau1_Nm": "N·m",
    "tau2_Nm": "N·m",
}

ANGLE_LIMIT_RAD = 1.5 * 2 * math.pi
"""|q| beyond which a log's angles are suspected to be in degrees [rad] (1.5 turns)."""
RATE_LIMIT_RAD_S = 100.0
"""|q̇| beyond which a log's rates are suspected to be in degrees (or counts) per second."""
UNIFORM_RTOL = 1e-6
"""Largest |Δt_k − h| / h of a log treated as uniformly sampled (no resampling)."""
MAX_PERIOD_S = 0.05
"""A median sampling period above this [s] is warned about (milliseconds in t_s?)."""
INTERPOLATION_WARN_PERIODS = 5
"""Gaps of more than this many periods (but within max_gap_s) are interpolated with a warning."""
RATE_RATIO_TOL = 0.2
"""Logged rates whose least-squares ratio to the derivative of q differs from 1 by more than
this are warned about."""
MIN_ROWS = 3
"""Fewest data rows a log may have."""
BINARY_SNIFF_BYTES = 65536
"""Bytes read to tell a binary file from text."""
MAX_TORQUE_NM = 1e7
"""Largest plausible |τ| [N·m] of any excavator joint (a 100 t excavator's boom is ~1e6)."""
OUTLIER_WINDOW = 7
"""Samples of the running median against which outliers are found (runs of up to 3)."""
OUTLIER_SIGMAS = 12.0
"""A sample is an outlier when it is further than this many robust σ (1.4826 MAD of the
residuals from the running median) from the running median ..."""
OUTLIER_SPREAD = 1.0
"""... and further than this fraction of the signal's spread (10th to 90th percentile; the
largest ratio in the simulated paper runs, with sensor noise, is 0.59) ..."""
OUTLIER_REL = 1e-6
"""... and further than this fraction of the signal's median magnitude (rounding)."""
MAX_OUTLIER_FRACTION = 0.01
"""More outliers than this fraction of the rows is refused: the log is not spiky, it is wrong."""
EFFORT_FACTOR = 10.0
"""A joint's |τ| beyond this many times the URDF's effort limit is refused (a unit error)."""
DEG = math.pi / 180.0


class LogWarning(UserWarning):
    """A log that was read, but looks wrong (see :attr:`RobotLog.warnings`)."""


@dataclass(frozen=True, eq=False)
class RobotLog:
    """A log read by :func:`read_log`: uniformly sampled segments in SI units.

    Attributes:
        path: The file read (``None`` if built from arrays).
        t: Sample times t_k [s], shape (n,); uniform with period ``dt`` inside each segment.
        q: Joint angles [rad], shape (n, 2).
        dq: Joint rates [rad/s], shape (n, 2) (logged, or estimated: ``velocity_source``).
        tau: Joint torques applied over [t_k, t_{k+1}) [N·m], shape (n, 2).
        dt: Sampling period h [s].
        segments: [start, stop) row ranges of the contiguous pieces (split at gaps).
        velocity_source: ``"log"`` (the rate columns) or ``"savgol"`` (estimated from q).
        resampled: Whether any segment was resampled onto a uniform grid.
        rows_read: Data rows in the file.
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
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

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


# --- writing -------------------------------------------------------------------------------


def write_log_arrays(
    path: str | Path,
    t: np.ndarray,
    q: np.ndarray,
    tau: np.ndarray,
    dq: np.ndarray | None = None,
    *,
    digits: int = 17,
) -> Path:
    """Write arrays as a log (see the module docstring for the format).

    Args:
        path: The CSV file to write (replaced if it exists; its folder is created).
        t: Sample times [s], shape (n,).
        q: Joint angles [rad], shape (n, 2).
        tau: Torques applied over [t_k, t_{k+1}) [N·m], shape (n, 2).
        dq: Joint rates [rad/s], shape (n, 2), or ``None`` to leave the rate columns out.
        digits: Significant digits (17 round-trips doubles exactly).

    Returns:
        The path written.
    """
    path = Path(path)
    t = np.asarray(t, dtype=float).reshape(-1)
    parts = [t[:, None], np.asarray(q, dtype=float).reshape(-1, 2)]
    names = ["t_s", "q1_rad", "q2_rad"]
    if dq is not None:
        parts.append(np.asarray(dq, dtype=float).reshape(-1, 2))
        names += ["dq1_rad_s", "dq2_rad_s"]
    parts.append(np.asarray(tau, dtype=float).reshape(-1, 2))
    names += ["tau1_Nm", "tau2_Nm"]
    if len({p.shape[0] for p in parts}) != 1:
        raise ValueError(
            f"t, q, dq and tau need the same number of rows, got {[len(p) for p in parts]}"
        )
    data = np.hstack(parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        np.savetxt(f, data, fmt=f"%.{digits}g", delimiter=",", header=",".join(names), comments="")
    return path


def write_log(result: Any, path: str | Path, *, velocity: bool = True, digits: int = 17) -> Path:
    """Write the measured signals of a simulation as a log.

    Row k holds t_k, the measured q(t_k) and q̇(t_k), and the torque measured over
    [t_k, t_{k+1}), which is ``result.tau_meas[k + 1]`` (``SimulationResult.tau_meas[k]`` is the
    torque measured over the *previous* period). The simulation's last sample has no
    measured torque after it, so the log has one row fewer than the result; replaying the
    log gives exactly the integral data (𝒴ᵢ, 𝒯ᵢ) that the simulated controller's ICL saw at
    samples 0 … n − 2.

    Args:
        result: A :class:`~rassor_pin.sim.simulation.SimulationResult`.
        path: The CSV file to write (replaced if it exists).
        velocity: Also write the measured rates (otherwise a reader estimates them from q).
        digits: Significant digits.
    """
    n = len(result.t)
    if n < 2:
        raise ValueError("the simulation has fewer than two samples")
    return write_log_arrays(
        path,
        result.t[: n - 1],
        result.q_meas[: n - 1],
        result.tau_meas[1:n],
        result.dq_meas[: n - 1] if velocity else None,
        digits=digits,
    )


# --- reading -------------------------------------------------------------------------------


def _error(
    message: str,
    path: Path | None,
    column: str | None = None,
    row: int | None = None,
    value: Any = None,
) -> LogError:
    return LogError(message, path, column, row, value)


def _suggest(name: str, header: Sequence[str]) -> str | None:
    lower = {h.lower(): h for h in header}
    match = difflib.get_close_matches(name.lower(), list(lower), n=1, cutoff=0.5)
    return lower[match[0]] if match else None


def _unit_hint(name: str | None) -> str:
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
    return ""


def _parse_header(line: str, path: Path) -> list[str]:
    names = [c.strip().strip('"').strip("'") for c in line.rstrip("\r\n").split(",")]
    if len(names) == 1:
        for sep, label in ((";", "semicolons"), ("\t", "tabs")):
            if sep in line:
                raise _error(
                    f"the header is separated by {label}, not commas; save the log as "
                    f"comma-separated values with the header {','.join(COLUMNS)}",
                    path,
                    row=0,
                    value=line.strip(),
                )
    return names


def _locate_bad_cell(
    path: Path, header_line: int, cols: dict[str, int], n_fields: int
) -> LogError | None:
    """The error of the first row with a wrong field count or a bad cell in a used column;
    ``None`` if there is none (the bad cells are all in ignored columns)."""
    with open(path, encoding="utf-8-sig", newline="") as f:
        for _ in range(header_line):
            f.readline()
        row = 0
        for lineno, line in enumerate(f, start=header_line + 1):
            stripped = line.strip()
            if not stripped or stripped.startswith("#"):
                continue
            row += 1
            fields = next(csv.reader([line]))
            if len(fields) != n_fields:
                hint = (
                    " (a decimal comma? use '.' as the decimal separator)"
                    if len(fields) > n_fields
                    else ""
                )
                return _error(
                    f"data row {row} (line {lineno}) has {len(fields)} fields, the header has "
                    f"{n_fields}{hint}; fix or delete that row",
                    path,
                    row=row,
                    value=stripped,
                )
            for name, j in cols.items():
                cell = fields[j].strip()
                try:
                    float(cell)
                except ValueError:
                    what = "is empty" if cell == "" else f"is {cell!r}, not a number"
                    return _error(
                        f"column {name!r}, data row {row} (line {lineno}) {what}; every cell of "
                        f"{name!r} must be a number in {_UNITS[name]} (fill the cell or delete "
                        "the row; missing samples are not guessed)",
                        path,
                        column=name,
                        row=row,
                        value=cell,
                    )
    return None


def _data_line_numbers(path: Path, header_line: int, rows: Sequence[int]) -> dict[int, int]:
    """File line numbers of some 0-based data rows (for messages)."""
    wanted = set(rows)
    out: dict[int, int] = {}
    with open(path, encoding="utf-8-sig", newline="") as f:
        for _ in range(header_line):
            f.readline()
        row = -1
        for lineno, line in enumerate(f, start=header_line + 1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            row += 1
            if row in wanted:
                out[row] = lineno
                if len(out) == len(wanted):
                    break
    return out


def _odd_at_most(n: int) -> int:
    return n if n % 2 == 1 else n - 1


def read_log(
    path: str | Path,
    *,
    velocity: Literal["auto", "log", "savgol"] = "auto",
    angles: Literal["rad", "deg"] = "rad",
    max_gap_s: float = 0.2,
    nonfinite: Literal["error", "split"] = "error",
    savgol_window_s: float = 0.051,
    savgol_polyorder: int = 3,
    cut_unreliable_rates: bool = True,
    outliers: Literal["drop", "keep"] = "drop",
    strict: bool = False,
) -> RobotLog:
    """Read and check a log (format and handling: see the module docstring).

    Args:
        path: The CSV file (only read).
        velocity: ``"auto"``: the rate columns if present, else a Savitzky–Golay derivative
            of q; ``"log"``: require the rate columns; ``"savgol"``: always estimate.
        angles: Unit of the angle (and rate) columns: ``"deg"`` converts degrees to radians.
        max_gap_s: Gaps longer than this [s] split the log into segments (use the estimator's
            window Δt).
        nonfinite: ``"error"``: NaN/inf cells raise; ``"split"``: their rows are removed and the
            log is split there (no window spans them).
        savgol_window_s: Length of the Savitzky–Golay window [s] (rounded to an odd number of
            samples, at least ``savgol_polyorder + 2``).
        savgol_polyorder: Polynomial order of the Savitzky–Golay filter.
        cut_unreliable_rates: Cut out (splitting the log) the samples where the estimated q̇
            fails a consistency check against a filter of half the window (fast transients,
            segment edges); see the module docstring.
        outliers: ``"drop"``: rows with an outlier (a spike in an angle, rate or torque,
            see the module docstring) are dropped with a warning and the log split there;
            ``"keep"``: no outlier test.
        strict: Raise :class:`LogError` for any warning.

    Returns:
        The log, in SI units and the paper's conventions.

    Raises:
        LogError: an unreadable file or a bad log (see the module docstring).
    """
    path = Path(path)
    _check_options(velocity, angles, max_gap_s, nonfinite)
    if outliers not in ("drop", "keep"):
        raise ValueError(f"outliers = {outliers!r} must be 'drop' or 'keep'")
    rep = _Report()
    table = _read_table(path, velocity, rep)
    keep, nonfinite_rows = _drop_nonfinite(table, nonfinite, rep)
    _drop_repeated_rows(table, keep, rep)
    removed = nonfinite_rows
    if outliers == "drop":
        removed = removed | _drop_outliers(table, keep, rep)
    forced_breaks = _forced_breaks(keep, removed)
    if int(keep.sum()) < MIN_ROWS:
        raise _error(f"has fewer than {MIN_ROWS} usable rows", path)
    raw = _signals(table, keep, angles, rep)
    _check_torque_magnitude(raw, path)
    h, raw_segments, inside = _split_at_gaps(raw, max_gap_s, forced_breaks, path, rep)
    rates_from_log = table.has_rates and velocity != "savgol"
    min_rows = MIN_ROWS if rates_from_log else savgol_polyorder + 2
    segs, h, resampled = _uniform_segments(raw, h, raw_segments, inside, min_rows, path, rep)
    dq_final = _joint_rates(
        segs,
        h,
        rates_from_log,
        table.has_rates,
        savgol_window_s,
        savgol_polyorder,
        cut_unreliable_rates,
        min_rows,
        path,
        rep,
    )
    log = _robot_log(table, segs, dq_final, h, rates_from_log, resampled, rep)
    if strict and rep.warns:
        raise _error(rep.warns[0] + " (strict=True: read without strict to go on)", path)
    for w in rep.warns:
        warnings.warn(f"{path}: {w}", LogWarning, stacklevel=2)
    return log


def _robot_log(
    table: _Table,
    segs: _Segments,
    dq: list[np.ndarray],
    h: float,
    rates_from_log: bool,
    resampled: bool,
    rep: _Report,
) -> RobotLog:
    """The segments joined into one read-only log (the unit warnings added to ``rep``)."""
    t_all, q_all, tau_all = (np.concatenate(x) for x in (segs.t, segs.q, segs.tau))
    dq_all = np.concatenate(dq)
    starts = np.cumsum([0] + [s.size for s in segs.t])
    segments = tuple((int(starts[i]), int(starts[i + 1])) for i in range(len(segs.t)))
    _unit_warnings(q_all, dq_all, rates_from_log, rep)
    for arr in (t_all, q_all, dq_all, tau_all):
        arr.setflags(write=False)
    return RobotLog(
        path=table.path,
        t=t_all,
        q=q_all,
        dq=dq_all,
        tau=tau_all,
        dt=h,
        segments=segments,
        velocity_source="log" if rates_from_log else "savgol",
        resampled=resampled,
        rows_read=table.rows_read,
        notes=tuple(rep.notes),
        warnings=tuple(rep.warns),
    )


@dataclass
class _Report:
    """What reading a log did (notes) and what looks wrong (warnings)."""

    notes: list[str] = field(default_factory=list)
    warns: list[str] = field(default_factory=list)


@dataclass
class _Table:
    """The used columns of a log as read, before any row is dropped.

    Attributes:
        path: The file.
        data: The used columns, shape (rows_read, len(wanted)).
        wanted: The used columns' names, in ``data``'s column order.
        header_line: 1-based file line of the header.
        has_rates: Whether the log has both rate columns.
    """

    path: Path
    data: np.ndarray
    wanted: list[str]
    header_line: int
    has_rates: bool

    @property
    def rows_read(self) -> int:
        return int(self.data.shape[0])

    def col(self, name: str) -> int:
        return self.wanted.index(name)

    def lines(self, rows: Sequence[int]) -> dict[int, int]:
        return _data_line_numbers(self.path, self.header_line, rows)


@dataclass
class _Signals:
    """Kept rows in SI units (rates ``None`` if the log has none)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray | None
    tau: np.ndarray


@dataclass
class _Segments:
    """Uniformly sampled segments, one array per segment in each list."""

    t: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    dq: list[np.ndarray | None] = field(default_factory=list)
    tau: list[np.ndarray] = field(default_factory=list)


def _check_options(velocity: str, angles: str, max_gap_s: float, nonfinite: str) -> None:
    if velocity not in ("auto", "log", "savgol"):
        raise ValueError(f"velocity = {velocity!r} must be 'auto', 'log' or 'savgol'")
    if angles not in ("rad", "deg"):
        raise ValueError(f"angles = {angles!r} must be 'rad' or 'deg'")
    if not (max_gap_s > 0 and math.isfinite(max_gap_s)):
        raise ValueError(f"max_gap_s = {max_gap_s!r} s must be > 0")
    if nonfinite not in ("error", "split"):
        raise ValueError(f"nonfinite = {nonfinite!r} must be 'error' or 'split'")


def _read_table(path: Path, velocity: str, rep: _Report) -> _Table:
    """The header checked and the used columns read as numbers."""
    problem = input_file_problem(path)
    if problem is not None:
        raise _error(f"{problem}; give the path of a CSV log (see docs/hardware.md)", path)
    _check_text_file(path)
    try:
        f = open(path, encoding="utf-8-sig", newline="")
    except OSError as exc:
        raise _error(f"cannot be opened ({exc.strerror or exc})", path) from exc
    with f:
        header_line, header = _read_header(f, path)
        _check_header(header, path)
        has_rates = all(c in header for c in OPTIONAL_COLUMNS)
        if velocity == "log" and not has_rates:
            raise _error(
                "has no rate columns but velocity='log' was asked for; add "
                f"{', '.join(OPTIONAL_COLUMNS)} [rad/s] or let q̇ be estimated (velocity='auto')",
                path,
                column=OPTIONAL_COLUMNS[0],
            )
        wanted = list(REQUIRED_COLUMNS) + (list(OPTIONAL_COLUMNS) if has_rates else [])
        _report_unknown_columns(header, rep)
        data = _read_data(f, path, header, header_line, wanted, rep)
    if data.shape[0] < MIN_ROWS:
        raise _error(
            f"has {data.shape[0]} data row(s); a log needs at least {MIN_ROWS} (and, to "
            "identify anything, many windows Δt of motion)",
            path,
            row=int(data.shape[0]),
        )
    return _Table(path, data, wanted, header_line, has_rates)


def _check_text_file(path: Path) -> None:
    """Refuse a binary file (NUL bytes in its first 64 kB) before parsing it as CSV."""
    try:
        with open(path, "rb") as f:
            head = f.read(BINARY_SNIFF_BYTES)
    except OSError as exc:
        raise _error(f"cannot be read ({exc.strerror or exc})", path) from exc
    if b"\x00" in head:
        raise _error(
            "is a binary file (it holds NUL bytes), not a CSV log; export the log as UTF-8 CSV "
            f"text with the header {','.join(COLUMNS)}",
            path,
        )


def _read_header(f: Any, path: Path) -> tuple[int, list[str]]:
    """The header's 1-based line number and its column names (comments and blanks skipped)."""
    header_line = 0
    try:
        while True:
            line = f.readline()
            if not line:
                break
            header_line += 1
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            return header_line, _parse_header(line, path)
    except UnicodeDecodeError as exc:
        raise _error(f"is not UTF-8 text ({exc}); save the log as a UTF-8 CSV file", path) from exc
    raise _error(f"is empty: no header line; the first line must be {','.join(COLUMNS)}", path)


def _report_unknown_columns(header: list[str], rep: _Report) -> None:
    unknown = [h for h in header if h not in COLUMNS]
    for col in unknown:
        near = _suggest(col, COLUMNS)
        if near is not None and near not in header:
            rep.warns.append(
                f"column {col!r} is not a log column and is ignored; did you mean {near!r}?"
                + _unit_hint(col)
            )
    if unknown:
        rep.notes.append(f"ignored columns: {', '.join(repr(c) for c in unknown)}")


def _read_data(
    f: Any, path: Path, header: list[str], header_line: int, wanted: list[str], rep: _Report
) -> np.ndarray:
    """The used columns of every data row.

    All columns are read at once (numpy checks that every row has the header's field count);
    if some cell does not parse, it is found: an error if it is in a used column, otherwise
    (text in an ignored column) only the used columns are read.
    """
    cols = {name: header.index(name) for name in wanted}
    usecols = [cols[c] for c in wanted]
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "loadtxt: input contained no data")
            data = np.loadtxt(f, delimiter=",", comments="#", ndmin=2, quotechar='"')
        if data.shape[0] and data.shape[1] != len(header):
            raise _error(
                f"the data rows have {data.shape[1]} fields, the header has {len(header)}",
                path,
            )
        return data[:, usecols] if data.size else np.zeros((0, len(usecols)))
    except UnicodeDecodeError as exc:
        raise _error(f"is not UTF-8 text ({exc})", path) from exc
    except (ValueError, IndexError):
        problem = _locate_bad_cell(path, header_line, cols, len(header))
        if problem is not None:
            raise problem from None
        rep.notes.append("text cells in ignored columns were skipped")
        f.seek(0)
        for _ in range(header_line):
            f.readline()
        return np.loadtxt(f, delimiter=",", comments="#", ndmin=2, usecols=usecols, quotechar='"')


def _drop_nonfinite(table: _Table, nonfinite: str, rep: _Report) -> tuple[np.ndarray, np.ndarray]:
    """The rows to keep, and the rows with a NaN/inf cell (an error unless ``"split"``)."""
    data = table.data
    bad = ~np.isfinite(data)
    keep = np.ones(table.rows_read, dtype=bool)
    bad_rows = bad.any(axis=1)
    if not bad_rows.any():
        return keep, bad_rows
    rows_bad = np.flatnonzero(bad_rows)
    r0 = int(rows_bad[0])
    c0 = table.wanted[int(np.flatnonzero(bad[r0])[0])]
    where = f"column {c0!r}, data row {r0 + 1} (line {table.lines([r0]).get(r0, '?')})"
    more = f" ({int(bad.sum())} non-finite cells in {rows_bad.size} rows)"
    value = float(data[r0, table.col(c0)])
    if nonfinite == "error":
        raise _error(
            f"{where} is {value!r}{more}; missing samples are not guessed: remove or fill "
            "those rows, or read with nonfinite='split' (--nonfinite split) to cut the log "
            "there",
            table.path,
            column=c0,
            row=r0 + 1,
            value=float(value),
        )
    keep[rows_bad] = False
    rep.warns.append(
        f"{where} is {value!r}{more}: those rows were removed and the log is split there "
        "(no window spans them)"
    )
    return keep, bad_rows


def _drop_repeated_rows(table: _Table, keep: np.ndarray, rep: _Report) -> None:
    """Refuse time going backwards or a repeated stamp with other values; drop exact copies
    (``keep`` is updated)."""
    data, path = table.data, table.path
    t = data[:, table.col("t_s")]
    order_rows = np.flatnonzero(keep)
    dts = np.diff(t[keep])
    if np.any(dts < 0):
        k = int(np.flatnonzero(dts < 0)[0])
        r_a, r_b = int(order_rows[k]), int(order_rows[k + 1])
        lines = table.lines([r_a, r_b])
        raise _error(
            f"column 't_s' goes backwards at data row {r_b + 1} (line {lines.get(r_b, '?')}): "
            f"t = {float(t[r_a])!r} s, then {float(t[r_b])!r} s; time must be strictly "
            "increasing: sort the rows by time, or fix the logger's clock (a wrap-around or "
            "a restart?)",
            path,
            column="t_s",
            row=r_b + 1,
            value=float(t[r_b]),
        )
    dup = np.flatnonzero(dts == 0)
    if not dup.size:
        return
    a_rows, b_rows = order_rows[dup], order_rows[dup + 1]
    same = np.all(data[a_rows] == data[b_rows], axis=1)
    if not np.all(same):
        k = int(np.flatnonzero(~same)[0])
        r_a, r_b = int(a_rows[k]), int(b_rows[k])
        lines = table.lines([r_a, r_b])
        raise _error(
            f"column 't_s': data rows {r_a + 1} and {r_b + 1} (lines {lines.get(r_a, '?')}"
            f", {lines.get(r_b, '?')}) have the same time stamp t = {float(t[r_a])!r} s but "
            "different values; a time stamp must be unique: remove the wrong row, or fix "
            "the time resolution of the logger",
            path,
            column="t_s",
            row=r_b + 1,
            value=float(t[r_b]),
        )
    keep[b_rows] = False
    rep.notes.append(
        f"{dup.size} row(s) repeated exactly (same time stamp and values, first at data row "
        f"{int(b_rows[0]) + 1}) were dropped"
    )


def _forced_breaks(keep: np.ndarray, nonfinite_rows: np.ndarray) -> set[int]:
    """Breaks (indices into the kept rows' Δt) where a removed non-finite row splits the log
    even without a time gap."""
    forced: set[int] = set()
    if keep.all():
        return forced
    removed_nonfinite = nonfinite_rows & ~keep
    if removed_nonfinite.any():
        rows_kept = np.flatnonzero(keep)
        for jump in np.flatnonzero(np.diff(rows_kept) > 1).tolist():
            if removed_nonfinite[rows_kept[jump] + 1 : rows_kept[jump + 1]].any():
                forced.add(jump)
    return forced


def _drop_outliers(table: _Table, keep: np.ndarray, rep: _Report) -> np.ndarray:
    """Rows whose angle, rate or torque is an outlier (see :func:`_outliers`): removed from
    ``keep`` and returned as a mask over all rows; refused when there are too many."""
    rows = np.flatnonzero(keep)
    removed = np.zeros(keep.size, dtype=bool)
    if rows.size < 3 * OUTLIER_WINDOW:
        return removed
    cols = [c for c in table.wanted if c != "t_s"]
    bad = np.zeros(rows.size, dtype=bool)
    example = ""
    for c in cols:
        x = table.data[rows, table.col(c)]
        flags, med = _outliers(x)
        if flags.any() and not example:
            k = int(np.flatnonzero(flags)[0])
            example = (
                f"e.g. column {c!r} = {x[k]:.6g} {_UNITS[c]} at data row {rows[k] + 1} where "
                f"its neighbours' median is {med[k]:.6g} {_UNITS[c]}"
            )
        bad |= flags
    n_bad = int(bad.sum())
    if n_bad == 0:
        return removed
    bad_rows = rows[bad]
    lines = table.lines(bad_rows[:5].tolist())
    listed = ", ".join(f"{r + 1} (line {lines.get(int(r), '?')})" for r in bad_rows[:5])
    more = f" and {n_bad - 5} more" if n_bad > 5 else ""
    what = (
        f"{n_bad} outlier row(s), further than {OUTLIER_SIGMAS:g} robust σ and "
        f"{OUTLIER_SPREAD:g} × the signal's spread from the running median of "
        f"{OUTLIER_WINDOW} samples: data rows {listed}{more}; {example}"
    )
    if n_bad > max(3, MAX_OUTLIER_FRACTION * rows.size):
        raise _error(
            f"has {what}: {100 * n_bad / rows.size:.3g} % of the rows, too many to drop; fix "
            "the logger (a glitching sensor? a unit change mid-log?), or read with "
            "outliers='keep' to use the rows as they are",
            table.path,
            row=int(bad_rows[0]) + 1,
        )
    keep[bad_rows] = False
    removed[bad_rows] = True
    rep.warns.append(
        f"{what}: those rows were dropped and the log is split there (read with "
        "outliers='keep' to keep them)"
    )
    return removed


def _outliers(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples further from the running median (OUTLIER_WINDOW samples) than OUTLIER_SIGMAS
    robust σ of the residuals, OUTLIER_SPREAD × the 10–90 % spread of ``x`` (robust to 10 %
    of outliers) and OUTLIER_REL × its median magnitude; and the running median. The first
    and last half windows, where the median is one-sided (a start-up transient), are not
    tested."""
    from numpy.lib.stride_tricks import sliding_window_view

    half = OUTLIER_WINDOW // 2
    med = np.median(sliding_window_view(np.pad(x, half, mode="edge"), OUTLIER_WINDOW), axis=1)
    r = x - med
    sigma = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    lo, hi = np.percentile(x, [10.0, 90.0])
    limit = max(
        OUTLIER_SIGMAS * sigma,
        OUTLIER_SPREAD * float(hi - lo),
        OUTLIER_REL * abs(float(np.median(x))),
        1e-300,
    )
    flags = np.abs(r) > limit
    flags[:half] = flags[x.size - half :] = False  # one-sided medians: start-up transients
    return flags, med


def _check_torque_magnitude(raw: _Signals, path: Path) -> None:
    """Refuse torques no excavator joint produces (|τ| > MAX_TORQUE_NM): a unit or scale error."""
    for j in (0, 1):
        k = int(np.argmax(np.abs(raw.tau[:, j])))
        peak = float(np.abs(raw.tau[k, j]))
        if peak > MAX_TORQUE_NM:
            raise _error(
                f"column 'tau{j + 1}_Nm' reaches |τ{j + 1}| = {peak:.4g} N·m (at t = "
                f"{float(raw.t[k]):g} s), more than any excavator joint produces "
                f"({MAX_TORQUE_NM:g} N·m); the torques must be in N·m: is the column scaled "
                "(mN·m: divide by 1000) or corrupt?",
                path,
                column=f"tau{j + 1}_Nm",
                value=peak,
            )


def check_torque_scale(
    log: RobotLog,
    effort_limit: Sequence[float],
    gravity_torque: np.ndarray | None = None,
) -> None:
    """Refuse a log whose torques are not in N·m for this robot.

    Args:
        log: The log.
        effort_limit: The URDF's joint effort limits [N·m], shape (2,) (a limit that is not
            finite and > 0 is not checked).
        gravity_torque: Optional: the model's gravity torque at the logged angles [N·m],
            shape (n, 2); the log's typical |τ| is compared with its typical |G(q)|.

    Raises:
        LogError: a joint's 99th-percentile |τ| above EFFORT_FACTOR × its effort limit, or
            the typical |τ| more than TORQUE_SCALE_FACTOR times off the typical |G(q)|, with
            the factor and the unit it suggests.
    """
    limits = np.asarray(effort_limit, dtype=float).reshape(2)
    for j in (0, 1):
        typical = float(np.percentile(np.abs(log.tau[:, j]), 99.0))
        lim = float(limits[j])
        if math.isfinite(lim) and lim > 0 and typical > EFFORT_FACTOR * lim:
            raise _error(
                f"column 'tau{j + 1}_Nm': 99 % of |τ{j + 1}| reach {typical:.4g} N·m, "
                f"{typical / lim:.3g} × the URDF's effort limit {lim:g} N·m"
                f"{_milli_hint(typical, lim)}; the torques must be in N·m (or is it the wrong "
                "URDF?)",
                log.path,
                column=f"tau{j + 1}_Nm",
                value=typical,
            )
    if gravity_torque is None:
        return
    G = np.asarray(gravity_torque, dtype=float).reshape(-1, 2)
    tau_typ = float(np.median(np.abs(log.tau[:, 0])))
    g_typ = float(np.median(np.abs(G[:, 0])))
    if g_typ > 0 and tau_typ > 0:
        ratio = tau_typ / g_typ
        if not 1 / TORQUE_SCALE_FACTOR <= ratio <= TORQUE_SCALE_FACTOR:
            raise _error(
                f"column 'tau1_Nm': the typical |τ1| {tau_typ:.4g} N·m is {ratio:.3g} × the "
                f"URDF's gravity torque at the logged angles ({g_typ:.4g} N·m)"
                f"{_scale_hint(ratio)}; the torques must be in N·m (or is it the wrong URDF, "
                "gravity or q_offset?)",
                log.path,
                column="tau1_Nm",
                value=tau_typ,
            )


TORQUE_SCALE_FACTOR = 30.0
"""Largest accepted factor between a log's typical |τ1| and the model's typical |G1(q)|
(a robot that holds its arm up applies about its gravity torque)."""


def _milli_hint(typical: float, limit: float) -> str:
    if typical / 1000.0 <= limit:
        return f" (in mN·m? ÷ 1000 gives {typical / 1000:.4g} N·m, within the limit)"
    return " (scaled, or corrupt?)"


def _scale_hint(ratio: float) -> str:
    for factor, unit in ((1000.0, "mN·m"), (1e-3, "kN·m"), (1e6, "µN·m")):
        if 0.3 * factor <= ratio <= 3 * factor:
            return f" (in {unit}? × {1 / factor:g} gives N·m)"
    return ""


def _signals(table: _Table, keep: np.ndarray, angles: str, rep: _Report) -> _Signals:
    """The kept rows' t, q, q̇ (if logged) and τ, angles in radians."""
    data = table.data[keep]
    c = table.col
    q = data[:, [c("q1_rad"), c("q2_rad")]]
    dq = data[:, [c("dq1_rad_s"), c("dq2_rad_s")]] if table.has_rates else None
    if angles == "deg":
        q = q * DEG
        if dq is not None:
            dq = dq * DEG
        rep.notes.append("angles and rates converted from degrees to radians (× π/180)")
    return _Signals(data[:, c("t_s")], q, dq, data[:, [c("tau1_Nm"), c("tau2_Nm")]])


def _split_at_gaps(
    raw: _Signals, max_gap_s: float, forced_breaks: set[int], path: Path, rep: _Report
) -> tuple[float, list[tuple[int, int]], np.ndarray]:
    """The median period h, the [start, stop) row ranges between gaps, and which Δt lie
    inside a segment."""
    t = raw.t
    dts = np.diff(t)
    h = float(np.median(dts))
    if h > max_gap_s:
        raise _error(
            f"column 't_s': the median sampling period is {h:g} s, longer than the largest "
            f"allowed gap {max_gap_s:g} s (the window Δt): is t_s in milliseconds (divide by "
            "1000)? The integral windows need many samples each",
            path,
            column="t_s",
            value=h,
        )
    if h > MAX_PERIOD_S:
        rep.warns.append(
            f"column 't_s': the median sampling period is {h:g} s ({1 / h:.3g} Hz), slow for "
            "integral windows of 0.2 s; if t_s is in milliseconds, divide it by 1000"
        )
    breaks = sorted(set(np.flatnonzero(dts > max_gap_s).tolist()) | forced_breaks)
    bounds = [0, *[b + 1 for b in breaks], t.size]
    gaps = [b for b in breaks if b not in forced_breaks]
    if gaps:
        rep.notes.append(
            f"{len(gaps)} gap(s) longer than {max_gap_s:g} s (largest {float(dts[gaps].max()):g}"
            f" s, first at t = {t[gaps[0]]:g} s): the log is split into segments there"
        )
    inside = np.ones(dts.size, dtype=bool)
    inside[breaks] = False
    long_inside = inside & (dts > INTERPOLATION_WARN_PERIODS * h)
    if long_inside.any():
        rep.warns.append(
            f"{int(long_inside.sum())} gap(s) of more than {INTERPOLATION_WARN_PERIODS} periods "
            f"(largest {float(dts[long_inside].max()):g} s, first at t = "
            f"{t[np.flatnonzero(long_inside)[0]]:g} s) are bridged by linear interpolation; read "
            f"with a smaller max_gap_s to split there instead"
        )
    return h, [(bounds[i], bounds[i + 1]) for i in range(len(bounds) - 1)], inside


def _uniform_segments(
    raw: _Signals,
    h: float,
    raw_segments: list[tuple[int, int]],
    inside: np.ndarray,
    min_rows: int,
    path: Path,
    rep: _Report,
) -> tuple[_Segments, float, bool]:
    """The segments on a uniform grid (resampled if the period jitters), those shorter than
    ``min_rows`` dropped; returns them, the period and whether they were resampled."""
    dts = np.diff(raw.t)
    jitter = float(np.max(np.abs(dts[inside] - h)) / h) if inside.any() else 0.0
    resampled = jitter > UNIFORM_RTOL
    if not resampled:  # the exact mean period of the longest segment
        _, a_l, b_l = max((b - a, a, b) for a, b in raw_segments)
        if b_l - a_l > 1:
            h = float((raw.t[b_l - 1] - raw.t[a_l]) / (b_l - a_l - 1))
    segs = _Segments()
    dropped: list[str] = []
    for a, b in raw_segments:
        ts, qs, taus = raw.t[a:b], raw.q[a:b], raw.tau[a:b]
        dqs = None if raw.dq is None else raw.dq[a:b]
        if resampled:
            ts, qs, dqs, taus = _resample(ts, qs, dqs, taus, h)
        if ts.size < min_rows:
            dropped.append(f"{ts.size} row(s) at t = {ts[0]:g} s")
            continue
        segs.t.append(ts)
        segs.q.append(qs)
        segs.dq.append(dqs)
        segs.tau.append(taus)
    if resampled:
        rep.notes.append(
            f"irregular sampling (period jitter up to {100 * jitter:.3g} % of the median "
            f"{h:g} s): resampled onto a uniform grid of {h:g} s, q"
            + (" and q̇" if raw.dq is not None else "")
            + " by linear interpolation, τ by averaging the zero-order hold exactly over each "
            "new period"
        )
    if dropped:
        rep.notes.append(
            f"{len(dropped)} segment(s) too short to use were dropped: {'; '.join(dropped)}"
        )
    if not segs.t:
        raise _error(
            "has no segment long enough to use (the gaps split it into pieces shorter than "
            f"{min_rows} samples); log longer stretches without gaps",
            path,
        )
    return segs, h, resampled


def _joint_rates(
    segs: _Segments,
    h: float,
    rates_from_log: bool,
    has_rates: bool,
    window_s: float,
    polyorder: int,
    cut_unreliable: bool,
    min_rows: int,
    path: Path,
    rep: _Report,
) -> list[np.ndarray]:
    """q̇ of each segment: the logged rates (checked against the derivative of q) or a
    Savitzky–Golay derivative (its unreliable stretches cut out of ``segs``)."""
    L_want = int(round(window_s / h))
    L_want = max(L_want + (1 - L_want % 2), polyorder + 2 + (polyorder + 1) % 2)
    longest = max(qs.shape[0] for qs in segs.q)
    if not rates_from_log and L_want > longest:
        raise _error(
            f"the Savitzky–Golay window for q̇, {window_s:g} s ({L_want} samples), is longer "
            f"than the log's longest stretch without gaps ({longest} samples, "
            f"{(longest - 1) * h:.4g} s): q̇ would be a polynomial fit over the whole log. Give "
            f"a window of at most {(longest - 1) * h / 4:.3g} s (--savgol-window), or log the "
            "joint rates (dq1_rad_s, dq2_rad_s)",
            path,
            value=window_s,
        )
    seg_dqe, window_len = _savgol_rates(segs.q, h, L_want, polyorder)
    if rates_from_log:
        dq_log = [d for d in segs.dq if d is not None]
        rep.notes.append("q̇ from the log's columns dq1_rad_s, dq2_rad_s")
        ok = [
            ~_unreliable(qs, d, h, L_want, polyorder) for qs, d in zip(segs.q, seg_dqe, strict=True)
        ]
        _check_rates(
            [d[m] for d, m in zip(dq_log, ok, strict=True)],
            [d[m] for d, m in zip(seg_dqe, ok, strict=True)],
            rep.warns,
        )
        return dq_log
    if cut_unreliable:
        segs.t, segs.q, segs.tau, seg_dqe, cut = _cut_unreliable(
            segs.t, segs.q, segs.tau, seg_dqe, h, L_want, polyorder, min_rows
        )
        if cut:
            rep.notes.append(
                f"{cut[0]} sample(s) in {cut[1]} stretch(es) (first at t = {cut[2]:g} s) cut "
                "out, the log split there: the Savitzky–Golay q̇ is unreliable there (it "
                f"disagrees with a {cut[3]}-sample filter by more than 10 σ: q̈ changes too "
                "fast for the window, e.g. a start-up transient, or the segment's edges)"
            )
        if not segs.t:
            raise _error(
                "has no stretch where q̇ can be estimated reliably from q; log the joint "
                "rates (dq1_rad_s, dq2_rad_s)",
                path,
            )
    why = "forced by velocity='savgol'" if has_rates else "the log has no rate columns"
    rep.notes.append(
        f"q̇ estimated from q ({why}) by a Savitzky–Golay filter: polynomial order "
        f"{polyorder}, {window_len} samples ({window_len * h * 1e3:.3g} ms), deriv=1"
    )
    return seg_dqe


def _savgol_rates(
    seg_q: list[np.ndarray], h: float, L_want: int, polyorder: int
) -> tuple[list[np.ndarray], int]:
    """Savitzky–Golay derivatives of each segment's q (window ``L_want``, shortened to the
    segment; central differences for very short segments) and the longest window used."""
    from scipy.signal import savgol_filter

    out: list[np.ndarray] = []
    window_len = 0
    for qs in seg_q:
        L = min(L_want, _odd_at_most(qs.shape[0]))
        if L <= polyorder:  # a very short segment: central differences
            out.append(np.gradient(qs, h, axis=0))
            continue
        window_len = max(window_len, L)
        out.append(savgol_filter(qs, L, polyorder, deriv=1, delta=h, axis=0))
    return out, window_len


def _unit_warnings(q: np.ndarray, dq: np.ndarray, rates_from_log: bool, rep: _Report) -> None:
    """Angles beyond 1.5 turns or rates beyond RATE_LIMIT_RAD_S: degrees?"""
    for j in (0, 1):
        qmax = float(np.max(np.abs(q[:, j])))
        if qmax > ANGLE_LIMIT_RAD:
            rep.warns.append(
                f"column 'q{j + 1}_rad' reaches |q{j + 1}| = {qmax:.4g}, more than 1.5 turns "
                f"({ANGLE_LIMIT_RAD:.4g} rad): is it in degrees? Multiply by π/180 = 0.0174533 "
                f"(→ {qmax * DEG:.4g} rad), or read with angles='deg' (--angles deg)"
            )
        rmax = float(np.max(np.abs(dq[:, j])))
        if rmax > RATE_LIMIT_RAD_S:
            src = f"column 'dq{j + 1}_rad_s'" if rates_from_log else f"the derivative of q{j + 1}"
            rep.warns.append(
                f"{src} reaches {rmax:.4g} rad/s (> {RATE_LIMIT_RAD_S:g} rad/s): degrees/s? "
                f"× π/180 gives {rmax * DEG:.4g} rad/s; or a time column in ms (× 1000)?"
            )


RATE_CHECK_SIGMAS = 10.0
"""A Savitzky–Golay q̇ is cut out where it differs from a half-length filter's by more than
this many robust standard deviations of that difference ..."""
RATE_CHECK_FLOOR = 1e-3
"""... and by more than this fraction of the segment's rms q̇ ..."""
RATE_CHECK_ABS = 1e-6
"""... and by more than this [rad/s] (rounding errors of a robot at rest)."""


def _unreliable(qs: np.ndarray, dqs: np.ndarray, h: float, L: int, polyorder: int) -> np.ndarray:
    """Samples where the Savitzky–Golay q̇ ``dqs`` (window L) disagrees with a filter of about
    half the window by more than RATE_CHECK_SIGMAS robust σ (and RATE_CHECK_FLOOR × rms q̇),
    widened by half a window; all False for segments shorter than L."""
    from scipy.signal import savgol_filter

    S = max(polyorder + 2 + (polyorder + 1) % 2, (L // 2) | 1)
    if S >= L or qs.shape[0] < L:
        return np.zeros(qs.shape[0], dtype=bool)
    d = np.abs(dqs - savgol_filter(qs, S, polyorder, deriv=1, delta=h, axis=0))
    med = np.median(d, axis=0)
    sigma = 1.4826 * np.median(np.abs(d - med), axis=0)
    rms = np.sqrt(np.mean(dqs * dqs, axis=0))
    limit = np.maximum(RATE_CHECK_SIGMAS * sigma, RATE_CHECK_FLOOR * rms)
    bad = np.any(d > np.maximum(limit, RATE_CHECK_ABS), axis=1)
    if bad.any():  # the filter's support around a bad sample is suspect too
        bad = np.convolve(bad.astype(float), np.ones(L // 2 * 2 + 1), mode="same") > 0
    return bad


def _cut_unreliable(
    seg_t: list[np.ndarray],
    seg_q: list[np.ndarray],
    seg_tau: list[np.ndarray],
    seg_dq: list[np.ndarray],
    h: float,
    L: int,
    polyorder: int,
    min_rows: int,
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list[np.ndarray], tuple[Any, ...]]:
    """Remove samples where the Savitzky–Golay q̇ of window L disagrees with one of about
    half the window (a consistency check that needs no noise model); returns the pieces and
    (samples cut, stretches, first time, short window) or ()."""
    S = max(polyorder + 2 + (polyorder + 1) % 2, (L // 2) | 1)
    if S >= L:
        return seg_t, seg_q, seg_tau, seg_dq, ()
    out: tuple[list[np.ndarray], ...] = ([], [], [], [])
    n_cut = n_runs = 0
    first = math.nan
    for ts, qs, taus, dqs in zip(seg_t, seg_q, seg_tau, seg_dq, strict=True):
        bad = _unreliable(qs, dqs, h, L, polyorder)
        if not bad.any():
            for lst, arr in zip(out, (ts, qs, taus, dqs), strict=True):
                lst.append(arr)
            continue
        n_cut += int(bad.sum())
        first = ts[np.flatnonzero(bad)[0]] if math.isnan(first) else first
        n_runs += int(np.sum(np.diff(np.concatenate([[0], bad.astype(int)])) == 1))
        step = np.diff(np.concatenate([[0], (~bad).astype(int), [0]]))
        for a, b in zip(np.flatnonzero(step == 1), np.flatnonzero(step == -1), strict=True):
            if b - a >= min_rows:
                for lst, arr in zip(out, (ts, qs, taus, dqs), strict=True):
                    lst.append(arr[a:b])
    if n_cut == 0:
        return seg_t, seg_q, seg_tau, seg_dq, ()
    return out[0], out[1], out[2], out[3], (n_cut, n_runs, float(first), S)


def _check_header(header: list[str], path: Path) -> None:
    seen: set[str] = set()
    for h in header:
        if h in seen:
            raise _error(
                f"the header names column {h!r} twice; rename or remove one", path, column=h
            )
        seen.add(h)
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        c = missing[0]
        near = _suggest(c, [h for h in header if h not in COLUMNS])
        hint = f"; did you mean {near!r}? Rename it to {c!r}" if near else ""
        raise _error(
            f"column {c!r} [{_UNITS[c]}] is missing (missing: {', '.join(missing)}; the header "
            f"has {', '.join(repr(h) for h in header)}){hint}{_unit_hint(near)}. A log needs "
            f"the columns {', '.join(REQUIRED_COLUMNS)} (and optionally "
            f"{', '.join(OPTIONAL_COLUMNS)})",
            path,
            column=c,
            row=0,
            value=near,
        )
    present = [c for c in OPTIONAL_COLUMNS if c in header]
    if len(present) == 1:
        other = next(c for c in OPTIONAL_COLUMNS if c not in header)
        near = _suggest(other, [h for h in header if h not in COLUMNS])
        hint = f" (did you mean {near!r}?)" if near else ""
        raise _error(
            f"column {present[0]!r} is there but {other!r} is missing{hint}; give both joint "
            "rates or neither (then q̇ is estimated from q)",
            path,
            column=other,
            row=0,
        )


def _resample(
    t: np.ndarray, q: np.ndarray, dq: np.ndarray | None, tau: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """One segment onto t0 + k h: q, q̇ linear; τ (zero-order hold) averaged exactly."""
    m = int(math.floor((t[-1] - t[0]) / h * (1 + 1e-12))) + 1
    s = t[0] + h * np.arange(m)
    qn = np.column_stack([np.interp(s, t, q[:, j]) for j in (0, 1)])
    dqn = None if dq is None else np.column_stack([np.interp(s, t, dq[:, j]) for j in (0, 1)])
    # C(t) = ∫ τ from t0: piecewise linear for a zero-order hold, extended past the last row
    # with the last row's torque (the convention: it applies after t_last).
    t_ext = np.append(t, t[-1] + h)
    dt = np.diff(t_ext)
    C = np.vstack([np.zeros((1, 2)), np.cumsum(tau * dt[:, None], axis=0)])
    s_ext = np.append(s, s[-1] + h)
    Cs = np.column_stack([np.interp(s_ext, t_ext, C[:, j]) for j in (0, 1)])
    taun = np.diff(Cs, axis=0) / h
    return s, qn, dqn, taun


def _check_rates(dq_log: list[np.ndarray], dq_est: list[np.ndarray], warns: list[str]) -> None:
    """Warn when the logged rates are not the derivative of the logged angles."""
    a = np.concatenate(dq_log)
    b = np.concatenate(dq_est)
    if a.shape[0] < 10:
        return
    for j in (0, 1):
        x, y = b[:, j], a[:, j]
        sx = float(np.sqrt(np.mean(x * x)))
        if sx < 1e-3:  # too little motion to compare
            continue
        ratio = float((x @ y) / (x @ x))
        sy = float(np.sqrt(np.mean(y * y)))
        corr = float(np.mean((x - x.mean()) * (y - y.mean())) / (x.std() * y.std() + 1e-300))
        if corr < 0.5 and ratio > -0.5:
            warns.append(
                f"column 'dq{j + 1}_rad_s' does not follow the derivative of q{j + 1}_rad "
                f"(correlation {corr:.2f}, rms {sy:.3g} vs {sx:.3g} rad/s): a wrong column? "
                "Read with velocity='savgol' (--velocity savgol) to estimate q̇ from q"
            )
        elif abs(ratio - 1.0) > RATE_RATIO_TOL:
            known = (
                ("degrees/s (× π/180)", 1 / DEG),
                ("rpm (× 2π/60)", 60 / (2 * math.pi)),
                ("a flipped sign (× −1)", -1.0),
            )
            likely = next(
                (f"; {name}?" for name, k in known if abs(ratio / k - 1.0) < RATE_RATIO_TOL), "."
            )
            warns.append(
                f"column 'dq{j + 1}_rad_s' is {ratio:.4g} × the derivative of q{j + 1}_rad"
                f"{likely} Fix its unit, or read with velocity='savgol' (--velocity savgol)"
            )
