"""Online payload-mass tracking through dig–haul–dump cycles, per payload link.

:class:`MassTracker` is fed what the controller measures, sample by sample (``push``), and
answers :meth:`MassTracker.mass_estimate` for any payload link at any time: its mass now, its
standard deviation, whether the data identify it, and the time since its last change. It is
the ``physical`` estimator (:mod:`rassor_pin.estimation.physical`: θ = A z + c in the payloads'
acting coordinates and the friction, with torque-offset and drift columns) accumulated online,
with one change: each payload link's data are split into **segments** of constant payload.

Forget what changed, keep what did not. A dig or a dump changes one link's payload
coordinates z_l; the arm, the other links, the friction f and the torque-sensor offset and
drift β do not. Each segment of each link is a variable of its own; f and β are shared (with
the URDF's prior, :mod:`rassor_pin.estimation.prior`), so after a change the link's payload is
re-estimated from post-change data while everything else keeps its whole history. Each
window's normal equations (over x = [θ; β], x = M z + c̄ with M placing each link's segment)
are added to one information form over all the live variables
(:mod:`rassor_pin.estimation.tracker_state`). A closed segment older than
:attr:`TrackerSettings.max_segments` of its link is marginalized out (exact for the
quadratic), so the cost stays bounded over any number of trips.

Where segments start. With ``excavating`` flags (per link; a scenario's excavation intervals,
or a log's ``excavating`` columns), the rows of the joints that carry a flagged link are left
out of every window overlapping its interval, and the link's new segment starts where the
interval ends. Without flags, the intervals are **detected** from the roughness of the rigid
model's residuals (:mod:`rassor_pin.estimation.detection`): the detector raises an alarm a
few tens of milliseconds into a dig and, once it has seen ``off_span_s`` of rigid-body motion,
dates the end to the start of that span.

Each row (joint) of each window is left out (flagged, or a velocity reversal under the stack
policy), *held* while a detected excavation of a link it carries is under way (at its end,
the held rows after the dated end become the new segment's first data; an alarm drops the
pending rows of the link's joints), or *pending*, committed after
:attr:`TrackerSettings.pending_s`. Readings also use the pending rows older than the alarm's
latency.

Cov(z) = n σ_T² H⁺ (σ_T² = RSS / rows; windows overlap n-fold). Trips:
:mod:`rassor_pin.estimation.ledger`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from ..control.icl import StackPolicy, window_batch, window_samples
from ..dynamics.parameterization import Parameterization
from ..dynamics.regressor import Regressor
from ..model.robot import RobotModel
from .detection import CHUNK_S, DetectorSettings, Event, RoughnessDetector
from .ledger import Segment, Trip, drum_capacity, trips_from_segments
from .payload_model import PayloadModel
from .prior import per_kg, urdf_prior
from .tracker_state import Information, Solution

__all__ = ["MassReading", "MassTracker", "TrackerSettings"]

HOLD_MARGIN_S = 0.3
"""Held rows are kept this long beyond the quiet span and a window [s]."""
DETECT_STD_KG = 0.1
"""The detector's fit takes a payload's newest mass known to this σ [kg] (a first estimate
from a few windows can be wild)."""


@dataclass(frozen=True)
class TrackerSettings:
    """Tuning of :class:`MassTracker` (see the module docstring).

    Attributes:
        window: Δt of the ICL windows [s].
        block_s: Samples are processed in blocks of this duration [s] (vectorized).
        offsets: Estimate a constant torque offset per joint (shared by the segments).
        drift: Estimate a linear torque drift per joint (shared).
        detect: Detect excavation when no ``excavating`` flag is given.
        detector: The detector's spans and thresholds.
        chunk_s: The detector's chunk [s].
        pending_s: Delay before windows are committed [s] (longer than the alarm's latency).
        max_segments: Segments kept explicit per link; older closed ones are marginalized.
        min_trip_kg: Smallest dumped mass counted as a trip [kg] (and 3σ).
        min_residual_Nm: Floor of the detector's noise scale, as a mean torque [N·m]
            (without it a noise-free run would alarm on rounding-level model errors).
        capacity_kg: The drum's capacity [kg] for the ledger (``None``: from the URDF,
            :func:`rassor_pin.estimation.ledger.drum_capacity`).
        prior: Use the URDF's prior on the shared parameters.
    """

    window: float = 0.2
    block_s: float = 0.1
    offsets: bool = True
    drift: bool = True
    detect: bool = True
    detector: DetectorSettings = field(default_factory=DetectorSettings)
    chunk_s: float = CHUNK_S
    pending_s: float = 0.4
    max_segments: int = 4
    min_trip_kg: float = 0.05
    min_residual_Nm: float = 1e-3
    capacity_kg: float | None = None
    prior: bool = True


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
        excavating: Whether the link is being dug or dumped (flagged or detected).
    """

    t: float
    kg: float
    std_kg: float
    identifiable: bool
    since_change_s: float
    segment: int
    reason: str = ""
    link: str = ""
    excavating: bool = False


