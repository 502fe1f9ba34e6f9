"""Online regolith-mass tracking through dig–haul–dump cycles.

:class:`MassTracker` is fed what the controller measures, sample by sample (``push``), and
answers :meth:`MassTracker.mass_estimate` at any time: the mass in the drum now, its standard
deviation, whether the data identify it, and the time since the last change. It is the
``physical`` estimator of :mod:`rassor_pin.estimation.payload` (θ linear in the physical
unknowns, with torque-offset and drift columns) accumulated online, with one change: the
data are split into **segments** of constant payload.

Forget what changed, keep what did not. A dig or a dump changes only the drum's payload
parameters φ_p = (m2, h2 = m2 a2, I2); the arm, the friction f and the torque-sensor offset
and drift β do not. Segment k has its own φ_p,k; f and β are shared by all segments, so after
a change the payload is re-estimated from post-change data while f and β keep their whole
history. The joint least squares over the segments is

    min Σ_k xₖᵀ Sₖ xₖ − 2 bₖᵀ xₖ,   xₖ = [A_p φ_p,k + A_f f + c ; β],

with (Sₖ, bₖ) the normal equations of segment k's windows (:func:`window_batch`, the same
windows as the history stack, reversal rows left out as the stack policy says). Segments
older than :attr:`TrackerSettings.max_segments` are folded into a prior on (f, β) (their
payload marginalized), so the cost stays bounded over any number of trips.

Where segments start. With an ``excavating`` flag (a scenario's excavation intervals, or a
log's ``excavating`` column), every window that overlaps an excavation interval is left out
and a new segment starts when an interval ends. Without the flag, changes are **detected**
from the windows' residuals r = 𝒯 − 𝒴 x̂ against the current segment's fit, standardized by
that segment's own residual scale σ_r:

* a mass change shifts the mean of r: an exponentially weighted mean of r/σ_r (time constant
  :attr:`TrackerSettings.shift_time_s`) beyond :attr:`TrackerSettings.z_shift`;
* digging or dumping adds large, erratic torques: the roughness d = r(t) − r(t − Δt) of
  adjacent windows beyond :attr:`TrackerSettings.z_rough` σ_d marks excavation, and the new
  segment starts once it has been quiet for :attr:`TrackerSettings.quiet_s`.

Windows are committed to their segment only :attr:`TrackerSettings.pending_s` after they were
taken, so an alarm discards the data of the transition itself. Detection is armed once a
segment's payload is identifiable and :attr:`TrackerSettings.settle_s` old. The detection
delay is about shift_time_s · ln(1 + Δr/(z_shift σ_r))⁻¹-scale for a step Δr in the residual
mean (a fraction of a second for a 1 % mass change at the standard noise), and the payload
is identifiable again a few tenths of a second to seconds after the change, depending on the
motion's excitation (measured in ``benchmarks/bench_track.py``).

Uncertainty: Cov(z) = n σ_T² H⁻¹, H the joint normal matrix, σ_T² = RSS / rows the residual
variance of 𝒯 and n the number of periods per window (windows overlap n-fold, as in
:mod:`rassor_pin.estimation.log`).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..control.icl import StackPolicy, mask_reversals, window_batch, window_samples
from ..dynamics.regressor import RegressorBlocks, batch_regressors
from ..model.loading import RobotModel
from ..params import N_THETA
from .payload import physical_map, spd_solve

__all__ = ["MassReading", "MassTracker", "TrackerSettings", "Trip", "trips_from_segments"]

N_PAYLOAD = 3
"""φ_p = (m2, h2, I2) per segment."""
N_FRICTION = 4
"""f = (f_v1, f_v2, f_s1, f_s2), shared."""


@dataclass(frozen=True)
class TrackerSettings:
    """Tuning of :class:`MassTracker` (see the module docstring).

    Attributes:
        window: Δt of the ICL windows [s].
        block_s: Samples are processed in blocks of this duration [s] (vectorized).
        offsets: Estimate a constant torque offset per joint (shared by the segments).
        drift: Estimate a linear torque drift per joint (shared).
        detect: Detect changes from the residuals when no ``excavating`` flag is given.
        z_shift: Threshold on the weighted mean of standardized residuals (mass change).
        shift_time_s: Time constant of that weighted mean [s].
        z_rough: Threshold on the standardized roughness of the residuals (excavation).
        quiet_s: Quiet time after excavation before a new segment starts [s].
        settle_s: Age of a segment before its changes are detected [s].
        pending_s: Delay before windows are committed to their segment [s].
        max_segments: Segments kept explicit; older ones become a prior on (f, β).
        min_trip_kg: Smallest dumped mass counted as a trip [kg] (and 3σ).
        min_residual_Nm: Floor of the residual scale σ_r, as a mean torque over a window
            [N·m]: shifts of the mean torque below about z_shift × this are not changes
            (without it a noise-free run would alarm on rounding-level model errors).
    """

    window: float = 0.2
    block_s: float = 0.1
    offsets: bool = True
    drift: bool = True
    detect: bool = True
    z_shift: float = 6.0
    shift_time_s: float = 0.2
    z_rough: float = 12.0
    quiet_s: float = 0.4
    settle_s: float = 1.0
    pending_s: float = 0.4
    max_segments: int = 4
    min_trip_kg: float = 0.05
    min_residual_Nm: float = 1e-3


@dataclass(frozen=True)
class MassReading:
    """The tracker's answer at time ``t`` [s].

    Attributes:
        t: Time of the last sample processed [s].
        kg: Regolith mass in the drum now (NaN if not identifiable) [kg].
        std_kg: Its standard deviation [kg].
        identifiable: Whether the current segment's data identify it.
        since_change_s: Time since the current segment started [s].
        segment: Index of the current segment (0 for the first).
        reason: Why not identifiable (empty otherwise).
    """

    t: float
    kg: float
    std_kg: float
    identifiable: bool
    since_change_s: float
    segment: int
    reason: str = ""


@dataclass(frozen=True)
class Trip:
    """One dump: the mass before it minus the mass left after it."""

    trip: int
    t_dump_s: float
    dumped_kg: float
    std_kg: float

    def to_dict(self) -> dict[str, float | int]:
        return {
            "trip": self.trip,
            "t_dump_s": self.t_dump_s,
            "dumped_kg": self.dumped_kg,
            "std_kg": self.std_kg,
        }


@dataclass
class _Segment:
    """Normal equations of one constant-payload segment over x = [θ ; β]."""

    t_start: float
    S: np.ndarray
    b: np.ndarray
    tss: float = 0.0
    rows: int = 0
    t_end: float = math.nan
    kg: float = math.nan  # last estimate of the segment's regolith mass
    std_kg: float = math.nan


@dataclass
class _Block:
    """Normal-equation increments of one processed block (pending until committed)."""

    t: float
    S: np.ndarray
    b: np.ndarray
    tss: float
    rows: int


@dataclass
class _Detector:
    """Residual-based change detection state (see the module docstring)."""

    ewma: np.ndarray = field(default_factory=lambda: np.zeros(2))
    prev_r: np.ndarray | None = None  # the last n standardized residuals, for roughness
    changing: bool = False
    quiet_since: float = math.nan


class MassTracker:
    """Online regolith-mass estimate with changes (see the module docstring).

    Args:
        robot: The model (the URDF's known constants; the payload is re-estimated).
        rate: Sample rate of :meth:`push` [Hz].
        settings: Tuning.
        policy: Stack policy (its ``skips_reversals`` filter is applied to the windows).
    """

    def __init__(
        self,
        robot: RobotModel,
        rate: float,
        settings: TrackerSettings | None = None,
        policy: StackPolicy | None = None,
    ) -> None:
        self.settings = s = settings or TrackerSettings()
        self.policy = policy or StackPolicy()
        self.constants = robot.constants
        self.h = 1.0 / float(rate)
        self.n = window_samples(s.window, self.h)
        self.blocks = RegressorBlocks(robot)
        self.n_extra = 2 * int(s.offsets) + 2 * int(s.drift)
        self._ncol = N_THETA + self.n_extra
        A, c = physical_map(self.constants)
        self._A, self._c = A, c
        cap = self.n + 1 + max(1, round(s.block_s * rate))
        self._cap = cap
        self._t = np.zeros(cap)
        self._q = np.zeros((cap, 2))
        self._dq = np.zeros((cap, 2))
        self._tau = np.zeros((cap, 2))  # torque over [t_{k−1}, t_k], at k
        self._flag = np.zeros(cap, dtype=bool)
        self._used = 0
        self._carry = 0
        self._flags_given = False
        self._was_excavating = False
        self.segments: list[_Segment] = []  # the explicit ones (the last max_segments)
        self.all_segments: list[_Segment] = []  # every segment, for the trip ledger
        self._prior_H = np.zeros((N_FRICTION + self.n_extra,) * 2)
        self._prior_g = np.zeros(N_FRICTION + self.n_extra)
        self._prior_rss = 0.0
        self._prior_rows = 0
        self._pending: deque[_Block] = deque()
        self._det = _Detector()
        self._x_seg: np.ndarray | None = None  # current segment's fitted x = [θ ; β]
        self._sigma_r = math.nan
        self._maps: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._x_alarm: np.ndarray | None = None  # the fit and scale before an excavation
        self._sigma_alarm = math.nan
        self.changes: list[float] = []  # times at which new segments started [s]
        self.history: list[tuple[float, float, float, bool]] = []  # (t, kg, std, change)
        self._new_segment(0.0)
        self._last = MassReading(0.0, math.nan, math.nan, False, 0.0, 0, "no data yet")

    # --- input -------------------------------------------------------------------------------

    def push(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau_prev: np.ndarray,
        excavating: bool | None = None,
    ) -> None:
        """One sample: time [s], measured q [rad] and q̇ [rad/s], the torque applied over the
        previous period [N·m], and (optionally) whether the drum is digging or dumping."""
        i = self._used
        self._t[i] = t
        self._q[i] = q
        self._dq[i] = dq
        self._tau[i] = tau_prev
        if excavating is not None:
            self._flags_given = True
            self._flag[i] = bool(excavating)
        self._used = i + 1
        if self._used == self._cap:
            self._process()

    def flush(self) -> None:
        """Process the samples waiting in the current block, and commit pending windows."""
        if self._used > self._carry:
            self._process()
        self._commit(math.inf)

    def mark_change(self, t: float) -> None:
        """A change of payload known to have happened at t [s] (e.g. a dig just ended)."""
        self._close_segment(t, discard_pending=True)
        self._new_segment(t)

    # --- output ------------------------------------------------------------------------------

    def mass_estimate(self) -> MassReading:
        """The regolith mass now (solves the joint least squares; cheap: tens of µs)."""
        self._last = self._solve()
        return self._last

    def trips(self) -> list[Trip]:
        """The dumps so far (see :func:`trips_from_segments`)."""
        self.mass_estimate()
        return trips_from_segments(self.all_segments, self.settings.min_trip_kg)

    # --- processing --------------------------------------------------------------------------

    def _process(self) -> None:
        """The windows ending in the new samples of the buffer, then keep n + 1 as carry."""
        used, n = self._used, self.n
        first = n + 1
        if used > first:
            self._windows(first, used)
        keep = min(used, n + 1)
        for arr in (self._t, self._q, self._dq, self._tau, self._flag):
            arr[:keep] = arr[used - keep : used]
        self._used = self._carry = keep

    def _windows(self, first: int, used: int) -> None:
        t, q, dq = self._t[:used], self._q[:used], self._dq[:used]
        inertial, gravity = self.blocks(q)
        P, Y4 = batch_regressors(inertial, gravity, dq)
        calY, calT, rev = window_batch(P, Y4, dq, self._tau[1:used], self.n, self.h, first)
        if self.policy.skips_reversals:
            calY, calT, rows, _ = mask_reversals(calY, calT, rev)
        else:
            rows = np.ones(calT.shape, dtype=bool)
        ks = np.arange(first, used)
        Ya = self._augment(calY, rows, t, ks)
        exc = self._excavating(ks, used)
        t_end = float(t[used - 1])
        if self._flags_given:
            self._follow_flags(exc, t, ks)
        elif self.settings.detect:
            exc = self._detect(Ya, calT, t[ks], exc)
        self._accumulate(Ya[~exc], calT[~exc], t_end)
        self._commit(t_end - self.settings.pending_s)
        self.history.append((t_end, *self._reading_now(), False))

    def _augment(
        self, calY: np.ndarray, rows: np.ndarray, t: np.ndarray, ks: np.ndarray
    ) -> np.ndarray:
        """[𝒴 | offset columns (Δt on its row) | drift columns (∫σ dσ on its row)]."""
        cols = [calY]
        win = self.n * self.h
        if self.settings.offsets:
            cols.append(np.eye(2)[None] * win * rows[:, :, None])
        if self.settings.drift:
            ct = np.concatenate([[0.0], np.cumsum(t)])
            tint = self.h * (ct[ks + 1] - ct[ks + 1 - self.n])
            cols.append(np.eye(2)[None] * tint[:, None, None] * rows[:, :, None])
        return np.concatenate(cols, axis=2)

    def _excavating(self, ks: np.ndarray, used: int) -> np.ndarray:
        """Windows that overlap a flagged sample."""
        if not self._flags_given:
            return np.zeros(ks.size, dtype=bool)
        c = np.concatenate([[0], np.cumsum(self._flag[:used].astype(np.int64))])
        return (c[ks + 1] - c[ks - self.n]) > 0

    def _follow_flags(self, exc: np.ndarray, t: np.ndarray, ks: np.ndarray) -> None:
        """A new segment at the end of each flagged interval."""
        was = self._was_excavating
        for k, e in zip(ks, exc, strict=True):
            if was and not e:
                self.mark_change(float(t[k]))
            was = bool(e)
        self._was_excavating = was

    def _accumulate(self, Ya: np.ndarray, calT: np.ndarray, t_end: float) -> None:
        if not Ya.shape[0]:
            return
        flat = Ya.reshape(-1, self._ncol)
        T = calT.reshape(-1)
        live = np.any(flat != 0.0, axis=1)
        flat, T = flat[live], T[live]
        self._pending.append(_Block(t_end, flat.T @ flat, flat.T @ T, float(T @ T), T.size))

    def _commit(self, t_limit: float) -> None:
        seg = self.segments[-1]
        while self._pending and self._pending[0].t <= t_limit:
            blk = self._pending.popleft()
            seg.S += blk.S
            seg.b += blk.b
            seg.tss += blk.tss
            seg.rows += blk.rows

    # --- segments ----------------------------------------------------------------------------

    def _new_segment(self, t: float) -> None:
        seg = _Segment(t, np.zeros((self._ncol, self._ncol)), np.zeros(self._ncol))
        self.segments.append(seg)
        self.all_segments.append(seg)
        if len(self.segments) > 1:
            self.changes.append(t)
            self.history.append((t, math.nan, math.nan, True))
        self._x_seg = None
        self._sigma_r = math.nan
        self._det = _Detector()
        if len(self.segments) > self.settings.max_segments:
            self._fold_oldest()

    def _close_segment(self, t: float, discard_pending: bool) -> None:
        if discard_pending:
            self._pending.clear()
        else:
            self._commit(math.inf)
        seg = self.segments[-1]
        seg.t_end = t
        reading = self._solve()
        seg.kg, seg.std_kg = reading.kg, reading.std_kg

    def _fold_oldest(self) -> None:
        """Marginalize the oldest explicit segment's payload into the prior on (f, β)."""
        segs = self.segments[:-1]  # the new, empty segment takes no part
        H, g = self._normal(segs)
        z, _, rc = spd_solve(H, g)
        seg = segs[0]
        M, cbar = self._segment_map(len(segs), 0)
        if rc > 0:
            self._prior_rss += _segment_rss(seg, M, cbar, z)
            self._prior_rows += seg.rows
        M1, c1 = self._segment_map(1, 0)
        H1 = M1.T @ seg.S @ M1
        g1 = M1.T @ (seg.b - seg.S @ c1)
        p = N_PAYLOAD
        _, Hpp_inv, rcp = spd_solve(H1[:p, :p], np.zeros(p))
        if rcp > 0:
            self._prior_H += H1[p:, p:] - H1[:p, p:].T @ Hpp_inv @ H1[:p, p:]
            self._prior_g += g1[p:] - H1[:p, p:].T @ Hpp_inv @ g1[:p]
        del self.segments[0]

    # --- the joint least squares ---------------------------------------------------------------

    def _segment_map(self, K: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """x_k = M z + c̄ for z = [φ_p,0 … φ_p,K−1, f, β] (cached)."""
        key = (K, k)
        if key not in self._maps:
            self._maps[key] = self._make_map(K, k)
        return self._maps[key]

    def _make_map(self, K: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        nz = N_PAYLOAD * K + N_FRICTION + self.n_extra
        M = np.zeros((self._ncol, nz))
        A = self._A
        M[:N_THETA, N_PAYLOAD * k : N_PAYLOAD * (k + 1)] = A[:, :N_PAYLOAD]
        off = N_PAYLOAD * K
        M[:N_THETA, off : off + N_FRICTION] = A[:, N_PAYLOAD:]
        M[N_THETA:, off + N_FRICTION :] = np.eye(self.n_extra)
        cbar = np.concatenate([self._c, np.zeros(self.n_extra)])
        return M, cbar

    def _normal(self, segs: list[_Segment]) -> tuple[np.ndarray, np.ndarray]:
        K = len(segs)
        nz = N_PAYLOAD * K + N_FRICTION + self.n_extra
        H = np.zeros((nz, nz))
        g = np.zeros(nz)
        for k, seg in enumerate(segs):
            M, cbar = self._segment_map(K, k)
            H += M.T @ seg.S @ M
            g += M.T @ (seg.b - seg.S @ cbar)
        off = N_PAYLOAD * K
        H[off:, off:] += self._prior_H
        g[off:] += self._prior_g
        return H, g

    def _solve(self) -> MassReading:
        """The joint fit; the current segment's payload if its data identify it."""
        segs = self.segments
        cur = segs[-1]
        t_now = float(self._t[self._used - 1]) if self._used else cur.t_start
        since = t_now - cur.t_start
        k_cur = len(segs) - 1
        if cur.rows == 0:
            return MassReading(t_now, math.nan, math.nan, False, since, k_cur, "no data yet")
        H, g = self._normal(segs)
        z, H_inv, _ = spd_solve(H, g)
        if not np.all(np.isfinite(z)):
            return MassReading(
                t_now, math.nan, math.nan, False, since, k_cur, "not yet excited (re-estimating)"
            )
        rss, rows = self._rss(segs, z)
        var_T = rss / max(rows, 1)
        cov = self.n * var_T * H_inv
        K = len(segs)
        for k, seg in enumerate(segs):
            seg.kg = float(z[N_PAYLOAD * k]) - self.constants.m_ex
            seg.std_kg = math.sqrt(max(float(cov[N_PAYLOAD * k, N_PAYLOAD * k]), 0.0))
        M, cbar = self._segment_map(K, k_cur)
        self._x_seg = M @ z + cbar
        floor = self.settings.min_residual_Nm * self.n * self.h
        self._sigma_r = max(math.sqrt(max(var_T, 0.0)), floor)
        return MassReading(t_now, cur.kg, cur.std_kg, True, since, k_cur)

    def _rss(self, segs: list[_Segment], z: np.ndarray) -> tuple[float, int]:
        K = len(segs)
        rss, rows = self._prior_rss, self._prior_rows
        for k, seg in enumerate(segs):
            M, cbar = self._segment_map(K, k)
            rss += _segment_rss(seg, M, cbar, z)
            rows += seg.rows
        return max(rss, 0.0), rows

    def _reading_now(self) -> tuple[float, float]:
        r = self._solve()
        self._last = r
        return r.kg, r.std_kg

    # --- change detection ----------------------------------------------------------------------

    def _detect(
        self, Ya: np.ndarray, calT: np.ndarray, tk: np.ndarray, exc: np.ndarray
    ) -> np.ndarray:
        """Alarms from the residuals of this block's windows; returns the windows to leave
        out (those from an alarm on)."""
        s, det = self.settings, self._det
        if det.changing:
            return self._while_changing(Ya, calT, tk)
        cur = self.segments[-1]
        armed = (
            self._x_seg is not None
            and math.isfinite(self._sigma_r)
            and (tk[-1] - cur.t_start) >= s.settle_s
        )
        if not armed:
            det.prev_r = None
            return exc
        assert self._x_seg is not None
        r = (calT - Ya @ self._x_seg) / self._sigma_r
        det.ewma, mean = _ewma(det.ewma, r, self.h / s.shift_time_s)
        rough = self._roughness(r)
        bad = (rough > s.z_rough) | (np.abs(mean).max(axis=1) > s.z_shift)
        if not bad.any():
            return exc
        j = int(np.argmax(bad))
        self._alarm(float(tk[j]), bool(rough[j] > s.z_rough))
        out = np.zeros(r.shape[0], dtype=bool)
        out[j:] = True
        return out

    def _roughness(self, r: np.ndarray) -> np.ndarray:
        """max over rows of |r(t) − r(t − Δt)| / √2 per window (0 where t − Δt is not in the
        recent residuals); keeps the last n residuals for the next block."""
        det, n = self._det, self.n
        prev = det.prev_r if det.prev_r is not None else np.full((n, r.shape[1]), np.nan)
        allr = np.concatenate([prev, r])
        d = np.abs(allr[n:] - allr[:-n]).max(axis=1) / math.sqrt(2.0)
        det.prev_r = allr[-n:].copy()
        return np.nan_to_num(d, nan=0.0)

    def _alarm(self, t: float, excavation: bool) -> None:
        """A change detected at t: the pending windows (the transition) are discarded."""
        self._close_segment(t - self.settings.pending_s, discard_pending=True)
        if excavation:
            self._sigma_alarm = self._sigma_r
            self._x_alarm = self._x_seg
            self._det = _Detector(changing=True, prev_r=self._det.prev_r)
        else:
            self._new_segment(t)

    def _while_changing(self, Ya: np.ndarray, calT: np.ndarray, tk: np.ndarray) -> np.ndarray:
        """During excavation: leave every window out until the residual roughness (against
        the pre-change fit) has been quiet for ``quiet_s``; then start a new segment."""
        s, det = self.settings, self._det
        assert self._x_alarm is not None
        r = (calT - Ya @ self._x_alarm) / self._sigma_alarm
        loud = self._roughness(r) > s.z_rough
        out = np.ones(r.shape[0], dtype=bool)
        for j in range(r.shape[0]):
            if loud[j]:
                det.quiet_since = math.nan
            elif math.isnan(det.quiet_since):
                det.quiet_since = float(tk[j])
            elif tk[j] - det.quiet_since >= s.quiet_s:
                self._new_segment(float(tk[j]))
                out[j + 1 :] = False
                return out
        return out


def _ewma(y0: np.ndarray, x: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray]:
    """y_j = (1 − a) y_{j−1} + a x_j over the rows of x (vectorized): (last y, every y)."""
    m = x.shape[0]
    decay = (1.0 - a) ** np.arange(1, m + 1)
    y = decay[:, None] * (y0[None, :] + a * np.cumsum(x / decay[:, None], axis=0))
    return y[-1].copy(), y


def _segment_rss(seg: _Segment, M: np.ndarray, cbar: np.ndarray, z: np.ndarray) -> float:
    """Σ ‖𝒯 − Ya x‖² of a segment at x = M z + c̄, from its normal equations."""
    if seg.rows == 0:
        return 0.0
    x = M @ z + cbar
    return float(seg.tss - 2.0 * x @ seg.b + x @ seg.S @ x)


def trips_from_segments(segments: list[_Segment], min_trip_kg: float) -> list[Trip]:
    """A trip per drop of the mass between consecutive segments by more than
    ``max(min_trip_kg, 3σ)``: dumped = mass before − mass left after (empty hauls, digs
    and noise are not trips)."""
    out: list[Trip] = []
    for before, after in itertools.pairwise(segments):
        if not (math.isfinite(before.kg) and math.isfinite(after.kg)):
            continue
        d = before.kg - after.kg
        std = math.hypot(before.std_kg, after.std_kg)
        if d > max(min_trip_kg, 3.0 * std if math.isfinite(std) else 0.0):
            out.append(Trip(len(out) + 1, after.t_start, d, std))
    return out
