"""Excavation detection from the roughness of short-chunk torque residuals, per payload link.

Digging and dumping act on the joints with large, erratic torques (a cutting force that
changes every few tens of milliseconds); a haul, whatever the payload, is rigid-body motion.
The detector watches the residual of the rigid model over **chunks** of
:data:`CHUNK_S` (e = ∫τ − 𝒴 x̂ over the chunk, per joint, x̂ the tracker's current fit):

* a wrong payload or friction estimate adds a *smooth* error: over a chunk it is a constant
  that changes only with the motion (and, for Coulomb friction, at a velocity reversal);
* excavation adds the torques' fast part, chunk after chunk independently.

So each joint's chunk residuals are centred on their mean over a short span, separately for
each sign of the joint's velocity (which takes out any offset, Coulomb or payload error), and
the roughness of link l over the span is

    R_l = √( Σ_j Σ_sign Σ_chunks (e − ē_sign)² / σ_j²  /  dof ),

over the joints j that carry the link, σ_j each joint's chunk noise. Chunks in which a
joint's velocity changes sign or comes within :data:`AMBIGUOUS_K` velocity-noise σ of 0 are
left out (Coulomb friction is set-valued there: stiction, chattering): they are neither rough
nor quiet. A link goes *excavating* when R_l over the last ``on_span_s`` exceeds ``r_on`` and
back to *hauling* when R_l over the last ``off_span_s`` falls below ``r_off``: a two-state
segmentation with hysteresis, so a dig of any length is one interval. The interval's end is
dated to the start of the quiet span (every chunk after it is rigid-body motion).

Why chunks and not the tracker's 0.2 s windows: a window integrates the excavation torque into
a smooth curve, dominated after a change by the payload error. A 10 ms chunk samples a 33 ms-
correlated cutting torque of 0.6 N·m at ~5 (arm) to ~40 (drum) noise σ while a 3 kg payload
error stays below 0.1 σ between chunks. Measured on a plant with long rough digs
(``benchmarks/bench_long_digs.py``): R over 0.4 s stays below 1.8 in every haul (with the true
fit, a 3 kg-wrong fit or 30 %-wrong friction) and above 6 in every interval; over 0.1 s below
2.6 in hauls.

The noise σ_j is learnt online from the quiet spans of hauls: an exponential average
(:data:`NOISE_TIME_S`) of the span's mean square, each update capped at :data:`NOISE_CAP`
times the current value (so excavation can never teach it that roughness is noise), started
from the median of the spans of the first :data:`NOISE_INIT_S` of data. The velocity noise
behind the ambiguous band is the median of |Δ²q̇| / √6 (white noise; the motion's jerk adds
~1e-4 of it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view as windows

__all__ = [
    "AMBIGUOUS_K",
    "CHUNK_S",
    "DetectorSettings",
    "Event",
    "RoughnessDetector",
]

CHUNK_S = 0.01
"""Chunk length [s]: shorter than the cutting torque's correlation (~30 ms), long enough that
the torque noise averages (10 samples at 1 kHz)."""
AMBIGUOUS_K = 3.0
"""A chunk row is ambiguous where |q̇| < AMBIGUOUS_K σ_q̇ (the measured sign is then wrong with
a probability above 0.1 %)."""
NOISE_TIME_S = 10.0
"""Time constant of the chunk-noise average [s]."""
NOISE_CAP = 4.0
"""An update of σ_j² is capped at NOISE_CAP² of the current value (R²'s 99.99 % quantile in a
haul is ~3 over 0.4 s; excavation is > 36)."""
NOISE_INIT_S = 1.0
"""Quiet data [s] whose spans' median starts σ_j."""
MIN_DOF = 6
"""Degrees of freedom below which a span says nothing (R is unknown)."""
VELOCITY_NOISE_FLOOR = 1e-9
"""Floor of the velocity noise [rad/s] (noise-free runs)."""