@dataclass
class _Block:
    """Per-row normal equations of some windows (rows: joints), with the segment variables
    current when they were taken and the span [t0, t1] of the windows."""

    t0: float
    t1: float
    S: np.ndarray  # (N, c, c)
    b: np.ndarray  # (N, c)
    tss: np.ndarray  # (N,)
    rows: np.ndarray  # (N,) windows per row
    vars: tuple[int, ...]

    def sums(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(S, b, tss) summed over the rows."""
        return self.S.sum(0), self.b.sum(0), float(self.tss.sum())

    def split(self, mask: np.ndarray) -> _Block:
        """The rows in ``mask`` as a block of their own, taken out of this one."""
        out = _Block(self.t0, self.t1, self.S * mask[:, None, None], self.b * mask[:, None],
                     self.tss * mask, self.rows * mask, self.vars)  # fmt: skip
        keep = ~mask
        self.S, self.b = self.S * keep[:, None, None], self.b * keep[:, None]
        self.tss, self.rows = self.tss * keep, self.rows * keep
        return out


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
    k0: int = 0  # absolute index of sample 0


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
        self.m = window_samples(s.chunk_s, self.h)
        N, P = robot.nv, len(self.model.links)
        self.N, self.P = N, P
        self.n_extra = N * (int(s.offsets) + int(s.drift))
        self.p = self.regressor.p
        cap = self.n + 1 + max(1, round(s.block_s * rate))
        p = self.p
        self._buf = _Buffer(
            np.zeros(cap), np.zeros((cap, N)), np.zeros((cap, N)), np.zeros((cap, N)),
            np.zeros((cap, P), dtype=bool), np.zeros((cap, N, p)), np.zeros((cap, N, p)),
        )  # fmt: skip
        self._rows_of = _affected_rows(robot, self.model)
        self._info = Information(self.model, self.n_extra, self.n)
        self._prior = urdf_prior(self.model, s.offsets, s.drift) if s.prior else None
        floor = s.min_residual_Nm * self.m * self.h
        det = DetectorSettings(**{**s.detector.__dict__, "noise_floor": floor})
        self._detector = RoughnessDetector(self._rows_of, self.m * self.h, det)
        self.capacity = [
            s.capacity_kg if s.capacity_kg is not None else drum_capacity(robot, link)
            for link in self.model.links
        ]
        self.segments: list[list[Segment]] = [[] for _ in range(P)]
        self.changes: list[list[float]] = [[] for _ in range(P)]
        self.history: list[list[tuple[float, float, float, bool]]] = [[] for _ in range(P)]
        self._pending: deque[_Block] = deque()
        self._held: list[_Block] = []
        self._flags_given = False
        self._excavating = np.zeros(P, dtype=bool)
        z0 = np.zeros(self.model.n_unknowns)
        if self._prior is not None:
            z0[self.model.n_payload :] = self._prior.mean[: 2 * N]
        self._x0 = np.concatenate([self.model.theta(z0), np.zeros(self.n_extra)])
        self._x_det: np.ndarray | None = None
        self._cache: list[MassReading] | None = None
        for k in range(P):
            self._new_segment(k, 0.0, first=True)

    @property
    def links(self) -> tuple[str, ...]:
        return self.model.links

    def _link(self, link: str | None) -> int:
        if link is None:
            return 0
        if link not in self.model.links:
            raise ValueError(
                f"{link!r} is not a tracked payload link; links: {list(self.model.links)}"
            )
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
        self._cache = None

    def mark_change(self, t: float, link: str | None = None) -> None:
        """A change of payload known to have happened at t [s] (every link if ``link`` is
        ``None``, e.g. a gap in a log)."""
        links = range(self.P) if link is None else [self._link(link)]
        self._pending.clear()
        self._held.clear()
        self._detector.restart()
        for k in links:
            self.segments[k][-1].t_end = t
            self._new_segment(k, t)
            self._excavating[k] = False

    # --- output ------------------------------------------------------------------------------

    def mass_estimate(self, link: str | None = None) -> MassReading:
        """The mass of ``link`` (default: the first payload link) now."""
        return self._solve()[self._link(link)]

    def trips(self, link: str | None = None) -> list[Trip]:
        """The dumps so far, of one link or (``None``) of every link, by time (the ledger:
        :mod:`rassor_pin.estimation.ledger`)."""
        self._solve()
        ks = range(self.P) if link is None else [self._link(link)]
        out = []
        for k in ks:
            out += trips_from_segments(
                self.segments[k], self.settings.min_trip_kg, self.links[k], self.capacity[k]
            )
        out.sort(key=lambda tr: tr.t_dump_s)
        return [replace(tr, trip=i + 1) for i, tr in enumerate(out)]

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
        b.k0 += b.used - keep
        b.used = b.carry = keep

    def _windows(self, first: int, used: int) -> None:
        """Every window ending in [first, used): events, routing, commits, a reading."""
        b = self._buf
        t = b.t[:used]
        if not b.rows_given:  # the carried samples' regressors are kept from the last block
            c = b.carry
            b.mom[c:used], b.y4[c:used] = self.regressor.momentum_y4_batch(
                b.q[c:used], b.dq[c:used]
            )
        P, Y4 = b.mom[:used], b.y4[:used]
        cols = self.param.coulomb_columns
        calY, calT, rev = window_batch(
            P, Y4, b.dq[:used], b.tau[1:used], self.n, self.h, first, cols
        )
        rows = rev == 0 if self.policy.skips_reversals else np.ones(calT.shape, dtype=bool)
        ks = np.arange(first, used)
        if self._flags_given:
            rows &= ~self._flagged_rows(ks, used)
            events = self._flag_events(ks)
        elif self.settings.detect:
            events = self._detected_events(P, Y4, first, used, ks)
        else:
            events = []
        self._route(self._augment(calY, t, ks, self.n), calT, rows, t, ks, events)
        t_end = float(t[used - 1])
        self._commit(t_end - self.settings.pending_s)
        horizon = t_end - self.settings.detector.off_span_s - self.settings.window
        self._held = [blk for blk in self._held if blk.t1 >= horizon - HOLD_MARGIN_S]
        for k, r in enumerate(self._solve()):
            self.history[k].append((t_end, r.kg, r.std_kg, False))

    def _augment(self, calY: np.ndarray, t: np.ndarray, ks: np.ndarray, n: int) -> np.ndarray:
        """[𝒴 | offset columns (Δt on its row) | drift columns (∫σ dσ on its row)] of windows
        of n periods ending at samples ks."""
        cols = [calY]
        N, m = self.N, calY.shape[0]
        if self.settings.offsets:
            cols.append(np.broadcast_to(np.eye(N) * (n * self.h), (m, N, N)))
        if self.settings.drift:
            ct = np.concatenate([[0.0], np.cumsum(t)])
            tint = self.h * (ct[ks + 1] - ct[ks + 1 - n])
            cols.append(np.eye(N)[None] * tint[:, None, None])
        return np.concatenate(cols, axis=2)

    # --- where segments start ------------------------------------------------------------------

    def _flagged_rows(self, ks: np.ndarray, used: int) -> np.ndarray:
        """(m, N): rows of windows that overlap a flagged sample of a link that acts on them."""
        out = np.zeros((ks.size, self.N), dtype=bool)
        c = np.concatenate(
            [np.zeros((1, self.P), np.int64), np.cumsum(self._buf.flag[:used], axis=0)]
        )
        hit = (c[ks + 1] - c[ks - self.n]) > 0  # (m, P)
        for k in range(self.P):
            out |= hit[:, k, None] & self._rows_of[k][None, :]
        return out

    def _flag_events(self, ks: np.ndarray) -> list[tuple[int, Event]]:
        """(window index, event): a link's interval starts with its first window that holds a
        flagged sample and ends (dated to its first clean sample) with the first that holds
        none."""
        b, out = self._buf, []
        c = np.concatenate([np.zeros((1, self.P), np.int64), np.cumsum(b.flag, axis=0)])
        for k in range(self.P):
            now = (c[ks + 1, k] - c[ks - self.n, k]) > 0
            was = np.concatenate([[self._excavating[k]], now[:-1]])
            for j in np.flatnonzero(now != was):
                start = bool(now[j])
                t = b.t[ks[j]] if start else b.t[ks[j] - self.n]
                out.append((int(j), Event(k, start, float(t), float(b.t[ks[j]]))))
            self._excavating[k] = bool(now[-1]) if now.size else self._excavating[k]
        return sorted(out, key=lambda e: e[0])

    def _detected_events(
        self, P: np.ndarray, Y4: np.ndarray, first: int, used: int, ks: np.ndarray
    ) -> list[tuple[int, Event]]:
        """(window index, event) of the detector over the chunks ending in [first, used)."""
        b, m = self._buf, self.m
        ends = np.arange(first, used)
        ends = ends[(b.k0 + ends) % m == 0]
        if ends.size == 0:
            return []
        dq, t = b.dq[:used], b.t[:used]
        cols = self.param.coulomb_columns
        cY, cT, rev = window_batch(P, Y4, dq, b.tau[1:used], m, self.h, first, cols)
        sel = ends - first
        Ya = self._augment(cY[sel], t, ends, m)
        x = self._x_det if self._x_det is not None else self._x0
        amb = np.concatenate([np.zeros((1, self.N)), np.cumsum(self._detector.ambiguous(dq), 0)])
        clean = (rev[sel] == 0) & (amb[ends + 1] - amb[ends + 1 - m] == 0)
        sign = np.sign(dq[ends]) * clean
        events = self._detector.update(t[ends], Ya, cT[sel], sign, x)
        return [(int(np.searchsorted(t[ks], ev.declared, side="right")), ev) for ev in events]

    # --- routing -------------------------------------------------------------------------------

    def _route(
        self,
        Ya: np.ndarray,
        calT: np.ndarray,
        rows: np.ndarray,
        t: np.ndarray,
        ks: np.ndarray,
        events: list[tuple[int, Event]],
    ) -> None:
        """Windows between events into pending and held blocks; each event applied."""
        j0 = 0
        for j, ev in [*events, (ks.size, None)]:
            if j > j0:
                sl = slice(j0, j)
                held = np.zeros(self.N, dtype=bool)
                if not self._flags_given:
                    for k in np.flatnonzero(self._excavating):
                        held |= self._rows_of[k]
                blk = self._block(Ya[sl], calT[sl], rows[sl], t, ks[sl])
                if held.any():
                    self._held.append(blk.split(held))
                self._pending.append(blk)
            j0 = max(j0, j)
            if ev is not None:
                self._apply(ev)

    def _block(
        self, Ya: np.ndarray, calT: np.ndarray, rows: np.ndarray, t: np.ndarray, ks: np.ndarray
    ) -> _Block:
        w = rows.astype(float)
        Yw = Ya * w[:, :, None]
        return _Block(
            float(t[ks[0] - self.n]), float(t[ks[-1]]),
            np.einsum("kja,kjb->jab", Yw, Ya), np.einsum("kja,kj->ja", Yw, calT),
            np.einsum("kj,kj->j", w * calT, calT), rows.sum(axis=0), self._current_vars(),
        )  # fmt: skip

    def _apply(self, ev: Event) -> None:
        """An interval of link ev.link starts (its segment closes; a detected start drops the
        pending rows of its joints) or ends (a new segment, fed the held rows after it)."""
        k, rows = ev.link, self._rows_of[ev.link]
        if ev.start:
            self.segments[k][-1].t_end = ev.t
            self._excavating[k] = True
            if not self._flags_given:
                for blk in self._pending:
                    blk.split(rows)
            return
        self._new_segment(k, ev.t)
        self._excavating[k] = False
        if self._flags_given:
            return
        busy = np.zeros(self.N, dtype=bool)
        for j in np.flatnonzero(self._excavating):
            busy |= self._rows_of[j]
        free = rows & ~busy
        for blk in self._held:
            part = blk.split(free)
            if blk.t0 >= ev.t:
                part.vars = self._current_vars()
                self._pending.append(part)
        self._pending = deque(sorted(self._pending, key=lambda blk: blk.t1))

    def _commit(self, t_limit: float) -> None:
        while self._pending and self._pending[0].t1 <= t_limit:
            blk = self._pending.popleft()
            if all(v in self._info.vars for v in blk.vars) and blk.rows.any():
                self._info.add(*blk.sums(), int(blk.rows.sum()), blk.vars)
            self._cache = None

    # --- segments ----------------------------------------------------------------------------

    def _current_vars(self) -> tuple[int, ...]:
        return tuple(segs[-1].var for segs in self.segments)

    def _detector_fit(self, sol: Solution) -> np.ndarray | None:
        """The fit the detector judges chunks by: the shared parameters estimated, each
        payload the URDF's shape at its newest well-known mass (a young segment leaves some
        payload coordinates wild, and their error follows the motion; a wrong mass of the
        right shape errs smoothly, which the detector ignores)."""
        if sol.reason:
            return None
        z = np.zeros(self.model.n_unknowns)
        for k, (segs, basis) in enumerate(zip(self.segments, self.model.bases, strict=True)):
            kg = next((s.kg for s in reversed(segs) if s.std_kg <= DETECT_STD_KG), 0.0)
            z[self.model.payload_slice(k)] = basis.coordinates(per_kg(basis) * kg)
        shared = sol.z[self._info.shared_start :]
        z[self.model.n_payload :] = shared[: 2 * self.N]
        return np.concatenate([self.model.theta(z), shared[2 * self.N :]])

    def _new_segment(self, k: int, t: float, first: bool = False) -> None:
        var = self._info.new_variable(k)
        self.segments[k].append(Segment(t, var))
        if not first:
            self.changes[k].append(t)
            self.history[k].append((t, math.nan, math.nan, True))
        self._cache = None
        live = [s for s in self.segments[k] if s.var >= 0]
        if len(live) > self.settings.max_segments:
            self._info.marginalize(live[0].var)
            live[0].var = -1

    def _solve(self) -> list[MassReading]:
        """The joint fit (committed and settled pending rows); each link's current segment's
        payload if the data identify it."""
        b = self._buf
        t_now = float(b.t[b.used - 1]) if b.used else 0.0
        if self._cache is not None and self._cache[0].t == t_now:
            return self._cache
        guard = t_now - self.settings.detector.on_span_s - self.settings.chunk_s
        settled = [blk for blk in self._pending if blk.t1 <= guard or self._flags_given]
        extra = tuple(
            (*self._info.increments(*blk.sums(), blk.vars), int(blk.rows.sum()))
            for blk in settled
            if blk.rows.any() and all(v in self._info.vars for v in blk.vars)
        )
        sol = self._info.solve(extra, self._prior)
        out = []
        for k, segs in enumerate(self.segments):
            prev = None
            for s in segs:
                if s.var >= 0:
                    s.kg, s.std_kg = sol.mass(s.var)
                    if prev is not None and prev.var >= 0:
                        c = sol.mass_cov(prev.var, s.var)
                        v = prev.std_kg**2 + s.std_kg**2 - 2.0 * c
                        s.diff_std = math.sqrt(max(v, 0.0)) if math.isfinite(v) else math.nan
                prev = s
            out.append(self._reading(k, t_now, sol.reason))
        self._x_det = self._detector_fit(sol)
        self._cache = out
        return out

    def _reading(self, k: int, t_now: float, reason: str) -> MassReading:
        segs = self.segments[k]
        cur = segs[-1]
        ident = math.isfinite(cur.kg)
        why = "" if ident else (reason or "not yet excited (re-estimating)")
        return MassReading(
            t_now, cur.kg if ident else math.nan, cur.std_kg if ident else math.nan, ident,
            t_now - cur.t_start, len(segs) - 1, why, self.links[k], bool(self._excavating[k]),
        )  # fmt: skip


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
