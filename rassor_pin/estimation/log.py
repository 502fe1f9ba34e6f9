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
logs without rate columns the velocity-free windows of :func:`~rassor_pin.estimation.windows.log_stack`
— and derive their own uncertainty.

Memory is O(window + chunk) beyond the log's columns: the regressors are computed in chunks,
and the sums, a (p + 1)² QR factor and decimated histories are all that is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..control.gains import Gains
from ..control.gains_scaling import default_gains
from ..control.icl import ICLEstimator, StackData, StackPolicy, excitation_time, is_excited, mask_reversals, window_batch
from ..dynamics.parameterization import Parameterization
from ..dynamics.regressor import Regressor
from ..model.robot import RobotModel
from ..params import format_with_std, unit_text
from . import log_report as lr
from . import plausibility
from .estimators import DEFAULT_ESTIMATOR, estimate_all, physical_series, project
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


@dataclass(frozen=True, eq=False)
class LogEstimate:
    """What :func:`estimate_log` found (SI units).

    Attributes:
        theta_ls: Batch least-squares θ̂, shape (p,) (NaN if not identifiable).
        theta_cov: Its covariance (overlap-corrected, module docstring).
        theta_cov_naive: σ² S⁻¹ treating the overlapping windows as independent (too small).
        theta_icl: θ̂ of the ICL replay at the end (``None`` if not run).
        param: The parameterization of θ.
        payloads: The default estimator's mass of every payload link (judged).
        estimators: Every estimator that applies, for the first payload link (judged).
        payloads_icl: The default estimator on θ̂_ICL per link (``{}`` if not run).
        identifiable: Whether the log determines the masses.
        advice: What motion would help (empty if well excited).
        lambda_min: λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ} over the windows used, w the policy's weight.
        excitation_time: Log time at which λ_min reached the policy's ``lambda_stop`` [s].
        condition_number, condition_number_raw: Of the stacked 𝒴 (columns scaled; raw).
        residual_rms_Nm: RMS of (𝒯 − 𝒴θ_LS)/Δt per joint on the independent windows.
        stack: The normal equations the masses come from (over [θ | nuisance columns]).
        history: Columns ``t`` [s], ``m_ls``, ``m_icl`` (n_records, P) [kg], ``lambda_min``.
        residuals: Columns ``t`` [s], ``r`` (m, N) [N·m·s] (𝒯 − 𝒴θ_LS) every Δt/10.
    """

    theta_ls: np.ndarray
    theta_cov: np.ndarray
    theta_cov_naive: np.ndarray
    theta_icl: np.ndarray | None
    param: Parameterization
    payloads: dict[str, MassEstimate]
    estimators: dict[str, MassEstimate]
    payloads_icl: dict[str, MassEstimate]
    identifiable: bool
    advice: str
    lambda_min: float
    lambda_min_icl_stack: float | None
    excitation_time: float | None
    condition_number: float
    condition_number_raw: float
    samples_used: int
    windows_used: int
    windows_skipped: int
    windows_independent: int
    batches: int
    covariance_method: str
    residual_rms_Nm: tuple[float, ...]
    window: float
    dt: float
    duration: float
    gains: Gains
    stack: StackData
    history: dict[str, np.ndarray] = field(repr=False)
    residuals: dict[str, np.ndarray] = field(repr=False)
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    log_path: Path | None = None
    urdf: Path | None = None
    gravity: float = math.nan
    joints: tuple[str, ...] = ()

    @property
    def default_estimator(self) -> str:
        return DEFAULT_ESTIMATOR

    @property
    def mass(self) -> MassEstimate:
        """The default estimator's mass of the first payload link."""
        return next(iter(self.payloads.values()))

    @property
    def theta_std(self) -> np.ndarray:
        """One-sigma uncertainty of θ_LS from ``theta_cov``, shape (p,)."""
        return np.sqrt(np.clip(np.diag(self.theta_cov), 0.0, None))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``rassor-pin estimate --json`` (NaN → null in print_json)."""
        names = self.param.names
        pay = {}
        for link, m in self.payloads.items():
            ok = bool(m.identifiable and self.identifiable)
            icl = self.payloads_icl.get(link)
            pay[link] = {
                "mass_kg": m.kg if ok else None, "std_kg": m.std_kg if ok else None,
                "identifiable": ok, "reason": m.reason, "estimator": m.name,
                "mass_icl_kg": icl.kg if icl is not None and icl.identifiable else None,
            }  # fmt: skip
        out: dict[str, Any] = {
            "log": None if self.log_path is None else str(self.log_path),
            "urdf": None if self.urdf is None else str(self.urdf),
            "gravity_m_s2": self.gravity,
            "joints": list(self.joints),
            "payloads": pay,
            "identifiable": bool(self.identifiable and all(p["identifiable"] for p in pay.values())),
            "parameterization": self.param.kind,
            "theta_hat": dict(zip(names, map(float, self.theta_ls), strict=True)),
            "theta_std": dict(zip(names, map(float, self.theta_std), strict=True)),
            "theta_units": dict(zip(names, self.param.units, strict=True)),
            "theta_hat_icl": None if self.theta_icl is None else dict(zip(names, map(float, self.theta_icl), strict=True)),
            "estimators": {k: v.to_dict() for k, v in self.estimators.items()},
            "lambda_min": self.lambda_min, "lambda_min_icl_stack": self.lambda_min_icl_stack,
            "excitation_time_s": self.excitation_time, "condition_number": self.condition_number,
            "condition_number_raw": self.condition_number_raw, "samples_used": self.samples_used,
            "windows_used": self.windows_used, "windows_skipped_reversal": self.windows_skipped,
            "windows_independent": self.windows_independent, "covariance_batches": self.batches,
            "covariance_method": self.covariance_method, "residual_rms_Nm": list(self.residual_rms_Nm),
            "window_s": self.window, "dt_s": self.dt, "duration_s": self.duration,
            "policy": self.gains.policy.name, "advice": self.advice,
            "notes": list(self.notes), "warnings": list(self.warnings),
        }  # fmt: skip
        if len(pay) == 1:
            p = next(iter(pay.values()))
            out.update(m_reg_hat_kg=p["mass_kg"], m_reg_std_kg=p["std_kg"], estimator=DEFAULT_ESTIMATOR,
                       m_reg_hat_icl_kg=p["mass_icl_kg"])  # fmt: skip
        return out

    def text(self) -> str:
        """A human summary."""
        lines = [f"log: {self.log_path}  ({self.duration:.4g} s at {1 / self.dt:.6g} Hz)"]
        for link, m in self.payloads.items():
            if self.identifiable and m.identifiable:
                lines.append(f"payload {link!r} ({m.name}): {format_with_std(m.kg, m.std_kg, 'kg')} (1σ)")
            else:
                lines.append(f"payload {link!r}: NOT IDENTIFIABLE ({m.reason or 'weak excitation'})")
        if self.advice:
            lines.append(f"advice: {self.advice}")
        if len(self.estimators) > 1:
            lines.append(f"estimators, payload {next(iter(self.payloads), '')!r}:")
            for name, est in self.estimators.items():
                val = format_with_std(est.kg, est.std_kg, "kg") if est.identifiable else f"not identifiable: {est.reason}"
                lines.append(f"  {name:18s} {val}")
        exc = "never" if self.excitation_time is None else f"t = {self.excitation_time:.4g} s"
        rms = ", ".join(f"{r:.3g}" for r in self.residual_rms_Nm)
        lines += [
            f"λ_min = {self.lambda_min:.4g} (excitation reached: {exc}); condition number "
            f"{self.condition_number:.3g} (column-scaled)",
            f"windows: {self.windows_used} used, {self.windows_skipped} skipped (reversals), "
            f"{self.windows_independent} independent; residual rms {rms} N·m",
            "θ̂ (batch LS ± 1σ):",
        ]  # fmt: skip
        for name, v, s, u in zip(self.param.names, self.theta_ls, self.theta_std, self.param.units, strict=True):
            lines.append(f"  {name:18s} = {v:.7g} ± {s:.2g} {unit_text(u)}")
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"WARNING: {w}" for w in self.warnings]
        return "\n".join(lines)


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
        raise ValueError(f"the log has {np.asarray(log.q).shape[1]} joints, {robot.name} {robot.nv}")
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
    plausibility.check_torque_scale(log, robot.effort_limit, plausibility.gravity_torque(log.q, robot))
    reg = Regressor(robot, parameterization)
    policy = gains.policy if gains is not None else StackPolicy()
    return _Setup(n, win, h, policy.weight(h), policy, reg, PayloadModel(reg), notes, list(log.warnings))


def _check_limits(log: SampledLog, robot: RobotModel, notes: list[str]) -> None:
    lower, upper = robot.position_limits
    margin = 0.05  # rad or m
    for j, unit in enumerate(robot.joint_units):
        lo_q, hi_q = float(log.q[:, j].min()), float(log.q[:, j].max())
        if lo_q < lower[j] - margin or hi_q > upper[j] + margin:
            notes.append(
                f"q{j + 1} spans [{lo_q:.4g}, {hi_q:.4g}] {unit}, outside the URDF's joint limits "
                f"[{lower[j]:.4g}, {upper[j]:.4g}] {unit}: the wrong URDF, a zero offset, or degrees?"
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

    def __init__(self, setup: _Setup, gains: Gains, log: SampledLog, run_icl: bool, tau_offsets: bool) -> None:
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
                gains.gamma_matrix(p), gains.k_icl, setup.win, setup.h, setup.policy, np.zeros(p),
                True, N, setup.reg.param.coulomb_columns,
            )  # fmt: skip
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
            for k, Yi, Ti, ind in zip(w.ks[m & shown], w.calY[m & shown], w.calT[m & shown], indep[m & shown], strict=True):
                self.resid.offer_lazy(lambda k=k, Yi=Yi, Ti=Ti, ind=ind: (float(self.log.t[k]), Yi.copy(), Ti.copy(), bool(ind)))
            if self.est is not None:
                self._replay(P, Y4, lo, a, s0, s1)
            self.hist.offer_lazy(self._record_maker(s1))

    def _windows(self, P: np.ndarray, Y4: np.ndarray, lo: int, a: int, c0: int, c1: int) -> _Windows:
        """The chunk's windows ending at t > Δt after the segment's start (eq. 19)."""
        n, h, N, p = self.setup.n, self.setup.h, self.N, self.p
        first = max(c0, a + n + 1)  # first sample whose window lies in the segment
        if first >= c1:
            e2 = np.zeros((0, N), dtype=bool)
            return _Windows(np.zeros(0, np.int64), np.zeros((0, N, p)), e2 * 0.0, e2, e2[:, 0])
        cols = self.setup.reg.param.coulomb_columns
        calY, calT, rev = window_batch(P, Y4, self.log.dq[lo:c1], self.log.tau[lo : c1 - 1], n, h, first - lo, cols)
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


def _payload_stack(log: SampledLog, robot: RobotModel, gains: Gains, setup: _Setup, acc: _Accumulator, tau_offsets: bool) -> tuple[StackData, list[str]]:
    """The stack the payload estimators see: the windows of the least squares when the log
    has rate columns; without them, the velocity-free Hann-weighted windows of
    :func:`rassor_pin.estimation.windows.log_stack` (plain windows if no segment is long
    enough)."""
    extra = offset_columns(acc.N) if tau_offsets else ()
    ls = acc.ls
    plain = StackData(ls.S.copy(), ls.b.copy(), ls.points, extra, ls.tss, 1.0, float(setup.n), ls.rows)
    if log.velocity_source == "log":
        return plain, []
    from .windows import log_stack

    try:
        st = log_stack(log, robot, gains, offsets=tau_offsets, regressor=setup.reg)
    except ValueError as exc:
        return plain, [f"velocity-free stack not used ({exc}); windows on estimated rates"]
    return st, [
        "no rate columns: the mass estimators use velocity-free Hann-weighted windows "
        f"(windows.log_stack, {st.points} windows; rates only in the Coriolis and Coulomb terms, "
        "from a zero-phase Savitzky–Golay fit of q)"
    ]


def _histories(acc: _Accumulator, model: PayloadModel) -> dict[str, np.ndarray]:
    """m̂(t) per payload link of the batch LS (projected in its own stack's metric) and of the
    ICL replay, λ_min(t)."""
    items = acc.hist.items
    P = len(model.links)
    hist_t = np.array([x[0] for x in items]) if items else np.zeros(0)
    m_ls = np.full((hist_t.size, P), np.nan)
    m_icl = np.full((hist_t.size, P), np.nan)
    for i, (_, th_i, th_icl, _, S_i) in enumerate(items):
        if np.all(np.isfinite(th_i)) and np.any(S_i):
            m_ls[i] = physical_series(model, th_i[None], S_i)[0]
            if th_icl is not None:
                m_icl[i] = physical_series(model, th_icl[None], S_i)[0]
    lam = np.array([x[3] for x in items]) if items else np.zeros(0)
    return {"t": hist_t, "m_ls": m_ls, "m_icl": m_icl, "lambda_min": lam}


def _residuals(acc: _Accumulator, theta: np.ndarray, win: float) -> tuple[dict[str, np.ndarray], tuple[float, ...]]:
    """(𝒯 − 𝒴θ_LS) on the kept windows, and its RMS / Δt per joint on the independent ones."""
    items = acc.resid.items
    if not (items and np.all(np.isfinite(theta))):
        return {"t": np.zeros(0), "r": np.zeros((0, acc.N))}, (math.nan,) * acc.N
    rt = np.array([x[0] for x in items])
    r = np.array([x[2] - x[1] @ theta for x in items])
    ind = np.array([x[3] for x in items])
    ri = r[ind] if ind.any() else r
    return {"t": rt, "r": r}, tuple(float(np.sqrt(np.mean(ri[:, j] ** 2)) / win) for j in range(acc.N))


def _method_notes(setup: _Setup, acc: _Accumulator, cv: lr.Covariance, gains: Gains, tau_offsets: bool) -> list[str]:
    """What the estimate did, for the notes."""
    n, win, G_b = setup.n, setup.win, cv.batches
    if cv.method == "batch":
        how = f"batch means over {G_b} batches of {lr.BATCH_WINDOWS * win:g} s, larger than n σ² S⁻¹"
    elif G_b >= lr.MIN_BATCHES:
        how = f"n σ² S⁻¹ with n = {n}, not smaller than a batch-means estimate"
    else:
        how = f"n σ² S⁻¹ with n = {n}; too few batches ({G_b}) for a batch-means check"
    skipped = f" ({acc.skipped} windows with a velocity reversal left out by the stack policy)" if acc.skipped else ""
    notes = [
        f"batch least squares in the {setup.reg.param.kind} parameters over {acc.ls.points} windows of "
        f"Δt = {win:.6g} s{skipped}; θ's covariance corrected for the overlap of the windows ({how})"
    ]
    if acc.est is not None:
        froze = " (the paper policy froze its stack at the excitation time)" if gains.policy.freezes else ""
        notes.append(
            "ICL replay: the update law (26) without its tracking term Γ Y2ᵀ r (a log has no desired "
            f"trajectory): gradient = 0, θ̂(0) = 0, stack policy {gains.policy.name!r}{froze}"
        )
    if tau_offsets:
        notes.append("the payload masses come with a constant torque offset per joint (see their details)")
    return notes


def _masses(acc: _Accumulator, setup: _Setup, cv: lr.Covariance, stack: StackData, v: lr.Verdict) -> tuple[dict[str, MassEstimate], dict[str, MassEstimate], dict[str, MassEstimate]]:
    """(payloads, estimators of the first link, payloads of the ICL replay), unjudged."""
    model = setup.model
    if not model.links:
        return {}, {}, {}
    if not v.fit_ok:
        payloads = {link: not_identifiable(DEFAULT_ESTIMATOR, v.reason or "?", link) for link in model.links}
        return payloads, dict(payloads), {}
    payloads = physical_masses(model, stack)
    estimators = estimate_all(cv.theta, model, stack=stack, theta_cov=cv.cov)
    icl: dict[str, MassEstimate] = {}
    if acc.est is not None:
        z, H_inv = project(model, acc.est.theta_hat.copy(), stack.theta_block().S)
        for k, link in enumerate(model.links):
            kg = float(model.mass_rows()[k] @ z)
            icl[link] = MassEstimate(DEFAULT_ESTIMATOR, kg, math.nan, bool(np.isfinite(kg)), link=link)
    return payloads, estimators, icl


def _finish(log: SampledLog, robot: RobotModel, gains: Gains, setup: _Setup, acc: _Accumulator, tau_offsets: bool) -> LogEstimate:
    """The estimate from everything accumulated."""
    names = setup.reg.param.names
    cv = lr.covariance(acc.ls, acc.batches, setup.n)
    cond, cond_raw, weakest = lr.conditioning(acc.ls, names)
    stack, stack_note = _payload_stack(log, robot, gains, setup, acc, tau_offsets)
    v = lr.verdict(log, robot, setup.reg, setup.win, acc.ls, stack, cv, cond, weakest)
    theta = cv.theta if cv.ok else np.full(acc.p, np.nan)
    payloads, estimators, icl = _masses(acc, setup, cv, stack, v)
    payloads, warns = lr.judge_masses(payloads, v, robot)
    first = setup.model.links[0] if setup.model.links else None
    estimators, _ = lr.judge_masses(estimators, v, robot, first)
    residuals, r_rms = _residuals(acc, theta, setup.win)
    notes = setup.notes + _method_notes(setup, acc, cv, gains, tau_offsets) + stack_note
    return LogEstimate(
        theta_ls=theta, theta_cov=cv.cov, theta_cov_naive=cv.cov_naive,
        theta_icl=None if acc.est is None else acc.est.theta_hat.copy(), param=setup.reg.param,
        payloads=payloads, estimators=estimators, payloads_icl=icl, identifiable=v.identifiable,
        advice=v.advice, lambda_min=setup.weight * float(np.linalg.eigvalsh(acc.S_theta)[0]),
        lambda_min_icl_stack=None if acc.est is None else float(acc.est.stack.lambda_min()),
        excitation_time=acc.excitation, condition_number=cond, condition_number_raw=cond_raw,
        samples_used=int(sum(b - a for a, b in log.segments)), windows_used=acc.ls.points,
        windows_skipped=acc.skipped, windows_independent=acc.n_indep, batches=cv.batches,
        covariance_method=cv.method, residual_rms_Nm=r_rms, window=setup.win, dt=setup.h,
        duration=log.duration, gains=gains, stack=stack, history=_histories(acc, setup.model),
        residuals=residuals, notes=tuple(notes), warnings=tuple(setup.warns) + v.warnings + warns,
        log_path=log.path, urdf=robot.urdf_path, gravity=robot.gravity, joints=robot.joint_names,
    )  # fmt: skip
