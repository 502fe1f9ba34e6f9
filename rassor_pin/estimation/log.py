"""Payload masses from a logged run of any robot: the ICL replay and the batch least squares.

:func:`estimate_log` makes one pass over a log (:func:`rassor_pin.io.log_reading.read_log`)
and forms, at every sample t_k after the first window of each segment, the paper's integral
data (eqs 18–25) with the log's torque as the applied torque (zero-order hold)::

    𝒴_k = Y3(q_k, q̇_k, q_{k−n}, q̇_{k−n}) + ∫ Y4 dσ,    𝒯_k = ∫ τ dσ    over [t_k − Δt, t_k],

in the robot's parameterization (the paper's θ for its arm, base parameters otherwise). With
these it computes two estimates of θ:

* **ICL replay** (``theta_icl``): the update law (26) run through
  :class:`~rassor_pin.control.icl.ICLEstimator`, sample by sample, from θ̂(0) = 0 with the
  gains and stack policy given (the robot's defaults). Its gradient term Γ Y2ᵀ r needs the
  desired trajectory q_d(t), which a log does not record: the replay uses the ICL term alone.
* **batch least squares** (``theta_ls``): θ_LS = argmin Σᵢ ‖𝒯ᵢ − 𝒴ᵢ θ‖² over the same windows
  (those the stack policy takes: windows containing a velocity reversal leave out that
  joint's row by default), by a streaming QR factorization of the stacked [𝒴 | 𝒯].

Uncertainty, honestly. The textbook covariance σ² S⁻¹ with σ² = RSS / (rows − p)
(``theta_cov_naive``) treats the windows as independent. They are not: consecutive windows
overlap by n − 1 of their n = Δt/h periods, so a noise sample enters n windows and the naive
covariance is too small by a factor of about n in variance. ``theta_cov`` is the larger, in the
metric of S, of the overlap-inflated n σ² S⁻¹ and a batch-means sandwich (windows grouped into
batches of :data:`~rassor_pin.estimation.log_report.BATCH_WINDOWS` Δt, nearly uncorrelated),
which also covers noise that is coloured or not uniform. None of this covers systematic errors
(they do not average out). The payload masses (:mod:`rassor_pin.estimation.physical`, per
payload link) get the stack S, b themselves — with a torque-offset column per joint, and on
logs without rate columns the velocity-free windows of
:func:`~rassor_pin.estimation.windows.log_stack`
— and derive their own uncertainty.

Memory is O(window + chunk) beyond the log's columns: the regressors are computed in chunks,
and the sums, a (p + 1)² QR factor and decimated histories are all that is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..control.gains import Gains
from ..control.gains_scaling import default_gains
from ..control.icl import (
    ICLEstimator,
    StackData,
    StackPolicy,
    excitation_time,
    is_excited,
    mask_reversals,
    window_batch,
)
from ..dynamics.parameterization import Parameterization
from ..dynamics.regressor import Regressor
from ..model.robot import RobotModel
from . import log_report as lr
from . import plausibility
from .estimators import DEFAULT_ESTIMATOR, estimate_all, project
from .log_estimate import LogEstimate
from .payload_model import PayloadModel
from .physical import MassEstimate, not_identifiable, physical_masses
from .windows import offset_columns

__all__ = ["LogEstimate", "SampledLog", "estimate_log"]

CHUNK = 8192
"""Samples per vectorized chunk."""
BLOCK_S = 0.1
"""Time between history records and QR updates [s]."""
MAX_HISTORY = 2000
"""Largest number of history records kept (older ones are thinned by halves)."""
MAX_RESIDUALS = 20000
"""Largest number of non-overlapping windows kept for the residual figure (thinned by halves)."""


class SampledLog(Protocol):
    """What an estimate needs of a log: uniformly sampled segments in SI units (a
    :class:`rassor_pin.io.log_format.RobotLog` is one)."""

    @property
    def path(self) -> Path | None: ...
    @property
    def t(self) -> np.ndarray: ...  # sample times [s], (n,)
    @property
    def q(self) -> np.ndarray: ...  # joint coordinates, (n, N)
    @property
    def dq(self) -> np.ndarray: ...  # joint rates, (n, N)
    @property
    def tau(self) -> np.ndarray: ...  # torque applied over [t_k, t_{k+1}), (n, N)
    @property
    def dt(self) -> float: ...  # sample period [s]
    @property
    def segments(self) -> tuple[tuple[int, int], ...]: ...  # [start, stop) rows
    @property
    def duration(self) -> float: ...  # time covered by the segments [s]
    @property
    def velocity_source(self) -> str: ...  # "log" (rate columns) or how q̇ was estimated
    @property
    def notes(self) -> tuple[str, ...]: ...
    @property
    def warnings(self) -> tuple[str, ...]: ...


def _residual_record(t: float, Yi: np.ndarray, Ti: np.ndarray, ind: bool) -> tuple[Any, ...]:
    """One window kept for the residual figure: (t, 𝒴, 𝒯, independent)."""
    return t, Yi.copy(), Ti.copy(), bool(ind)


class _Thinned:
    """Keeps every ``stride``-th offered record, halving when ``limit`` is reached."""

    def __init__(self, limit: int) -> None:
        self.limit, self.stride, self.count = limit, 1, 0
        self.items: list[Any] = []

    def offer_lazy(self, make: Callable[[], Any]) -> None:
        """Keep the record ``make()`` builds if the thinning keeps this offer."""
        if self.count % self.stride == 0:
            self.items.append(make())
            if len(self.items) >= self.limit:
                self.items = self.items[::2]
                self.stride *= 2
        self.count += 1


@dataclass(frozen=True)
class _Setup:
    """The fixed quantities of a log estimate."""

    n: int  # periods per window
    win: float  # Δt [s]
    h: float  # sample period [s]
    weight: float  # weight of each stack point
    policy: StackPolicy
    reg: Regressor
    model: PayloadModel
    notes: list[str]
    warns: list[str]


def estimate_log(
    log: SampledLog,
    robot: RobotModel,
    *,
    window: float | None = None,
    gains: Gains | None = None,
    parameterization: Parameterization | None = None,
    run_icl: bool = True,
    tau_offsets: bool = True,
    progress: Callable[[int], None] | None = None,
) -> LogEstimate:
    """Replay the ICL estimator and solve the batch least squares on a log, then every payload
    link's mass.

    A pipeline of named steps: :func:`_setup` (window, regressor, limit and torque-scale
    checks), :class:`_Accumulator` (the windows of every segment, chunk by chunk) and
    :func:`_finish` (covariance, conditioning, verdict, masses, notes).

    Args:
        log: The log (its joint count must be the robot's).
        robot: The robot (its URDF, gravity, payload links and ``q_offset``).
        window: Δt [s] (default: ``gains.window``); rounded to whole sample periods.
        gains: Γ, k_icl and the stack policy of the ICL replay (the robot's defaults).
        parameterization: θ's columns (the robot's default).
        run_icl: Also run the (slower, sample-by-sample) ICL replay.
        tau_offsets: Fit a constant torque offset per joint with the masses.
        progress: Called with the number of samples done.
    """
    setup = _setup(log, robot, gains, window, parameterization)
    gains = gains or default_gains(setup.reg, 1.0 / setup.h)
    acc = _Accumulator(setup, gains, log, run_icl, tau_offsets)
    done = 0
    for seg, (a, b) in enumerate(log.segments):
        acc.start_segment()
        for c0 in range(a, b, CHUNK):
            c1 = min(b, c0 + CHUNK)
            acc.chunk(seg, a, c0, c1)
            done += c1 - c0
            if progress is not None:
                progress(done)
    return _finish(log, robot, gains, setup, acc, tau_offsets)


def _setup(
    log: SampledLog,
    robot: RobotModel,
    gains: Gains | None,
    window: float | None,
    parameterization: Parameterization | None,
) -> _Setup:
    """Window length, point weight, regressor; notes on rounding and limits; the torques'
    scale checked against the URDF (:func:`plausibility.check_torque_scale`)."""
    if np.asarray(log.q).shape[1] != robot.nv:
        raise ValueError(
            f"the log has {np.asarray(log.q).shape[1]} joints, {robot.name} {robot.nv}"
        )
    h = float(log.dt)
    want = float(window if window is not None else (gains.window if gains is not None else 0.2))
    if not (want > 0 and math.isfinite(want)):
        raise ValueError(f"window = {want!r} s must be > 0")
    n = max(1, int(round(want / h)))
    win = n * h
    notes: list[str] = list(log.notes)
    if abs(win - want) > 1e-9 * want:
        notes.append(f"window Δt = {want:g} s rounded to {n} samples = {win:.6g} s")
    _check_limits(log, robot, notes)
    plausibility.check_torque_scale(
        log.tau,
        robot.effort_limit,
        plausibility.gravity_torque(log.q, robot),
        joint_units=[j.unit for j in robot.joints],
        path=log.path,
    )
    reg = Regressor(robot, parameterization)
    policy = gains.policy if gains is not None else StackPolicy()
    return _Setup(
        n, win, h, policy.weight(h), policy, reg, PayloadModel(reg), notes, list(log.warnings)
    )


def _check_limits(log: SampledLog, robot: RobotModel, notes: list[str]) -> None:
    lower, upper = robot.position_limits
    margin = 0.05  # rad or m
    for j, unit in enumerate(robot.joint_units):
        lo_q, hi_q = float(log.q[:, j].min()), float(log.q[:, j].max())
        if lo_q < lower[j] - margin or hi_q > upper[j] + margin:
            notes.append(
                f"q{j + 1} spans [{lo_q:.4g}, {hi_q:.4g}] {unit}, outside the URDF's joint limits "
                f"[{lower[j]:.4g}, {upper[j]:.4g}] {unit}: the wrong URDF, a zero offset, or "
                "degrees?"
            )
        vmax, vlim = float(np.abs(log.dq[:, j]).max()), float(robot.velocity_limit[j])
        if vlim > 0 and vmax > 1.5 * vlim:
            notes.append(
                f"|q̇{j + 1}| reaches {vmax:.4g} {unit}/s, above 1.5 × the URDF's velocity limit "
                f"{vlim:g} {unit}/s: degrees/s, or the wrong URDF?"
            )


@dataclass
class _Windows:
    """The windows of one chunk: sample index of each window end, 𝒴, 𝒯, rows kept and
    windows with a row kept (the stack policy's reversal filter)."""

    ks: np.ndarray
    calY: np.ndarray
    calT: np.ndarray
    rows: np.ndarray
    sel: np.ndarray


class _Accumulator:
    """Everything accumulated over the windows of a log (see :func:`estimate_log`)."""

    def __init__(
        self, setup: _Setup, gains: Gains, log: SampledLog, run_icl: bool, tau_offsets: bool
    ) -> None:
        self.setup, self.log = setup, log
        N, p = setup.reg.n, setup.reg.p
        self.N, self.p = N, p
        self.n_extra = N if tau_offsets else 0
        self.ls = lr.StreamLS(p, self.n_extra)
        self.batches: dict[tuple[int, int], list[Any]] = {}  # (segment, batch) → [Σ u, Σ A]
        self.n_indep = self.skipped = 0
        self.excitation: float | None = None
        self.S_theta = np.zeros((p, p))  # unweighted Σ 𝒴ᵀ𝒴 of the windows used
        self.est: ICLEstimator | None = None
        if run_icl:
            self.est = ICLEstimator(
                gains.gamma_matrix(p),
                gains.k_icl,
                setup.win,
                setup.h,
                setup.policy,
                np.zeros(p),
                True,
                N,
                setup.reg.param.coulomb_columns,
            )
        n = setup.n
        self.block = max(1, int(round(max(BLOCK_S, log.duration / MAX_HISTORY) / setup.h)))
        stride = max(1, n // 10)  # residual figure: windows every Δt/10
        self.plot_stride = stride if n % stride == 0 else 1
        self.hist, self.resid = _Thinned(MAX_HISTORY), _Thinned(MAX_RESIDUALS)
        self._zero_grad, self._zero_tau = np.zeros(p), np.zeros(N)

    def start_segment(self) -> None:
        """A new contiguous segment: the ICL replay's window starts empty."""
        if self.est is not None:
            self.est.reset_window()

    def chunk(self, seg: int, a: int, c0: int, c1: int) -> None:
        """Samples c0 … c1 − 1 of the segment starting at row a."""
        n = self.setup.n
        lo = max(a, c0 - n)
        P, Y4 = self.setup.reg.momentum_y4_batch(self.log.q[lo:c1], self.log.dq[lo:c1])
        w = self._windows(P, Y4, lo, a, c0, c1)
        indep = w.sel & ((w.ks - a - n) % n == 0)
        shown = w.sel & ((w.ks - a - n) % self.plot_stride == 0)
        self.skipped += int(w.ks.size - w.sel.sum())
        for s0 in range(c0, c1, self.block):
            s1 = min(c1, s0 + self.block)
            m = (w.ks >= s0) & (w.ks < s1)
            self._fit_block(w, m & w.sel, seg, a)
            self.n_indep += int(np.count_nonzero(m & indep))
            sel = m & shown
            for k, Yi, Ti, ind in zip(w.ks[sel], w.calY[sel], w.calT[sel], indep[sel], strict=True):
                self.resid.offer_lazy(partial(_residual_record, float(self.log.t[k]), Yi, Ti, ind))
            if self.est is not None:
                self._replay(P, Y4, lo, a, s0, s1)
            self.hist.offer_lazy(self._record_maker(s1))

    def _windows(
        self, P: np.ndarray, Y4: np.ndarray, lo: int, a: int, c0: int, c1: int
    ) -> _Windows:
        """The chunk's windows ending at t > Δt after the segment's start (eq. 19)."""
        n, h, N, p = self.setup.n, self.setup.h, self.N, self.p
        first = max(c0, a + n + 1)  # first sample whose window lies in the segment
        if first >= c1:
            e2 = np.zeros((0, N), dtype=bool)
            return _Windows(np.zeros(0, np.int64), np.zeros((0, N, p)), e2 * 0.0, e2, e2[:, 0])
        cols = self.setup.reg.param.coulomb_columns
        calY, calT, rev = window_batch(
            P, Y4, self.log.dq[lo:c1], self.log.tau[lo : c1 - 1], n, h, first - lo, cols
        )
        if self.setup.policy.skips_reversals:
            calY, calT, rows, sel = mask_reversals(calY, calT, rev)
        else:
            rows, sel = np.ones(calT.shape, dtype=bool), np.ones(calT.shape[0], dtype=bool)
        return _Windows(np.arange(first, c1), calY, calT, rows, sel)

    def _fit_block(self, w: _Windows, ms: np.ndarray, seg: int, a: int) -> None:
        """Add the block's selected windows to the least squares, the covariance batches and
        the stack's excitation watch."""
        Yb, Tb = w.calY[ms], w.calT[ms]
        if not Yb.shape[0]:
            return
        s = self.setup
        ex = (np.eye(self.N) * s.win)[None] * w.rows[ms][:, :, None] if self.n_extra else None
        self.ls.add(Yb, Tb, ex)
        G = np.einsum("pri,prj->pij", Yb, Yb)
        u = np.einsum("pri,pr->pi", Yb, Tb)
        bid = (w.ks[ms] - a - s.n) // (lr.BATCH_WINDOWS * s.n)
        for j in np.unique(bid):
            sel_b = bid == j
            acc = self.batches.setdefault((seg, int(j)), [np.zeros(self.p), 0.0])
            acc[0] = acc[0] + u[sel_b].sum(axis=0)
            acc[1] = acc[1] + G[sel_b].sum(axis=0)
        if self.excitation is None:
            cum = self.S_theta + np.cumsum(G, axis=0)
            if is_excited(s.weight * cum[-1], s.policy.lambda_stop):
                lam = np.linalg.eigvalsh(s.weight * cum)[:, 0]
                self.excitation = excitation_time(self.log.t[w.ks[ms]], lam, s.policy.lambda_stop)
        self.S_theta += G.sum(axis=0)

    def _replay(self, P: np.ndarray, Y4: np.ndarray, lo: int, a: int, s0: int, s1: int) -> None:
        """The ICL update law (26), sample by sample, without its tracking term."""
        assert self.est is not None
        log = self.log
        dq_c = np.array(log.dq[s0:s1], dtype=float)  # writable, contiguous (one specialization)
        tau_c = np.array(log.tau[max(s0 - 1, 0) : s1], dtype=float)
        off = 1 if s0 > 0 else 0
        upd = self.est.update
        for k in range(s0, s1):
            j = k - lo
            tau_prev = tau_c[k - s0 - 1 + off] if k > a else self._zero_tau
            upd(float(log.t[k]), P[j], Y4[j], dq_c[k - s0], tau_prev, self._zero_grad)

    def _record_maker(self, s1: int) -> Callable[[], tuple[Any, ...]]:
        """A history record at sample s1 − 1, built only if the thinning keeps it."""
        S_theta = self.S_theta.copy()
        ls, est, weight = self.ls, self.est, self.setup.weight

        def record() -> tuple[Any, ...]:
            return (
                float(self.log.t[s1 - 1]),
                ls.solve()[0] if ls.points >= self.p else np.full(self.p, np.nan),
                None if est is None else est.theta_hat.copy(),
                weight * float(np.linalg.eigvalsh(S_theta)[0]),
                S_theta,
            )

        return record


def _payload_stack(
    log: SampledLog,
    robot: RobotModel,
    gains: Gains,
    setup: _Setup,
    acc: _Accumulator,
    tau_offsets: bool,
) -> tuple[StackData, list[str], StackData]:
    """(the stack the payload estimators see, notes, the least squares' own windows). With
    rate columns: of the log's windows of Δt and of one period, the one whose masses have the
    smaller variance (:func:`~rassor_pin.estimation.windows.least_variance`; both with their
    noise data, so σ and the Cramér–Rao bound); without them, the velocity-free Hann-weighted
    windows of :func:`~rassor_pin.estimation.windows.log_stack` (the least squares' windows if
    no segment is long enough)."""
    extra = offset_columns(acc.N) if tau_offsets else ()
    ls = acc.ls
    plain = StackData(
        ls.S.copy(), ls.b.copy(), ls.points, extra, ls.tss, 1.0, float(setup.n), ls.rows
    )
    from .windows import least_variance, log_stack

    if log.velocity_source == "log":  # the windows with their noise data: σ and the bound
        kw: dict[str, Any] = {"offsets": tau_offsets, "regressor": setup.reg}
        try:
            stacks = [
                log_stack(log, robot, gains, window_s=w, velocity="measured", **kw)
                for w in (setup.win, float(log.dt))
            ]
        except ValueError:
            return plain, [], plain
        return least_variance(setup.model, stacks), [], plain

    try:
        st = log_stack(log, robot, gains, offsets=tau_offsets, regressor=setup.reg)
    except ValueError as exc:
        return plain, [f"velocity-free stack not used ({exc}); windows on estimated rates"], plain
    return (
        st,
        [
            "no rate columns: the mass estimators use velocity-free Hann-weighted windows "
            f"(windows.log_stack, {st.points} windows; rates only in the Coriolis and Coulomb "
            "terms, from a zero-phase Savitzky–Golay fit of q)"
        ],
        plain,
    )


def _masses(
    acc: _Accumulator, setup: _Setup, cv: lr.Covariance, stack: StackData, v: lr.Verdict
) -> tuple[dict[str, MassEstimate], dict[str, MassEstimate], dict[str, MassEstimate]]:
    """(payloads, estimators of the first link, payloads of the ICL replay), unjudged."""
    model = setup.model
    if not model.links:
        return {}, {}, {}
    if not v.fit_ok:
        payloads = {
            link: not_identifiable(DEFAULT_ESTIMATOR, v.reason or "?", link) for link in model.links
        }
        return payloads, dict(payloads), {}
    payloads = physical_masses(model, stack)
    estimators = estimate_all(cv.theta, model, stack=stack, theta_cov=cv.cov)
    icl: dict[str, MassEstimate] = {}
    if acc.est is not None:
        z, _ = project(model, acc.est.theta_hat.copy(), stack.theta_block().S)
        for k, link in enumerate(model.links):
            kg = float(model.mass_rows()[k] @ z)
            icl[link] = MassEstimate(
                DEFAULT_ESTIMATOR, kg, math.nan, bool(np.isfinite(kg)), link=link
            )
    return payloads, estimators, icl


def _finish(
    log: SampledLog,
    robot: RobotModel,
    gains: Gains,
    setup: _Setup,
    acc: _Accumulator,
    tau_offsets: bool,
) -> LogEstimate:
    """The estimate from everything accumulated."""
    names = setup.reg.param.names
    cv = lr.covariance(acc.ls, acc.batches, setup.n)
    cond, cond_raw, weakest = lr.conditioning(acc.ls, names)
    stack, stack_note, windows = _payload_stack(log, robot, gains, setup, acc, tau_offsets)
    v = lr.verdict(log, robot, setup.reg, setup.win, acc.ls, stack, cv, cond, weakest, setup.model)
    theta = cv.theta if cv.ok else np.full(acc.p, np.nan)
    payloads, estimators, icl = _masses(acc, setup, cv, stack, v)
    payloads, warns = lr.judge_masses(payloads, v, robot)
    first = setup.model.links[0] if setup.model.links else None
    estimators, _ = lr.judge_masses(estimators, v, robot, first)
    residuals, r_rms = lr.residuals(acc, theta, setup.win)
    notes = setup.notes + lr.method_notes(setup, acc, cv, gains, tau_offsets) + stack_note
    return LogEstimate(
        theta_ls=theta,
        theta_cov=cv.cov,
        theta_cov_naive=cv.cov_naive,
        theta_icl=None if acc.est is None else acc.est.theta_hat.copy(),
        param=setup.reg.param,
        payloads=payloads,
        estimators=estimators,
        payloads_icl=icl,
        identifiable=v.identifiable,
        advice=v.advice,
        lambda_min=setup.weight * float(np.linalg.eigvalsh(acc.S_theta)[0]),
        lambda_min_icl_stack=None if acc.est is None else float(acc.est.stack.lambda_min()),
        excitation_time=acc.excitation,
        condition_number=cond,
        condition_number_raw=cond_raw,
        samples_used=int(sum(b - a for a, b in log.segments)),
        windows_used=acc.ls.points,
        windows_skipped=acc.skipped,
        windows_independent=acc.n_indep,
        batches=cv.batches,
        covariance_method=cv.method,
        residual_rms_Nm=r_rms,
        window=setup.win,
        dt=setup.h,
        duration=log.duration,
        gains=gains,
        stack=stack,
        windows=windows,
        history=lr.histories(acc, setup.model),
        residuals=residuals,
        notes=tuple(notes),
        warnings=tuple(setup.warns) + v.warnings + warns,
        log_path=log.path,
        urdf=robot.urdf_path,
        gravity=robot.gravity,
        joints=robot.joint_names,
        consistency=lr.consistency(setup.model, stack)
        if v.fit_ok and setup.model.links
        else (math.nan, math.nan),
    )
