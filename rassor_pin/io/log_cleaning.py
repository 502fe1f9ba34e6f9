"""Cleaning a log's rows, on the table as read and a mask of the rows kept (nothing copied
but the columns tested). Refused (:class:`~rassor_pin.exceptions.LogError`): a NaN or
infinite cell (unless ``nonfinite="split"``: its row removed and the log split there, a
warning), a flag other than 0 or 1, time going backwards, a repeated time stamp with other
values, outliers (:func:`outliers`) in more than :data:`MAX_OUTLIER_FRACTION` of the rows.
Rows repeated exactly are dropped (a note); fewer outliers are dropped, splitting the log
(a warning).
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import LogError
from .log_format import TIME_COLUMN, ReadReport
from .log_table import LogTable

OUTLIER_WINDOW = 7
"""Samples of the running median against which outliers are found (runs of up to 3)."""
OUTLIER_SIGMAS = 12.0
"""An outlier is further from the running median than this many robust σ (1.4826 MAD of the
residuals) ..."""
OUTLIER_SPREAD = 5.0
"""... and this multiple of the signal's 10–90 % spread (the controller's own torque chatter
behind a 12-bit encoder reaches 2.1 × in 30 s of the paper's run, 1.4 × at 14 bits) ..."""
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
    c0 = next(c for c in table.layout.wanted if not np.isfinite(table.column(c)[r0]))
    where = f"column {c0!r}, data row {r0 + 1} (line {table.lines([r0]).get(r0, '?')})"
    n_cells = sum(int(np.count_nonzero(~np.isfinite(a[rows_bad]))) for a in table.arrays.values())
    more = f" ({n_cells} non-finite cells in {rows_bad.size} rows)"
    value = float(table.column(c0)[r0])
    if nonfinite == "error":
        msg = (
            f"{where} is {value!r}{more}; missing samples are not guessed: remove or fill "
            "those rows, or read with nonfinite='split' (--nonfinite split) to cut the log "
            "there"
        )
        raise LogError(msg, table.path, column=c0, row=r0 + 1, value=value)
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
            msg = (
                f"column {name!r}, data row {r + 1} (line {table.lines([r]).get(r, '?')}) is "
                f"{float(x[r])!r}; a flag must be 0 or 1: write 1 while the payload link digs "
                "or dumps, 0 otherwise"
            )
            raise LogError(msg, table.path, column=name, row=r + 1, value=float(x[r]))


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
        msg = (
            f"column 't_s' goes backwards at data row {r_b + 1} (line {lines.get(r_b, '?')}): "
            f"t = {float(t[r_a])!r} s, then {float(t[r_b])!r} s; time must be strictly "
            "increasing: sort the rows by time, or fix the logger's clock (a wrap-around or "
            "a restart?)"
        )
        raise LogError(msg, path, column=TIME_COLUMN, row=r_b + 1, value=float(t[r_b]))
    dup = np.flatnonzero(dts == 0)
    if not dup.size:
        return
    a_rows, b_rows = order_rows[dup], order_rows[dup + 1]
    same = table.same_rows(a_rows, b_rows)
    if not np.all(same):
        k = int(np.flatnonzero(~same)[0])
        r_a, r_b = int(a_rows[k]), int(b_rows[k])
        lines = table.lines([r_a, r_b])
        msg = (
            f"column 't_s': data rows {r_a + 1} and {r_b + 1} (lines {lines.get(r_a, '?')}"
            f", {lines.get(r_b, '?')}) have the same time stamp t = {float(t[r_a])!r} s but "
            "different values; a time stamp must be unique: remove the wrong row, or fix "
            "the time resolution of the logger"
        )
        raise LogError(msg, path, column=TIME_COLUMN, row=r_b + 1, value=float(t[r_b]))
    keep[b_rows] = False
    rep.notes.append(
        f"{dup.size} row(s) repeated exactly (same time stamp and values, first at data row "
        f"{int(b_rows[0]) + 1}) were dropped"
    )


def forced_breaks(keep: np.ndarray, removed: np.ndarray) -> set[int]:
    """Breaks (indices into the kept rows' Δt) where a removed row (between two kept rows)
    splits the log."""
    rows = np.flatnonzero(keep)
    jumps = np.flatnonzero(np.diff(rows) > 1).tolist()
    return {j for j in jumps if removed[rows[j] + 1 : rows[j + 1]].any()}


def drop_outliers(
    table: LogTable, keep: np.ndarray, rep: ReadReport, angles: str = "rad"
) -> np.ndarray:
    """Rows with an outlier coordinate, rate or torque (:func:`outliers`; a continuous
    joint's angle unwrapped, its turns in ``angles``): removed from ``keep`` and returned."""
    rows = np.flatnonzero(keep)
    removed = np.zeros(keep.size, dtype=bool)
    if rows.size < 3 * OUTLIER_WINDOW:
        return removed
    cols = table.columns
    wrapped = {cols.q[j] for j in cols.continuous}
    turn = 360.0 if angles == "deg" else 2 * math.pi
    bad = np.zeros(rows.size, dtype=bool)
    example = ""
    for c in table.layout.wanted:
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
    if not bad.any():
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
        msg = (
            f"has {what}: {100 * n_bad / n_rows:.3g} % of the rows, too many to drop; fix "
            "the logger (a glitching sensor? a unit change mid-log?), or read with "
            "outliers='keep' to use the rows as they are"
        )
        raise LogError(msg, table.path, row=int(bad_rows[0]) + 1)
    rep.warns.append(
        f"{what}: those rows were dropped and the log is split there (read with "
        "outliers='keep' to keep them)"
    )


def outliers(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples further from the running median (OUTLIER_WINDOW samples, the ends repeated)
    than the OUTLIER_* limits, and the running median. The first and last half windows
    (one-sided medians: start-up transients) are not tested."""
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
    flags[:half] = flags[x.size - half :] = False
    return flags, med
