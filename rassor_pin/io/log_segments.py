"""A cleaned log as uniformly sampled segments: split at gaps, continuous angles unwrapped,
resampled where the period jitters.

* gaps longer than ``max_gap_s`` (and rows removed by cleaning) split the log into segments;
  shorter gaps of more than :data:`INTERPOLATION_WARN_PERIODS` periods are bridged by
  interpolation, with a warning;
* the angle of a ``continuous`` joint logged wrapped to (−π, π] is unwrapped within each
  segment (``np.unwrap``, a note), before anything is interpolated or differentiated;
* a segment whose period jitters by more than :data:`UNIFORM_RTOL` is resampled onto a grid
  of the median period: q and q̇ by linear interpolation, τ by averaging the zero-order hold
  exactly over each new period (∫τ dt conserved), the flags as a zero-order hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..exceptions import LogError
from .log_format import DEG, TIME_COLUMN, LogColumns, ReadReport
from .log_table import LogTable

UNIFORM_RTOL = 1e-6
"""Largest |Δt_k − h| / h of a log treated as uniformly sampled (no resampling)."""
MAX_PERIOD_S = 0.05
"""A median sampling period above this [s] is warned about (milliseconds in t_s?)."""
INTERPOLATION_WARN_PERIODS = 5
"""Gaps of more than this many periods (but within max_gap_s) are interpolated with a warning."""


@dataclass
class Segment:
    """Samples of the log in SI units: t (n,) [s], q, τ (and q̇) (n, N), the flag columns
    bool (n, F); rates and flags ``None`` if the log has none. The kept rows as one segment
    (:func:`take_signals`), then each uniformly sampled stretch."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    dq: np.ndarray | None = None
    flags: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def piece(self, a: int, b: int) -> Segment:
        """Samples [a, b) (views)."""
        dq, flags = (None if x is None else x[a:b] for x in (self.dq, self.flags))
        return Segment(self.t[a:b], self.q[a:b], self.tau[a:b], dq, flags)


def take_signals(table: LogTable, keep: np.ndarray, angles: str, rep: ReadReport) -> Segment:
    """The kept rows' t, q, q̇ (if logged), τ and flags; angles in radians. The table's
    arrays become the signals' (copied only when rows were dropped)."""
    cols = table.columns
    a = table.take(keep)
    flags = a["flags"].astype(bool) if "flags" in a else None
    if angles == "deg":
        _degrees_to_radians(a["q"], a.get("dq"), cols, rep)
    return Segment(a["t"], a["q"], a["tau"], a.get("dq"), flags)


def _degrees_to_radians(
    q: np.ndarray, dq: np.ndarray | None, cols: LogColumns, rep: ReadReport
) -> None:
    """Convert the angular joints' columns in place (a prismatic joint's are in m)."""
    ang = list(cols.angular)
    if not ang:
        rep.notes.append("angles='deg': the robot has no angular joint, nothing was converted")
        return
    q[:, ang] *= DEG
    if dq is not None:
        dq[:, ang] *= DEG
    lin = [cols.q[j] for j in range(cols.n_joints) if j not in ang]
    rep.notes.append(
        "angles and rates converted from degrees to radians (× π/180)"
        + (f"; the prismatic joints' columns ({', '.join(lin)}) are in m" if lin else "")
    )


