"""Cleaning a log's rows: non-finite values, flags, time order, repeated rows, outliers.

Each step works on the table as read (:class:`~rassor_pin.io.log_table.LogTable`) and a
boolean mask of the rows kept; nothing is copied but the columns tested.

* a NaN or infinite cell: :class:`~rassor_pin.exceptions.LogError` naming it, or with
  ``nonfinite="split"`` its row removed and the log split there (a warning);
* a flag that is not 0 or 1: :class:`~rassor_pin.exceptions.LogError`;
* time going backwards, or a repeated time stamp with other values:
  :class:`~rassor_pin.exceptions.LogError`; rows repeated exactly: the copies dropped (a note);
* outliers, by the test of :func:`outliers`: dropped and the log split there (a warning),
  refused when there are more than :data:`MAX_OUTLIER_FRACTION` of the rows.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import LogError
from .log_format import TIME_COLUMN, ReadReport
from .log_table import LogTable

__all__ = [
    "MAX_OUTLIER_FRACTION",
    "OUTLIER_REL",
    "OUTLIER_SIGMAS",
    "OUTLIER_SPREAD",
    "OUTLIER_WINDOW",
    "check_flags",
    "drop_nonfinite",
    "drop_outliers",
    "drop_repeated_rows",
    "forced_breaks",
    "outliers",
]

OUTLIER_WINDOW = 7
"""Samples of the running median against which outliers are found (runs of up to 3)."""
OUTLIER_SIGMAS = 12.0
"""A sample is an outlier when it is further than this many robust σ (1.4826 MAD of the
residuals from the running median) from the running median ..."""
OUTLIER_SPREAD = 5.0
"""... and further than this multiple of the signal's spread (10th to 90th percentile). The
controller's own torque chatter behind a 12-bit encoder reaches 2.1 × the spread (30 s of the
paper's run; 1.4 × at 14 bits, 0.6 × with a rate sensor), which must not count ..."""
OUTLIER_REL = 1e-6
"""... and further than this fraction of the signal's median magnitude (rounding)."""
MAX_OUTLIER_FRACTION = 0.01
"""More outliers than this fraction of the rows is refused: the log is not spiky, it is wrong."""


def drop_nonfinite(
    table: LogTable, nonfinite: str, rep: ReadReport
) -> tuple[np.ndarray, np.ndarray]:
    """The rows to keep, and the rows with a NaN/inf cell (an error unless ``"split"``)."""
    bad_rows = table.nonfinite_rows()
    keep = ~bad_rows
    if not bad_rows.any():
        return keep, bad_rows
    rows_bad = np.flatnonzero(bad_rows)
    r0 = int(rows_bad[0])
    c0 = next(c for c in table.wanted if not np.isfinite(table.column(c)[r0]))
    where = f"column {c0!r}, data row {r0 + 1} (line {table.lines([r0]).get(r0, '?')})"
    n_cells = sum(int(np.count_nonzero(~np.isfinite(a[rows_bad]))) for a in table.arrays.values())
    more = f" ({n_cells} non-finite cells in {rows_bad.size} rows)"
    value = float(table.column(c0)[r0])
    if nonfinite == "error":
        raise LogError(
            f"{where} is {value!r}{more}; missing samples are not guessed: remove or fill "
            "those rows, or read with nonfinite='split' (--nonfinite split) to cut the log "
            "there",
            table.path,
            column=c0,
            row=r0 + 1,
            value=value,
        )
    rep.warns.append(
        f"{where} is {value!r}{more}: those rows were removed and the log is split there "
        "(no window spans them)"
    )
    return keep, bad_rows


def check_flags(table: LogTable, keep: np.ndarray) -> None:
    """Refuse a flag cell (of a kept row) that is not 0 or 1."""
    for name in table.layout.flags:
        x = table.column(name)
        bad = keep & (x != 0.0) & (x != 1.0)
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            raise LogError(
                f"column {name!r}, data row {r + 1} (line {table.lines([r]).get(r, '?')}) is "
                f"{float(x[r])!r}; a flag must be 0 or 1: write 1 while the payload link digs "
                "or dumps, 0 otherwise",
                table.path,
                column=name,
                row=r + 1,
                value=float(x[r]),
            )


def drop_repeated_rows(table: LogTable, keep: np.ndarray, rep: ReadReport) -> None:
    """Refuse time going backwards or a repeated stamp with other values; drop exact copies
    (``keep`` is updated)."""
    path = table.path
    t = table.column(TIME_COLUMN)
    order_rows = np.flatnonzero(keep)
    dts = np.diff(t[order_rows])
    if np.any(dts < 0):
        k = int(np.flatnonzero(dts < 0)[0])
        r_a, r_b = int(order_rows[k]), int(order_rows[k + 1])
        lines = table.lines([r_a, r_b])
        raise LogError(
            f"column 't_s' goes backwards at data row {r_b + 1} (line {lines.get(r_b, '?')}): "
            f"t = {float(t[r_a])!r} s, then {float(t[r_b])!r} s; time must be strictly "
            "increasing: sort the rows by time, or fix the logger's clock (a wrap-around or "
            "a restart?)",
            path,
            column=TIME_COLUMN,
            row=r_b + 1,
            value=float(t[r_b]),
        )
    dup = np.flatnonzero(dts == 0)
    if not dup.size:
        return
    a_rows, b_rows = order_rows[dup], order_rows[dup + 1]
    same = table.same_rows(a_rows, b_rows)
    if not np.all(same):
        k = int(np.flatnonzero(~same)[0])
        r_a, r_b = int(a_rows[k]), int(b_rows[k])
        lines = table.lines([r_a, r_b])
        raise LogError(
            f"column 't_s': data rows {r_a + 1} and {r_b + 1} (lines {lines.get(r_a, '?')}"
            f", {lines.get(r_b, '?')}) have the same time stamp t = {float(t[r_a])!r} s but "
            "different values; a time stamp must be unique: remove the wrong row, or fix "
            "the time resolution of the logger",
            path,
            column=TIME_COLUMN,
            row=r_b + 1,
            value=float(t[r_b]),
        )
    keep[b_rows] = False
    rep.notes.append(
        f"{dup.size} row(s) repeated exactly (same time stamp and values, first at data row "
        f"{int(b_rows[0]) + 1}) were dropped"
    )


