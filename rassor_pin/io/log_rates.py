"""Joint rates of a log: the logged ones (checked against the derivative of q), or a
Savitzky–Golay derivative of q with its unreliable stretches cut out.

The Savitzky–Golay derivative (``scipy.signal.savgol_filter``, ``deriv=1``) of window L is
checked against a filter of about half the window: where they differ by more than
:data:`RATE_CHECK_SIGMAS` robust σ of that difference (and :data:`RATE_CHECK_FLOOR` × the rms
q̇, and :data:`RATE_CHECK_ABS`), q̈ changes too fast for the window (a start-up transient, the
segment's edges); those samples, widened by half a window, are cut out and the log split
there (``cut_unreliable_rates=False`` keeps them). A window longer than the longest segment
is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..exceptions import LogError
from .log_format import LogColumns, ReadReport, span
from .log_segments import Segment
from .log_units import check_rates

__all__ = [
    "RATE_CHECK_ABS",
    "RATE_CHECK_FLOOR",
    "RATE_CHECK_SIGMAS",
    "RateOptions",
    "joint_rates",
    "savgol_window",
    "unreliable",
]

RATE_CHECK_SIGMAS = 10.0
"""A Savitzky–Golay q̇ is cut out where it differs from a half-length filter's by more than
this many robust standard deviations of that difference ..."""
RATE_CHECK_FLOOR = 1e-3
"""... and by more than this fraction of the segment's rms q̇ ..."""
RATE_CHECK_ABS = 1e-6
"""... and by more than this [rad/s or m/s] (rounding errors of a robot at rest)."""


@dataclass(frozen=True)
class RateOptions:
    """How the rates are found.

    Attributes:
        from_log: Use the logged rate columns (else a Savitzky–Golay derivative).
        logged: Whether the log has rate columns (for the note).
        window_s: Savitzky–Golay window [s].
        polyorder: Its polynomial order.
        cut_unreliable: Cut out the samples where the derivative fails its check.
        min_rows: Shortest segment kept after a cut.
    """

    from_log: bool
    logged: bool
    window_s: float
    polyorder: int
    cut_unreliable: bool
    min_rows: int


def savgol_window(window_s: float, h: float, polyorder: int) -> int:
    """The window in samples: odd, at least ``polyorder + 2`` (rounded up to odd)."""
    L = int(round(window_s / h))
    return max(L + (1 - L % 2), polyorder + 2 + (polyorder + 1) % 2)


def joint_rates(
    segs: list[Segment],
    h: float,
    opt: RateOptions,
    cols: LogColumns,
    path: Path,
    rep: ReadReport,
) -> list[Segment]:
    """The segments with q̇: the logged rates (checked against the derivative of q), or a
    Savitzky–Golay derivative (its unreliable stretches cut out, splitting segments)."""
    L_want = savgol_window(opt.window_s, h, opt.polyorder)
    longest = max(s.n for s in segs)
    if not opt.from_log and L_want > longest:
        raise LogError(
            f"the Savitzky–Golay window for q̇, {opt.window_s:g} s ({L_want} samples), is "
            f"longer than the log's longest stretch without gaps ({longest} samples, "
            f"{(longest - 1) * h:.4g} s): q̇ would be a polynomial fit over the whole log. Give "
            f"a window of at most {(longest - 1) * h / 4:.3g} s (--savgol-window), or log the "
            f"joint rates ({span(cols.dq)})",
            path,
            value=opt.window_s,
        )
    estimated, window_len = _savgol_rates(segs, h, L_want, opt.polyorder)
    if opt.from_log:
        rep.notes.append(f"q̇ from the log's columns {span(cols.dq)}")
        ok = [
            ~unreliable(s.q, d, h, L_want, opt.polyorder)
            for s, d in zip(segs, estimated, strict=True)
        ]
        logged = [s.dq for s in segs if s.dq is not None]
        check_rates(_masked(logged, ok), _masked(estimated, ok), cols, rep.warns)
        return segs
    out = [replace(s, dq=d) for s, d in zip(segs, estimated, strict=True)]
    if opt.cut_unreliable:
        out = _cut_unreliable(out, h, L_want, opt.polyorder, opt.min_rows, rep)
        if not out:
            raise LogError(
                "has no stretch where q̇ can be estimated reliably from q; log the joint "
                f"rates ({span(cols.dq)})",
                path,
            )
    why = "forced by velocity='savgol'" if opt.logged else "the log has no rate columns"
    rep.notes.append(
        f"q̇ estimated from q ({why}) by a Savitzky–Golay filter: polynomial order "
        f"{opt.polyorder}, {window_len} samples ({window_len * h * 1e3:.3g} ms), deriv=1"
    )
    return out


