"""Online payload-mass tracking through dig–haul–dump cycles, per payload link.

:class:`MassTracker` is fed what the controller measures, sample by sample (``push``), and
answers :meth:`MassTracker.mass_estimate` for any payload link at any time: its mass now, its
standard deviation, whether the data identify it, and the time since its last change. It is
the ``physical`` estimator (:mod:`rassor_pin.estimation.physical`: θ = A z + c in the payloads'
acting coordinates and the friction, with torque-offset and drift columns) accumulated online,
with one change: each payload link's data are split into **segments** of constant payload.

Forget what changed, keep what did not. A dig or a dump changes one link's payload
coordinates z_l; the arm, the other links, the friction f and the torque-sensor offset and
drift β do not. Each segment of each link is a variable of its own; f and β are shared, so
after a change the link's payload is re-estimated from post-change data while everything else
keeps its whole history. Each window's normal equations (over x = [θ; β], x = M z + c̄ with M
placing each link's *current* segment) are added to one information form over all the live
variables, H = Σ Mᵀ S M, g = Σ Mᵀ (b − S c̄), with RSS(z) = const − 2 gᵀz + zᵀHz. A closed
segment older than :attr:`TrackerSettings.max_segments` of its link is marginalized out
(Schur complement: exact for the quadratic), so the cost stays bounded over any number of trips.

Where segments start. With ``excavating`` flags (per link; a scenario's excavation intervals,
or a log's ``excavating`` columns), the rows of the joints that carry a flagged link are left
out of every window overlapping its interval, and the link's new segment starts when its
interval ends. Without flags, changes are **detected** from the windows' residuals
r = 𝒯 − 𝒴 x̂ against the current fit, standardized by the residual scale σ_r:

* a mass change shifts the mean of r: an exponentially weighted mean of r/σ_r (time constant
  :attr:`TrackerSettings.shift_time_s`) beyond :attr:`TrackerSettings.z_shift`;
* digging or dumping adds large, erratic torques: the roughness d = r(t) − r(t − Δt) of
  adjacent windows beyond :attr:`TrackerSettings.z_rough` σ_d marks excavation, and the new
  segment starts once it has been quiet for :attr:`TrackerSettings.quiet_s`.

An alarm goes to the payload links whose joints (the chain that carries them) hold the row of
the largest statistic. Windows are committed only :attr:`TrackerSettings.pending_s` after they
were taken, so an alarm discards the data of the transition itself. Detection is armed once
the current fit is identifiable and :attr:`TrackerSettings.settle_s` old.

Uncertainty: Cov(z) = n σ_T² H⁺, σ_T² = RSS / rows the residual variance of 𝒯 and n the
number of periods per window (windows overlap n-fold).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..control.icl import StackPolicy, mask_reversals, window_batch, window_samples
from ..dynamics.parameterization import Parameterization
from ..dynamics.regressor import Regressor
from ..model.robot import RobotModel
from .payload_model import PayloadModel
from .tracker_state import Information

__all__ = ["MassReading", "MassTracker", "TrackerSettings", "Trip", "trips_from_segments"]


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
        pending_s: Delay before windows are committed [s].
        max_segments: Segments kept explicit per link; older closed ones are marginalized.
        min_trip_kg: Smallest dumped mass counted as a trip [kg] (and 3σ).
        min_residual_Nm: Floor of the residual scale σ_r, as a mean torque over a window
            [N·m] (without it a noise-free run would alarm on rounding-level model errors).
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
    """The tracker's answer at time ``t`` [s] for one payload link.

    Attributes:
        t: Time of the last sample processed [s].
        kg: Payload mass now (NaN if not identifiable) [kg].
        std_kg: Its standard deviation [kg].
        identifiable: Whether the current segment's data identify it.
        since_change_s: Time since the link's current segment started [s].
        segment: Index of the link's current segment (0 for the first).
        reason: Why not identifiable (empty otherwise).
        link: The payload link.
    """

    t: float
    kg: float
    std_kg: float
    identifiable: bool
    since_change_s: float
    segment: int
    reason: str = ""
    link: str = ""


@dataclass(frozen=True)
class Trip:
    """One dump of one link: the mass before it minus the mass left after it."""

    trip: int
    t_dump_s: float
    dumped_kg: float
    std_kg: float
    link: str = ""

    def to_dict(self) -> dict[str, float | int | str]:
        return {
            "trip": self.trip,
            "link": self.link,
            "t_dump_s": self.t_dump_s,
            "dumped_kg": self.dumped_kg,
            "std_kg": self.std_kg,
        }


@dataclass
class Segment:
    """One constant-payload segment of one link (its estimate is updated while it is live)."""

    t_start: float
    var: int  # the variable's id in the information form (-1 once marginalized)
    t_end: float = math.nan
    kg: float = math.nan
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

    ewma: np.ndarray
    prev_r: np.ndarray | None = None  # the last n standardized residuals, for roughness
    changing: bool = False
    quiet_since: float = math.nan
    links: tuple[int, ...] = ()  # the links an excavation alarm went to


@dataclass
class _Buffer:
    """The samples of the current block (and the n + 1 carried over)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray  # torque over [t_{k−1}, t_k], at k
    flag: np.ndarray  # (cap, P)
    mom: np.ndarray  # (cap, N, p): the momentum regressor, when pushed with the sample
    y4: np.ndarray  # (cap, N, p): Y4, likewise
    used: int = 0
    carry: int = 0
    rows_given: bool = True