def forced_breaks(keep: np.ndarray, removed: np.ndarray) -> set[int]:
    """Breaks (indices into the kept rows' Δt) where a removed row (non-finite or outlier)
    splits the log even without a time gap."""
    forced: set[int] = set()
    if keep.all():
        return forced
    removed = removed & ~keep
    if removed.any():
        rows_kept = np.flatnonzero(keep)
        for jump in np.flatnonzero(np.diff(rows_kept) > 1).tolist():
            if removed[rows_kept[jump] + 1 : rows_kept[jump + 1]].any():
                forced.add(jump)
    return forced


def drop_outliers(
    table: LogTable, keep: np.ndarray, rep: ReadReport, angles: str = "rad"
) -> np.ndarray:
    """Rows whose coordinate, rate or torque is an outlier (see :func:`outliers`): removed from
    ``keep`` and returned as a mask over all rows; refused when there are too many. The
    angle of a continuous joint is tested unwrapped (its turns are in ``angles``)."""
    rows = np.flatnonzero(keep)
    removed = np.zeros(keep.size, dtype=bool)
    if rows.size < 3 * OUTLIER_WINDOW:
        return removed
    cols = table.columns
    wrapped = {cols.q[j] for j in cols.continuous}
    turn = 360.0 if angles == "deg" else 2 * math.pi
    bad = np.zeros(rows.size, dtype=bool)
    example = ""
    for c in table.wanted:
        if c == TIME_COLUMN or c in table.layout.flags:
            continue
        x = table.column(c) if rows.size == keep.size else table.column(c)[rows]
        x = np.unwrap(x, period=turn) if c in wrapped else x  # wraps are no outliers
        flags, med = outliers(x)
        if flags.any() and not example:
            k = int(np.flatnonzero(flags)[0])
            unit = cols.unit(c)
            example = (
                f"e.g. column {c!r} = {x[k]:.6g} {unit} at data row {rows[k] + 1} where "
                f"its neighbours' median is {med[k]:.6g} {unit}"
            )
        bad |= flags
    n_bad = int(bad.sum())
    if n_bad == 0:
        return removed
    bad_rows = rows[bad]
    _refuse_or_warn(table, bad_rows, rows.size, example, rep)
    keep[bad_rows] = False
    removed[bad_rows] = True
    return removed


def _refuse_or_warn(
    table: LogTable, bad_rows: np.ndarray, n_rows: int, example: str, rep: ReadReport
) -> None:
    """Refuse more than MAX_OUTLIER_FRACTION of outlier rows; else warn, naming them."""
    n_bad = int(bad_rows.size)
    lines = table.lines(bad_rows[:5].tolist())
    listed = ", ".join(f"{r + 1} (line {lines.get(int(r), '?')})" for r in bad_rows[:5])
    more = f" and {n_bad - 5} more" if n_bad > 5 else ""
    what = (
        f"{n_bad} outlier row(s), further than {OUTLIER_SIGMAS:g} robust σ and "
        f"{OUTLIER_SPREAD:g} × the signal's spread from the running median of "
        f"{OUTLIER_WINDOW} samples: data rows {listed}{more}; {example}"
    )
    if n_bad > max(3, MAX_OUTLIER_FRACTION * n_rows):
        raise LogError(
            f"has {what}: {100 * n_bad / n_rows:.3g} % of the rows, too many to drop; fix "
            "the logger (a glitching sensor? a unit change mid-log?), or read with "
            "outliers='keep' to use the rows as they are",
            table.path,
            row=int(bad_rows[0]) + 1,
        )
    rep.warns.append(
        f"{what}: those rows were dropped and the log is split there (read with "
        "outliers='keep' to keep them)"
    )


def outliers(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples further from the running median (OUTLIER_WINDOW samples, the ends repeated)
    than OUTLIER_SIGMAS robust σ of the residuals, OUTLIER_SPREAD × the 10–90 % spread of
    ``x`` (robust to 10 % of outliers) and OUTLIER_REL × its median magnitude; and the
    running median. The first and last half windows, where the median is one-sided (a
    start-up transient), are not tested."""
    from scipy.ndimage import median_filter

    half = OUTLIER_WINDOW // 2
    med = median_filter(x, size=OUTLIER_WINDOW, mode="nearest")
    r = x - med
    tmp = r.copy()  # one scratch array for the medians and percentiles (no hidden copies)
    r_med = float(np.median(tmp, overwrite_input=True))
    np.subtract(r, r_med, out=tmp)
    sigma = 1.4826 * float(np.median(np.abs(tmp, out=tmp), overwrite_input=True))
    np.copyto(tmp, x)
    lo, hi = np.percentile(tmp, [10.0, 90.0], overwrite_input=True)
    np.copyto(tmp, x)
    x_med = float(np.median(tmp, overwrite_input=True))
    limit = max(
        OUTLIER_SIGMAS * sigma,
        OUTLIER_SPREAD * float(hi - lo),
        OUTLIER_REL * abs(x_med),
        1e-300,
    )
    flags = np.abs(r, out=tmp) > limit
    flags[:half] = flags[x.size - half :] = False  # one-sided medians: start-up transients
    return flags, med