@dataclass(frozen=True)
class DetectorSettings:
    """The detector's thresholds (see the module doc; measured values there).

    Attributes:
        on_span_s: Span of the alarm statistic [s].
        off_span_s: Span of the quiet statistic [s] (the end is dated to its start).
        r_on: R over ``on_span_s`` above which a link is excavating (hauls: < 2.6).
        r_off: R over ``off_span_s`` below which it is hauling again (hauls < 1.8, digs > 6),
        z_peak: ... provided no chunk of that span deviates by ``z_peak`` σ or more.
        noise_floor: Floor of σ_j [N·m·s] (noise-free runs).
    """

    on_span_s: float = 0.1
    off_span_s: float = 0.4
    r_on: float = 4.5
    r_off: float = 3.0
    z_peak: float = 6.0
    noise_floor: float = 1e-5


@dataclass(frozen=True)
class Event:
    """Link ``link`` started (``start``) or stopped excavating at ``t`` [s], as declared at
    ``declared`` [s] (the end of the chunk that decided it)."""

    link: int
    start: bool
    t: float
    declared: float


class RoughnessDetector:
    """Per-link hauling/excavating state from chunk residuals (module doc).

    Args:
        rows_of: Per payload link, the joints (N,) bool that carry it.
        chunk_s: Chunk length [s].
        settings: Thresholds.
    """

    def __init__(
        self, rows_of: list[np.ndarray], chunk_s: float, settings: DetectorSettings
    ) -> None:
        self.rows_of, self.s = rows_of, settings
        N = rows_of[0].size
        self.k_on = max(2, round(settings.on_span_s / chunk_s))
        self.k_off = max(self.k_on, round(settings.off_span_s / chunk_s))
        self.chunk_s = chunk_s
        self._Y: np.ndarray | None = None  # the last k_off − 1 chunks' regressors (·, N, c)
        self._T = np.zeros((0, N))  # and their ∫τ
        self._sign = np.zeros((0, N))
        self.sigma2 = np.full(N, math.nan)
        self._init: list[np.ndarray] = []
        self.excavating = np.zeros(len(rows_of), dtype=bool)
        self._since = np.zeros(len(rows_of))  # dated start of each link's interval
        self.velocity_noise = np.full(N, math.nan)

    @property
    def ready(self) -> bool:
        return bool(np.all(np.isfinite(self.sigma2)))

    def ambiguous(self, dq: np.ndarray) -> np.ndarray:
        """Samples (n, N) whose velocity is within the ambiguous band of 0; learns the band
        from their second differences (module doc)."""
        if dq.shape[0] >= 3:
            d2 = np.abs(dq[2:] - 2 * dq[1:-1] + dq[:-2])
            est = 1.4826 * np.median(d2, axis=0) / math.sqrt(6.0)
            old = self.velocity_noise
            self.velocity_noise = np.where(np.isfinite(old), 0.9 * old + 0.1 * est, est)
        band = AMBIGUOUS_K * np.maximum(np.nan_to_num(self.velocity_noise), VELOCITY_NOISE_FLOOR)
        return np.abs(dq) < band

    def restart(self) -> None:
        """Forget the recent chunks and states (a gap in the data); keep the noise scales."""
        self._Y, self._T, self._sign = None, self._T[:0], self._sign[:0]
        self.excavating[:] = False

    def update(
        self, t: np.ndarray, Y: np.ndarray, T: np.ndarray, sign: np.ndarray, x: np.ndarray
    ) -> list[Event]:
        """Chunks ending at t (c,): their regressors Y (c, N, cols) and ∫τ T (c, N), the sign
        of each joint's velocity over each (c, N; 0 where ambiguous), and the fit x whose
        residuals e = T − Y x (every chunk of the spans against the same fit) they are
        judged by: the events they cause, in order."""
        keep = self.k_off - 1
        Ys = Y if self._Y is None else np.concatenate([self._Y, Y])
        Ts, S = np.concatenate([self._T, T]), np.concatenate([self._sign, sign])
        self._Y, self._T, self._sign = Ys[-keep:], Ts[-keep:], S[-keep:]
        E = Ts - Ys @ x
        c = t.size
        on = _span_stats(E, S, self.k_on, c)
        off = _span_stats(E, S, self.k_off, c)
        self._learn_noise(off)
        if not self.ready:
            return []
        sig2 = np.maximum(self.sigma2, self.s.noise_floor**2)
        events: list[Event] = []
        for i in range(c):
            events += self._decide(float(t[i]), on, off, i, sig2)
        return events

    def _decide(self, t: float, on: _Stats, off: _Stats, i: int, sig2: np.ndarray) -> list[Event]:
        """The state changes after chunk i, ending at t (module doc)."""
        out = []
        for k, rows in enumerate(self.rows_of):
            if not self.excavating[k]:
                if on.roughness(i, rows, sig2)[0] > self.s.r_on:
                    self.excavating[k] = True
                    self._since[k] = t - self.k_on * self.chunk_s
                    out.append(Event(k, True, self._since[k], t))
                continue
            quiet = t - self.k_off * self.chunk_s
            if quiet < self._since[k]:
                continue
            R, peak = off.roughness(i, rows, sig2)
            if R < self.s.r_off and peak < self.s.z_peak:
                self.excavating[k] = False
                out.append(Event(k, False, quiet, t))
        return out

    def _learn_noise(self, off: _Stats) -> None:
        """σ_j² from the spans of rows no link is excavating on (module doc)."""
        busy = np.zeros(self.sigma2.size, dtype=bool)
        for k, rows in enumerate(self.rows_of):
            busy |= rows & self.excavating[k]
        ok = (off.dof >= MIN_DOF) & ~busy
        v = np.where(ok, off.ss / np.maximum(off.dof, 1), np.nan)  # (c, N)
        if not self.ready:
            self._init.append(v)
            every = np.concatenate(self._init)
            n = np.isfinite(every).sum(axis=0)
            if np.all(n * self.chunk_s >= NOISE_INIT_S):
                self.sigma2 = np.nanmedian(every, axis=0)
            return
        a = self.chunk_s / NOISE_TIME_S
        for row in v:
            good = np.isfinite(row)
            upd = np.minimum(row, NOISE_CAP**2 * self.sigma2) - self.sigma2
            self.sigma2 = self.sigma2 + np.where(good, a * np.nan_to_num(upd), 0.0)