class MassTracker:
    """Online payload masses with changes (see the module docstring).

    Args:
        robot: The robot (the URDF's trusted parts; the payloads are re-estimated).
        rate: Sample rate of :meth:`push` [Hz].
        settings: Tuning.
        policy: Stack policy (its ``skips_reversals`` filter is applied to the windows).
        parameterization: θ's columns (the robot's default).
    """

    def __init__(
        self,
        robot: RobotModel,
        rate: float,
        settings: TrackerSettings | None = None,
        policy: StackPolicy | None = None,
        parameterization: Parameterization | None = None,
    ) -> None:
        self.settings = s = settings or TrackerSettings()
        self.policy = policy or StackPolicy()
        self.robot = robot
        self.regressor = Regressor(robot, parameterization)
        self.param = self.regressor.param
        self.model = PayloadModel(self.regressor)
        if not self.model.links:
            raise ValueError(
                f"{robot.name} has no payload link to track; name one (payload_links=[...])"
            )
        self.h = 1.0 / float(rate)
        self.n = window_samples(s.window, self.h)
        N, P = robot.nv, len(self.model.links)
        self.N, self.P = N, P
        self.n_extra = N * (int(s.offsets) + int(s.drift))
        self.p = self.regressor.p
        self._ncol = self.p + self.n_extra
        cap = self.n + 1 + max(1, round(s.block_s * rate))
        p = self.p
        self._buf = _Buffer(np.zeros(cap), np.zeros((cap, N)), np.zeros((cap, N)),
                            np.zeros((cap, N)), np.zeros((cap, P), dtype=bool),
                            np.zeros((cap, N, p)), np.zeros((cap, N, p)))  # fmt: skip
        self._rows_of = _affected_rows(robot, self.model)
        self._info = Information(self.model, self.n_extra, self.n)
        self.segments: list[list[Segment]] = [[] for _ in range(P)]
        self.changes: list[list[float]] = [[] for _ in range(P)]
        self.history: list[list[tuple[float, float, float, bool]]] = [[] for _ in range(P)]
        self._pending: deque[_Block] = deque()
        self._det = _Detector(np.zeros(N))
        self._flags_given = False
        self._was = np.zeros(P, dtype=bool)
        self._x_cur: np.ndarray | None = None
        self._sigma_r = math.nan
        self._x_alarm: np.ndarray | None = None
        self._sigma_alarm = math.nan
        for k in range(P):
            self._new_segment(k, 0.0, first=True)

    @property
    def links(self) -> tuple[str, ...]:
        return self.model.links

    def _link(self, link: str | None) -> int:
        if link is None:
            return 0
        if link not in self.model.links:
            raise ValueError(f"{link!r} is not a tracked payload link; links: {list(self.model.links)}")
        return self.model.links.index(link)

    # --- input -------------------------------------------------------------------------------

    def push(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau_prev: np.ndarray,
        excavating: object = None,
        regressors: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """One sample: time [s], measured q and q̇, the torque applied over the previous period
        and (optionally) whether each payload link is being dug or dumped (one bool for all,
        or one per link) and the sample's (momentum, Y4) regressors in the tracker's
        parameterization (a controller's, computed anyway; else the tracker computes them)."""
        b = self._buf
        i = b.used
        b.t[i], b.q[i], b.dq[i], b.tau[i] = t, q, dq, tau_prev
        if regressors is None:
            b.rows_given = False
        else:
            b.mom[i], b.y4[i] = regressors
        if excavating is not None:
            self._flags_given = True
            b.flag[i] = excavating
        b.used = i + 1
        if b.used == b.t.size:
            self._process()

    def flush(self) -> None:
        """Process the samples waiting in the current block, and commit pending windows."""
        if self._buf.used > self._buf.carry:
            self._process()
        self._commit(math.inf)

    def mark_change(self, t: float, link: str | None = None) -> None:
        """A change of payload known to have happened at t [s] (every link if ``link`` is
        ``None``, e.g. a gap in a log)."""
        links = range(self.P) if link is None else [self._link(link)]
        self._pending.clear()
        for k in links:
            self._close(k, t)
            self._new_segment(k, t)

    # --- output ------------------------------------------------------------------------------

    def mass_estimate(self, link: str | None = None) -> MassReading:
        """The mass of ``link`` (default: the first payload link) now."""
        return self._solve()[self._link(link)]

    def trips(self, link: str | None = None) -> list[Trip]:
        """The dumps so far, of one link or (``None``) of every link, by time."""
        self._solve()
        ks = range(self.P) if link is None else [self._link(link)]
        out = []
        for k in ks:
            out += trips_from_segments(self.segments[k], self.settings.min_trip_kg, self.links[k])
        out.sort(key=lambda tr: tr.t_dump_s)
        return [Trip(i + 1, tr.t_dump_s, tr.dumped_kg, tr.std_kg, tr.link) for i, tr in enumerate(out)]

    # --- processing --------------------------------------------------------------------------

    def _process(self) -> None:
        """The windows ending in the new samples of the buffer, then keep n + 1 as carry."""
        b, n = self._buf, self.n
        first = n + 1
        if b.used > first:
            self._windows(first, b.used)
        keep = min(b.used, n + 1)
        for arr in (b.t, b.q, b.dq, b.tau, b.flag, b.mom, b.y4):
            arr[:keep] = arr[b.used - keep : b.used]
        b.used = b.carry = keep

    def _windows(self, first: int, used: int) -> None:
        b = self._buf
        t = b.t[:used]
        if b.rows_given:
            P, Y4 = b.mom[:used], b.y4[:used]
        else:
            P, Y4 = self.regressor.momentum_y4_batch(b.q[:used], b.dq[:used])
        cols = self.regressor.param.coulomb_columns
        calY, calT, rev = window_batch(P, Y4, b.dq[:used], b.tau[1:used], self.n, self.h, first, cols)
        rows = rev == 0 if self.policy.skips_reversals else np.ones(calT.shape, dtype=bool)
        ks = np.arange(first, used)
        rows &= ~self._excavating_rows(ks, used)
        Ya = self._augment(calY, t, ks)
        t_end = float(t[used - 1])
        if self._flags_given:
            self._follow_flags(ks)
        elif self.settings.detect:
            rows &= ~self._detect(Ya, calT, t[ks])[:, None]
        self._accumulate(Ya, calT, rows, t_end)
        self._commit(t_end - self.settings.pending_s)
        readings = self._solve()
        for k, r in enumerate(readings):
            self.history[k].append((t_end, r.kg, r.std_kg, False))

    def _augment(self, calY: np.ndarray, t: np.ndarray, ks: np.ndarray) -> np.ndarray:
        """[𝒴 | offset columns (Δt on its row) | drift columns (∫σ dσ on its row)]."""
        cols = [calY]
        N, m = self.N, calY.shape[0]
        if self.settings.offsets:
            cols.append(np.broadcast_to(np.eye(N) * (self.n * self.h), (m, N, N)))
        if self.settings.drift:
            ct = np.concatenate([[0.0], np.cumsum(t)])
            tint = self.h * (ct[ks + 1] - ct[ks + 1 - self.n])
            cols.append(np.eye(N)[None] * tint[:, None, None])
        return np.concatenate(cols, axis=2)

    def _excavating_rows(self, ks: np.ndarray, used: int) -> np.ndarray:
        """(m, N): rows of windows that overlap a flagged sample of a link that acts on them."""
        out = np.zeros((ks.size, self.N), dtype=bool)
        if not self._flags_given:
            return out
        c = np.concatenate([np.zeros((1, self.P), np.int64), np.cumsum(self._buf.flag[:used], axis=0)])
        hit = (c[ks + 1] - c[ks - self.n]) > 0  # (m, P)
        for k in range(self.P):
            out |= hit[:, k, None] & self._rows_of[k][None, :]
        return out

    def _follow_flags(self, ks: np.ndarray) -> None:
        """A new segment of a link at the end of each of its flagged intervals."""
        flags = self._buf.flag
        for k in range(self.P):
            was = bool(self._was[k])
            for j in ks:
                now = bool(flags[j - self.n : j + 1, k].any())
                if was and not now:
                    self._pending.clear()
                    self._close(k, float(self._buf.t[j]))
                    self._new_segment(k, float(self._buf.t[j]))
                was = now
            self._was[k] = was

    def _accumulate(self, Ya: np.ndarray, calT: np.ndarray, rows: np.ndarray, t_end: float) -> None:
        flat = (Ya * rows[:, :, None]).reshape(-1, self._ncol)
        T = (calT * rows).reshape(-1)
        live = rows.reshape(-1)
        flat, T = flat[live], T[live]
        if T.size:
            self._pending.append(_Block(t_end, flat.T @ flat, flat.T @ T, float(T @ T), T.size))

    def _commit(self, t_limit: float) -> None:
        while self._pending and self._pending[0].t <= t_limit:
            blk = self._pending.popleft()
            self._info.add(blk.S, blk.b, blk.tss, blk.rows, self._current_vars())

    # --- segments ----------------------------------------------------------------------------

    def _current_vars(self) -> tuple[int, ...]:
        return tuple(segs[-1].var for segs in self.segments)

    def _new_segment(self, k: int, t: float, first: bool = False) -> None:
        var = self._info.new_variable(k)
        self.segments[k].append(Segment(t, var))
        if not first:
            self.changes[k].append(t)
            self.history[k].append((t, math.nan, math.nan, True))
        self._x_cur, self._sigma_r = None, math.nan
        self._det = _Detector(np.zeros(self.N))
        live = [s for s in self.segments[k] if s.var >= 0]
        if len(live) > self.settings.max_segments:
            self._info.marginalize(live[0].var)
            live[0].var = -1

    def _close(self, k: int, t: float) -> None:
        self._solve()
        self.segments[k][-1].t_end = t

    def _solve(self) -> list[MassReading]:
        """The joint fit; each link's current segment's payload if the data identify it."""
        b = self._buf
        t_now = float(b.t[b.used - 1]) if b.used else 0.0
        sol = self._info.solve()
        out = []
        for k, segs in enumerate(self.segments):
            cur = segs[-1]
            for s in segs:
                if s.var >= 0:
                    s.kg, s.std_kg = sol.mass(s.var)
            since = t_now - cur.t_start
            ident = math.isfinite(cur.kg)
            reason = "" if ident else (sol.reason or "not yet excited (re-estimating)")
            out.append(MassReading(t_now, cur.kg if ident else math.nan,
                                   cur.std_kg if ident else math.nan, ident, since,
                                   len(segs) - 1, reason, self.links[k]))  # fmt: skip
        x = sol.x(self._current_vars())
        self._x_cur = x if x is not None and all(r.identifiable for r in out) else None
        floor = self.settings.min_residual_Nm * self.n * self.h
        self._sigma_r = max(math.sqrt(max(sol.var_T, 0.0)), floor) if math.isfinite(sol.var_T) else math.nan
        return out

    # --- change detection ----------------------------------------------------------------------

    def _detect(self, Ya: np.ndarray, calT: np.ndarray, tk: np.ndarray) -> np.ndarray:
        """Alarms from the residuals of this block's windows; returns the windows to leave
        out (those from an alarm on)."""
        s, det = self.settings, self._det
        if det.changing:
            return self._while_changing(Ya, calT, tk)
        youngest = max(segs[-1].t_start for segs in self.segments)
        armed = self._x_cur is not None and math.isfinite(self._sigma_r) and (tk[-1] - youngest) >= s.settle_s
        if not armed:
            det.prev_r = None
            return np.zeros(tk.size, dtype=bool)
        assert self._x_cur is not None
        r = (calT - Ya @ self._x_cur) / self._sigma_r
        det.ewma, mean = _ewma(det.ewma, r, self.h / s.shift_time_s)
        rough, rough_rows = self._roughness(r)
        shift = np.abs(mean)
        bad = (rough > s.z_rough) | (shift.max(axis=1) > s.z_shift)
        if not bad.any():
            return np.zeros(tk.size, dtype=bool)
        j = int(np.argmax(bad))
        excavation = bool(rough[j] > s.z_rough)
        row = int(rough_rows[j]) if excavation else int(np.argmax(shift[j]))
        self._alarm(float(tk[j]), excavation, row)
        out = np.zeros(r.shape[0], dtype=bool)
        out[j:] = True
        return out

    def _roughness(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """max over rows of |r(t) − r(t − Δt)| / √2 per window (0 where t − Δt is not in the
        recent residuals) and its row; keeps the last n residuals for the next block."""
        det, n = self._det, self.n
        prev = det.prev_r if det.prev_r is not None else np.full((n, r.shape[1]), np.nan)
        allr = np.concatenate([prev, r])
        d = np.nan_to_num(np.abs(allr[n:] - allr[:-n]) / math.sqrt(2.0), nan=0.0)
        det.prev_r = allr[-n:].copy()
        return d.max(axis=1), d.argmax(axis=1)

    def _links_of_row(self, row: int) -> tuple[int, ...]:
        return tuple(k for k in range(self.P) if self._rows_of[k][row]) or tuple(range(self.P))

    def _alarm(self, t: float, excavation: bool, row: int) -> None:
        """A change detected at t on ``row``: the pending windows (the transition) are
        discarded; the links that act on that row restart (after the excavation is over)."""
        links = self._links_of_row(row)
        self._pending.clear()
        for k in links:
            self._close(k, t - self.settings.pending_s)
        if excavation:
            self._sigma_alarm, self._x_alarm = self._sigma_r, self._x_cur
            self._det = _Detector(self._det.ewma, self._det.prev_r, True, math.nan, links)
        else:
            for k in links:
                self._new_segment(k, t)

    def _while_changing(self, Ya: np.ndarray, calT: np.ndarray, tk: np.ndarray) -> np.ndarray:
        """During excavation: leave every window out until the residual roughness (against
        the pre-change fit) has been quiet for ``quiet_s``; then start the new segments."""
        s, det = self.settings, self._det
        assert self._x_alarm is not None
        r = (calT - Ya @ self._x_alarm) / self._sigma_alarm
        loud = self._roughness(r)[0] > s.z_rough
        out = np.ones(r.shape[0], dtype=bool)
        for j in range(r.shape[0]):
            if loud[j]:
                det.quiet_since = math.nan
            elif math.isnan(det.quiet_since):
                det.quiet_since = float(tk[j])
            elif tk[j] - det.quiet_since >= s.quiet_s:
                for k in det.links:
                    self._new_segment(k, float(tk[j]))
                out[j + 1 :] = False
                return out
        return out


def _affected_rows(robot: RobotModel, model: PayloadModel) -> list[np.ndarray]:
    """Per payload link, the joints whose torque its parameters act on (the chain from the
    root to the body that carries it)."""
    out = []
    for b in model.bases:
        rows = np.zeros(robot.nv, dtype=bool)
        j = b.body
        while j > 0:
            rows[j - 1] = True
            j = int(robot.model.parents[j])
        out.append(rows)
    return out


def _ewma(y0: np.ndarray, x: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray]:
    """y_j = (1 − a) y_{j−1} + a x_j over the rows of x (vectorized): (last y, every y)."""
    m = x.shape[0]
    decay = (1.0 - a) ** np.arange(1, m + 1)
    y = decay[:, None] * (y0[None, :] + a * np.cumsum(x / decay[:, None], axis=0))
    return y[-1].copy(), y


def trips_from_segments(segments: list[Segment], min_trip_kg: float, link: str = "") -> list[Trip]:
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
            out.append(Trip(len(out) + 1, after.t_start, d, std, link))
    return out