def _masked(parts: list[np.ndarray], masks: list[np.ndarray]) -> np.ndarray:
    """The rows of the parts where their masks hold, as one array (no copy for one part
    with every row)."""
    if len(parts) == 1 and masks[0].all():
        return parts[0]
    return np.concatenate([p[m] for p, m in zip(parts, masks, strict=True)])


def _odd_at_most(n: int) -> int:
    return n if n % 2 == 1 else n - 1


def _savgol_rates(
    segs: list[Segment], h: float, L_want: int, polyorder: int
) -> tuple[list[np.ndarray], int]:
    """Savitzky–Golay derivatives of each segment's q (window ``L_want``, shortened to the
    segment; central differences for very short segments) and the longest window used."""
    from scipy.signal import savgol_filter

    out: list[np.ndarray] = []
    window_len = 0
    for seg in segs:
        L = min(L_want, _odd_at_most(seg.n))
        if L <= polyorder:  # a very short segment: central differences
            out.append(np.gradient(seg.q, h, axis=0))
            continue
        window_len = max(window_len, L)
        out.append(savgol_filter(seg.q, L, polyorder, deriv=1, delta=h, axis=0))
    return out, window_len


def _short_window(L: int, polyorder: int) -> int:
    """The check's window: about half of L, odd, at least ``polyorder + 2``."""
    return max(polyorder + 2 + (polyorder + 1) % 2, (L // 2) | 1)


def unreliable(qs: np.ndarray, dqs: np.ndarray, h: float, L: int, polyorder: int) -> np.ndarray:
    """Samples where the Savitzky–Golay q̇ ``dqs`` (window L) disagrees with a filter of about
    half the window by more than RATE_CHECK_SIGMAS robust σ (and RATE_CHECK_FLOOR × rms q̇),
    widened by half a window; all False for segments shorter than L."""
    from scipy.signal import savgol_filter

    S = _short_window(L, polyorder)
    bad = np.zeros(qs.shape[0], dtype=bool)
    if S >= L or qs.shape[0] < L:
        return bad
    for j in range(qs.shape[1]):  # one joint at a time: a few (n,) temporaries
        d = np.abs(dqs[:, j] - savgol_filter(qs[:, j], S, polyorder, deriv=1, delta=h))
        med = float(np.median(d))
        sigma = 1.4826 * float(np.median(np.abs(d - med)))
        rms = math.sqrt(float(np.mean(dqs[:, j] * dqs[:, j])))
        limit = max(RATE_CHECK_SIGMAS * sigma, RATE_CHECK_FLOOR * rms, RATE_CHECK_ABS)
        bad |= d > limit
    if bad.any():  # the filter's support around a bad sample is suspect too
        bad = np.convolve(bad.astype(float), np.ones(L // 2 * 2 + 1), mode="same") > 0
    return bad


def _cut_unreliable(
    segs: list[Segment], h: float, L: int, polyorder: int, min_rows: int, rep: ReadReport
) -> list[Segment]:
    """The segments without the samples where the Savitzky–Golay q̇ of window L disagrees
    with one of about half the window (a consistency check that needs no noise model);
    pieces shorter than ``min_rows`` are dropped. A note says what was cut."""
    S = _short_window(L, polyorder)
    if S >= L:
        return segs
    out: list[Segment] = []
    n_cut = n_runs = 0
    first = math.nan
    for seg in segs:
        assert seg.dq is not None
        bad = unreliable(seg.q, seg.dq, h, L, polyorder)
        if not bad.any():
            out.append(seg)
            continue
        n_cut += int(bad.sum())
        first = float(seg.t[np.flatnonzero(bad)[0]]) if math.isnan(first) else first
        n_runs += int(np.sum(np.diff(np.concatenate([[0], bad.astype(int)])) == 1))
        step = np.diff(np.concatenate([[0], (~bad).astype(int), [0]]))
        for a, b in zip(np.flatnonzero(step == 1), np.flatnonzero(step == -1), strict=True):
            if b - a >= min_rows:
                out.append(seg.piece(int(a), int(b)))
    if n_cut:
        rep.notes.append(
            f"{n_cut} sample(s) in {n_runs} stretch(es) (first at t = {first:g} s) cut "
            "out, the log split there: the Savitzky–Golay q̇ is unreliable there (it "
            f"disagrees with a {S}-sample filter by more than 10 σ: q̈ changes too "
            "fast for the window, e.g. a start-up transient, or the segment's edges)"
        )
    return out