def split_at_gaps(
    raw: Segment, max_gap_s: float, forced: set[int], path: Path, rep: ReadReport
) -> tuple[float, list[tuple[int, int]], np.ndarray]:
    """The median period h, the [start, stop) row ranges between gaps (and ``forced``
    breaks, indices into Δt), and which Δt lie inside a segment."""
    t = raw.t
    dts = np.diff(t)
    h = float(np.median(dts))
    if h > max_gap_s:
        msg = (
            f"column 't_s': the median sampling period is {h:g} s, longer than the largest "
            f"allowed gap {max_gap_s:g} s (the window Δt): is t_s in milliseconds (divide by "
            "1000)? The integral windows need many samples each"
        )
        raise LogError(msg, path, column=TIME_COLUMN, value=h)
    if h > MAX_PERIOD_S:
        rep.warns.append(
            f"column 't_s': the median sampling period is {h:g} s ({1 / h:.3g} Hz), slow for "
            "integral windows of 0.2 s; if t_s is in milliseconds, divide it by 1000"
        )
    forced_at = np.fromiter(forced, dtype=np.intp, count=len(forced))
    breaks = np.union1d(np.flatnonzero(dts > max_gap_s), forced_at)
    gap_at = np.setdiff1d(breaks, forced_at)
    bounds = [0, *(breaks + 1).tolist(), t.size]
    if gap_at.size:
        rep.notes.append(
            f"{gap_at.size} gap(s) longer than {max_gap_s:g} s (largest "
            f"{float(dts[gap_at].max()):g} s, first at t = {t[gap_at[0]]:g} s): the log is "
            "split into segments there"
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


def unwrap_continuous(
    raw: Segment, raw_segments: list[tuple[int, int]], cols: LogColumns, rep: ReadReport
) -> None:
    """Unwrap the angles of the continuous joints within each segment (in place; a note
    when an angle was wrapped)."""
    for j in cols.continuous:
        wraps = 0
        for a, b in raw_segments:
            x = raw.q[a:b, j]
            wraps += int(np.count_nonzero(np.abs(np.diff(x)) > math.pi))
            x[:] = np.unwrap(x)
        if wraps:
            rep.notes.append(
                f"column {cols.q[j]!r} (a continuous joint) jumps by more than π {wraps} "
                "time(s): the angle was logged wrapped, and is unwrapped within each segment "
                "(np.unwrap)"
            )


def uniform_segments(
    raw: Segment,
    h: float,
    raw_segments: list[tuple[int, int]],
    inside: np.ndarray,
    min_rows: int,
    path: Path,
    rep: ReadReport,
) -> tuple[list[Segment], float, bool]:
    """The segments on a uniform grid (resampled if the period jitters), those shorter than
    ``min_rows`` dropped; returns them, the period and whether they were resampled."""
    dts = np.diff(raw.t)
    jitter = float(np.max(np.abs(dts[inside] - h)) / h) if inside.any() else 0.0
    resampled = jitter > UNIFORM_RTOL
    if not resampled:  # the exact mean period of the longest segment
        _, a_l, b_l = max((b - a, a, b) for a, b in raw_segments)
        if b_l - a_l > 1:
            h = float((raw.t[b_l - 1] - raw.t[a_l]) / (b_l - a_l - 1))
    segs: list[Segment] = []
    dropped: list[str] = []
    for a, b in raw_segments:
        seg = raw.piece(a, b)
        if resampled:
            seg = resample(seg, h)
        if seg.n < min_rows:
            dropped.append(f"{seg.n} row(s) at t = {seg.t[0]:g} s")
            continue
        segs.append(seg)
    if resampled:
        rep.notes.append(
            f"irregular sampling (period jitter up to {100 * jitter:.3g} % of the median "
            f"{h:g} s): resampled onto a uniform grid of {h:g} s, q"
            + (" and q̇" if raw.dq is not None else "")
            + " by linear interpolation, τ by averaging the zero-order hold exactly over each "
            "new period" + (", the flags as a zero-order hold" if raw.flags is not None else "")
        )
    if dropped:
        rep.notes.append(
            f"{len(dropped)} segment(s) too short to use were dropped: {'; '.join(dropped)}"
        )
    if not segs:
        raise LogError(
            "has no segment long enough to use (the gaps split it into pieces shorter than "
            f"{min_rows} samples); log longer stretches without gaps",
            path,
        )
    return segs, h, resampled


def resample(seg: Segment, h: float) -> Segment:
    """One segment onto t0 + k h: q, q̇ linear; τ (zero-order hold) averaged exactly; flags
    held (each new sample takes the flag of the last row at or before it)."""
    t = seg.t
    m = int(math.floor((t[-1] - t[0]) / h * (1 + 1e-12))) + 1
    s = t[0] + h * np.arange(m)

    def interp(x: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(s, t, x[:, j]) for j in range(x.shape[1])])

    # C(t) = ∫ τ from t0: piecewise linear for a zero-order hold, extended past the last row
    # with the last row's torque (the convention: it applies after t_last).
    t_ext = np.append(t, t[-1] + h)
    C = np.cumsum(seg.tau * np.diff(t_ext)[:, None], axis=0)
    C = np.vstack([np.zeros((1, C.shape[1])), C])
    s_ext = np.append(s, s[-1] + h)
    Cs = np.column_stack([np.interp(s_ext, t_ext, C[:, j]) for j in range(C.shape[1])])
    held = None
    if seg.flags is not None:
        held = seg.flags[np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 1)]
    return replace(
        seg,
        t=s,
        q=interp(seg.q),
        tau=np.diff(Cs, axis=0) / h,
        dq=None if seg.dq is None else interp(seg.dq),
        flags=held,
    )
