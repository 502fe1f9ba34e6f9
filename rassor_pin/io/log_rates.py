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

RATE_CHECK_SIGMAS = 10.0
"""Robust σ of the difference to the half-window filter beyond which q̇ is cut out ..."""
RATE_CHECK_FLOOR = 1e-3
"""... and the fraction of the segment's rms q̇ ..."""
RATE_CHECK_ABS = 1e-6
"""... and the difference [rad/s or m/s] (rounding errors of a robot at rest)."""


@dataclass(frozen=True)
class RateOptions:
    """How the rates are found: the logged columns (``from_log``) or a Savitzky–Golay
    derivative (``window_s`` [s], ``polyorder``), its failed samples cut out
    (``cut_unreliable``) leaving pieces of ``min_rows`` or more; ``logged``: the log has
    rate columns."""

    from_log: bool
    logged: bool
    window_s: float
    polyorder: int
    cut_unreliable: bool
    min_rows: int


def _shortest(polyorder: int) -> int:
    """The shortest odd window of at least ``polyorder + 2`` samples."""
    return polyorder + 2 + (polyorder + 1) % 2


def savgol_window(window_s: float, h: float, polyorder: int) -> int:
    """The window in samples: odd (rounded up), at least :func:`_shortest`."""
    L = int(round(window_s / h))
    return max(L + (1 - L % 2), _shortest(polyorder))


def joint_rates(
    segs: list[Segment],
    h: float,
    opt: RateOptions,
    cols: LogColumns,
    path: Path,
    rep: ReadReport,
) -> list[Segment]:
    """The segments with q̇ (see the module docstring)."""
    L_want = savgol_window(opt.window_s, h, opt.polyorder)
    longest = max(s.n for s in segs)
    if not opt.from_log and L_want > longest:
        msg = (
            f"the Savitzky–Golay window for q̇, {opt.window_s:g} s ({L_want} samples), is "
            f"longer than the log's longest stretch without gaps ({longest} samples, "
            f"{(longest - 1) * h:.4g} s): q̇ would be a polynomial fit over the whole log. Give "
            f"a window of at most {(longest - 1) * h / 4:.3g} s (--savgol-window), or log the "
            f"joint rates ({span(cols.dq)})"
        )
        raise LogError(msg, path, value=opt.window_s)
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
    """The parts' rows where their masks hold, as one array."""
    if len(parts) == 1 and masks[0].all():
        return parts[0]
    return np.concatenate([p[m] for p, m in zip(parts, masks, strict=True)])


def _savgol_rates(
    segs: list[Segment], h: float, L_want: int, polyorder: int
) -> tuple[list[np.ndarray], int]:
    """Each segment's Savitzky–Golay q̇ (window ``L_want``, shortened to the segment; central
    differences for very short segments) and the longest window used."""
    from scipy.signal import savgol_filter

    out: list[np.ndarray] = []
    window_len = 0
    for seg in segs:
        L = min(L_want, seg.n - 1 + seg.n % 2)  # odd
        if L <= polyorder:  # a very short segment: central differences
            out.append(np.gradient(seg.q, h, axis=0))
            continue
        window_len = max(window_len, L)
        out.append(savgol_filter(seg.q, L, polyorder, deriv=1, delta=h, axis=0))
    return out, window_len


def _short_window(L: int, polyorder: int) -> int:
    """The check's window: about half of L, odd, at least :func:`_shortest`."""
    return max(_shortest(polyorder), (L // 2) | 1)


def unreliable(qs: np.ndarray, dqs: np.ndarray, h: float, L: int, polyorder: int) -> np.ndarray:
    """Samples where ``dqs`` (window L) fails the module docstring's check, widened by half a
    window; all False for segments shorter than L."""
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
    """The segments without their :func:`unreliable` samples (pieces shorter than
    ``min_rows`` dropped; a note)."""
    S = _short_window(L, polyorder)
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