@dataclass(frozen=True, eq=False)
class _Stats:
    """Per span (the last c chunks' spans of k chunks) and row: Σ (e − ē_sign)², the degrees
    of freedom and the largest |e − ē_sign|, each (c, N)."""

    ss: np.ndarray
    dof: np.ndarray
    peak: np.ndarray

    def roughness(self, i: int, rows: np.ndarray, sig2: np.ndarray) -> tuple[float, float]:
        """(R, the largest |e − ē_sign| / σ_j) of the joints ``rows`` over span i (NaN when
        they say nothing)."""
        dof = self.dof[i, rows].sum()
        if dof < MIN_DOF:
            return math.nan, math.nan
        s2 = sig2[rows]
        R = math.sqrt(float((self.ss[i, rows] / s2).sum() / dof))
        return R, float((self.peak[i, rows] / np.sqrt(s2)).max())


def _span_stats(E: np.ndarray, S: np.ndarray, k: int, c: int) -> _Stats:
    """:class:`_Stats` of the spans of k chunks ending at the last c rows of E (chunk
    residuals) and S (their signs; chunks before the first count as ambiguous)."""
    short = c + k - 1 - E.shape[0]
    if short > 0:
        E = np.concatenate([np.zeros((short, E.shape[1])), E])
        S = np.concatenate([np.zeros((short, S.shape[1])), S])
    e = windows(E[-(c + k - 1) :], k, axis=0)  # (c, N, k)
    s = windows(S[-(c + k - 1) :], k, axis=0)
    ss = np.zeros(e.shape[:2])
    dof = np.zeros(e.shape[:2])
    peak = np.zeros(e.shape[:2])
    for g in (-1.0, 1.0):
        m = s == g
        n = m.sum(axis=2)
        mean = np.where(m, e, 0.0).sum(axis=2) / np.maximum(n, 1)
        dev = np.where(m, e - mean[..., None], 0.0)
        ss += (dev * dev).sum(axis=2)
        dof += np.maximum(n - 1, 0)
        peak = np.maximum(peak, np.abs(dev).max(axis=2))
    return _Stats(ss, dof, peak)
