"""Regolith mass from a logged run: the ICL replay and the batch least squares.

:func:`estimate_log` makes one pass over a :class:`~rassor_pin.io.datalog.RobotLog` and forms,
at every sample t_k after the first window of each segment, the paper's integral data
(eqs 18–25) with the log's torque as the applied torque (zero-order hold)::

    𝒴_k = Y3(q_k, q̇_k, q_{k−n}, q̇_{k−n}) + ∫ Y4 dσ,    𝒯_k = ∫ τ dσ    over [t_k − Δt, t_k].

With these it computes two estimates of θ:

* **ICL replay** (``theta_icl``): the update law (26) run through
  :class:`~rassor_pin.control.icl.ICLEstimator` (its
  :class:`~rassor_pin.control.icl.IntegralWindow` and
  :class:`~rassor_pin.control.icl.HistoryStack`), sample by sample, from θ̂(0) = 0 with the gains
  and
  stack policy given (paper Table 1 by default). Its gradient term Γ Y2ᵀ r needs the desired
  trajectory q_d(t) of the controller, which a log does not record: the replay uses the ICL
  term alone (gradient = 0). θ̂_ICL(t) is what the online estimator would have learnt from the
  data alone; it converges to the batch solution as the stack grows.
* **batch least squares** (``theta_ls``): θ_LS = argmin Σᵢ ‖𝒯ᵢ − 𝒴ᵢ θ‖² over the same windows
  (those the stack policy takes: windows containing a velocity reversal are left out by the
  default policy; the paper policy's freezing is not applied), i.e. θ_LS = S⁻¹ b with
  S = Σ 𝒴ᵢᵀ𝒴ᵢ, b = Σ 𝒴ᵢᵀ𝒯ᵢ, computed by a streaming QR factorization of the stacked
  [𝒴 | 𝒯] (numerically safer than forming S⁻¹, and exact residual sums).

Uncertainty, honestly. The textbook covariance σ² S⁻¹ with σ² = Σ‖𝒯ᵢ − 𝒴ᵢθ_LS‖² / (2N − 9)
(``theta_cov_naive``) treats the N windows as independent. They are not: consecutive windows
overlap by n − 1 of their n = Δt/h periods, so a noise sample enters n windows and the naive
covariance is too small by a factor of about n (≈ 200 at 1 kHz and Δt = 0.2 s) in variance.
``theta_cov`` (the one reported and passed to the θ̂-based mass estimators) is the larger,
in the metric of S, of two corrections:

* the overlap-inflated n σ² S⁻¹: for white torque noise each sample's noise enters n windows,
  and the variance of θ_LS is n times the naive figure;
* a batch-means sandwich, which also covers noise that is coloured or not uniform: windows
  grouped into consecutive batches of :data:`BATCH_WINDOWS` Δt (1 s by default, nearly
  uncorrelated), Cov = S⁻¹ (G/(G−1) Σ_b s_b s_bᵀ) S⁻¹ with s_b = Σ_{i∈b} 𝒴ᵢᵀ(𝒯ᵢ − 𝒴ᵢθ_LS)
  the G batch scores (used from :data:`MIN_BATCHES` batches on; with few batches it reads low).

Calibration measured on the paper's trajectory (torque noise 0.02 N·m, angle noise 2e-5 rad):
the rms of (θ_LS − θ)/σ over the nine parameters was 12.9 with the naive covariance, 0.91 with
the overlap-inflated one on 10 s logs (12 seeds) and 1.03 on 40 s logs (6 seeds), where the
batch-means alone gave 1.4 and 1.3 (ideal: 1).
None of this covers systematic errors (Coulomb
friction near reversals, a Savitzky–Golay derivative's bias, a torque-sensor offset, a wrong
model): they are not random and do not average out. The ``physical`` estimators of
:mod:`rassor_pin.estimation.payload` get the stack S, b themselves and derive their own uncertainty.

Memory is O(window + chunk) beyond the log's columns: the regressors are computed in chunks
(the θ-regressor blocks from Pinocchio, see :class:`RegressorBlocks`), and the sums, a 10×10
QR factor and decimated histories are all that is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..control.gains import Gains
from ..control.icl import (
    ICLEstimator,
    StackData,
    StackPolicy,
    excitation_time,
    is_excited,
    mask_reversals,
    window_batch,
)
from ..dynamics.regressor import RegressorBlocks, batch_regressors
from ..model.loading import KnownConstants, RobotModel
from ..params import N_THETA, THETA_NAMES, THETA_UNITS, format_with_std, theta_to_dict
from . import payload, plausibility
from .restack import OFFSET_COLUMNS

__all__ = [
    "COND_MAX",
    "OFFSET_COLUMNS",
    "LogEstimate",
    "RegressorBlocks",
    "SampledLog",
    "estimate_log",
]

CHUNK = 8192
"""Samples per vectorized chunk."""
BLOCK_S = 0.1
"""Time between history records and QR updates [s]."""
MAX_HISTORY = 2000
"""Largest number of history records kept (older ones are thinned by halves)."""
MAX_RESIDUALS = 20000
"""Largest number of non-overlapping windows kept for the residual figure (thinned by halves)."""
COND_MAX = 1e8
"""Condition number of the column-scaled stacked 𝒴 beyond which θ is reported not identifiable."""
COND_WEAK = 1e4
"""... beyond which the excitation is reported weak (with advice)."""
MIN_WINDOWS = 20
"""Fewest windows for an estimate at all."""
BATCH_WINDOWS = 5
"""Length of the batches of the covariance estimate, in windows Δt."""
MIN_BATCHES = 10
"""Fewest batches for the batch-means covariance to be considered."""
ADVICE = {
    "p1": "accelerate the arm (q1) harder, back and forth",
    "p2": "accelerate the drum (q2) harder, back and forth",
    "p3": "accelerate both joints at several different drum angles q2",
    "G1": "move the arm (q1) through a wider range of angles",
    "G2": "move the drum's absolute angle q1 + q2 through a wider range",
    "fv1": "move the arm at several different speeds",
    "fv2": "move the drum at several different speeds",
    "fs1": "move the arm in both directions",
    "fs2": "move the drum in both directions",
}
PAPER_MOTION = (
    "e.g. the paper's trajectory q_d = [1 + 0.1 cos t, −π/2 − (1 + 0.1 cos t) + 0.1 cos 0.3t] "
    "rad excites all nine parameters within about 10 s"
)


class SampledLog(Protocol):
    """What an estimate needs of a log: uniformly sampled segments in SI units (a
    :class:`rassor_pin.io.datalog.RobotLog` is one)."""

    @property
    def path(self) -> Path | None: ...
    @property
    def t(self) -> np.ndarray: ...  # sample times [s], (n,)
    @property
    def q(self) -> np.ndarray: ...  # joint angles [rad], (n, 2)
    @property
    def dq(self) -> np.ndarray: ...  # joint rates [rad/s], (n, 2)
    @property
    def tau(self) -> np.ndarray: ...  # torque applied over [t_k, t_{k+1}) [N·m], (n, 2)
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


class _StreamLS:
    """Streaming least squares on rows [𝒴 | 𝒯] (10 columns) by QR, plus normal sums with
    extra (nuisance) columns."""

    def __init__(self, n_extra: int) -> None:
        self.R = np.zeros((0, N_THETA + 1))
        self.n_cols = N_THETA + n_extra
        self.S = np.zeros((self.n_cols, self.n_cols))
        self.b = np.zeros(self.n_cols)
        self.tss = 0.0
        self.points = 0

    def add(self, calY: np.ndarray, calT: np.ndarray, extra: np.ndarray | None) -> None:
        m = calY.shape[0]
        if m == 0:
            return
        rows = np.concatenate([calY.reshape(2 * m, N_THETA), calT.reshape(2 * m, 1)], axis=1)
        self.R = np.asarray(np.linalg.qr(np.vstack([self.R, rows]), mode="r"))
        Ya = calY if extra is None else np.concatenate([calY, extra], axis=2)
        flat = Ya.reshape(2 * m, self.n_cols)
        self.S += flat.T @ flat
        self.b += flat.T @ calT.reshape(2 * m)
        self.tss += float(calT.reshape(-1) @ calT.reshape(-1))
        self.points += m

    def solve(self) -> tuple[np.ndarray, np.ndarray, float, int]:
        """(θ, (RᵀR)⁻¹, RSS, rank-ok) of the plain 9-column problem."""
        R = self.R
        if R.shape[0] < N_THETA + 1:
            nan = np.full(N_THETA, np.nan)
            return nan, np.full((N_THETA, N_THETA), np.nan), math.nan, 0
        R9 = R[:N_THETA, :N_THETA]
        d = np.abs(np.diag(R9))
        if d.min() <= 1e-14 * max(d.max(), 1e-300):
            nan = np.full(N_THETA, np.nan)
            return nan, np.full((N_THETA, N_THETA), np.nan), math.nan, 0
        theta = np.linalg.solve(R9, R[:N_THETA, N_THETA])
        Rinv = np.linalg.inv(R9)
        return theta, Rinv @ Rinv.T, float(R[N_THETA, N_THETA] ** 2), 1


class _Thinned:
    """Keeps every ``stride``-th offered record, halving when ``limit`` is reached."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.stride = 1
        self.count = 0
        self.items: list[Any] = []

    def offer(self, item: Any) -> None:
        self.offer_lazy(lambda: item)

    def offer_lazy(self, make: Callable[[], Any]) -> None:
        """Like :meth:`offer`, building the record only if it is kept."""
        if self.count % self.stride == 0:
            self.items.append(make())
            if len(self.items) >= self.limit:
                self.items = self.items[::2]
                self.stride *= 2
        self.count += 1


# --- the result ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LogEstimate:
    """What :func:`estimate_log` found (SI units).

    Attributes:
        theta_ls: Batch least-squares θ̂, shape (9,) (NaN if not identifiable).
        theta_cov: Its covariance (overlap-corrected, module docstring).
        theta_cov_naive: σ² S⁻¹ treating the overlapping windows as independent (too small).
        theta_icl: θ̂ of the ICL replay at the end (``None`` if not run).
        masses: Every estimator of :mod:`rassor_pin.estimation.payload` on θ_LS (with ``theta_cov``
        and
            the stack).
        masses_icl: The same on θ̂_ICL (no covariance; ``{}`` if not run).
        default_estimator: The estimator reported as m̂_reg.
        identifiable: Whether the log determines the mass.
        advice: What motion would help (empty if well excited).
        lambda_min: λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ} over the windows used, w the policy's weight.
        lambda_min_icl_stack: λ_min of the ICL replay's stack (frozen by the paper policy).
        excitation_time: Log time at which λ_min reached the policy's ``lambda_stop`` [s].
        condition_number: Condition number of the stacked 𝒴 (all windows), columns scaled to
            unit norm (unit-free).
        condition_number_raw: The same without scaling (SI units).
        samples_used: Log samples in the segments processed.
        windows_used: Windows in the least squares (and ICL stack, before any freezing).
        windows_skipped: Windows left out for a velocity reversal.
        windows_independent: Non-overlapping windows (N / n, roughly).
        batches: Batches of the batch-means covariance.
        covariance_method: Which correction ``theta_cov`` is: ``"overlap"`` or ``"batch"``.
        residual_rms_Nm: RMS of (𝒯 − 𝒴θ_LS)/Δt per joint on those windows [N·m].
        window: Δt used [s].
        dt: Sample period [s].
        duration: Time covered by the log's segments [s].
        gains: ICL gains and stack policy of the replay.
        stack: The normal equations over [θ | nuisance columns] (unweighted).
        history: Columns ``t`` [s], ``m_ls``, ``m_icl`` [kg] (default estimator), ``lambda_min``.
        residuals: Columns ``t`` [s], ``r1``, ``r2`` [N·m·s] (𝒯 − 𝒴θ_LS) on windows every Δt/10.
        notes: What was done.
        warnings: What looks wrong (the log's warnings included).
        log_path: The log file.
        urdf: The model's URDF file (``None`` for the shipped one loaded from a string).
        gravity: g used [m/s²].
    """

    theta_ls: np.ndarray
    theta_cov: np.ndarray
    theta_cov_naive: np.ndarray
    theta_icl: np.ndarray | None
    masses: dict[str, payload.MassEstimate]
    masses_icl: dict[str, payload.MassEstimate]
    default_estimator: str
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
    residual_rms_Nm: tuple[float, float]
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

    @property
    def mass(self) -> payload.MassEstimate:
        """The default estimator's mass on θ_LS."""
        return self.masses[self.default_estimator]

    @property
    def theta_std(self) -> np.ndarray:
        """One-sigma uncertainty of θ_LS from ``theta_cov``, shape (9,)."""
        return np.sqrt(np.clip(np.diag(self.theta_cov), 0.0, None))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``rassor-pin estimate --json`` (NaN → null in print_json)."""
        m = self.mass
        icl = self.masses_icl.get(self.default_estimator)
        return {
            "log": None if self.log_path is None else str(self.log_path),
            "urdf": None if self.urdf is None else str(self.urdf),
            "gravity_m_s2": self.gravity,
            "m_reg_hat_kg": m.kg if m.identifiable and self.identifiable else None,
            "m_reg_std_kg": m.std_kg if m.identifiable and self.identifiable else None,
            "estimator": self.default_estimator,
            "identifiable": bool(self.identifiable and m.identifiable),
            "m_reg_hat_icl_kg": icl.kg if icl is not None and icl.identifiable else None,
            "theta_hat": theta_to_dict(self.theta_ls),
            "theta_std": theta_to_dict(self.theta_std),
            "theta_units": dict(zip(THETA_NAMES, THETA_UNITS, strict=True)),
            "theta_hat_icl": None if self.theta_icl is None else theta_to_dict(self.theta_icl),
            "estimators": {k: v.to_dict() for k, v in self.masses.items()},
            "estimators_icl": {k: v.to_dict() for k, v in self.masses_icl.items()},
            "lambda_min": self.lambda_min,
            "lambda_min_icl_stack": self.lambda_min_icl_stack,
            "excitation_time_s": self.excitation_time,
            "condition_number": self.condition_number,
            "condition_number_raw": self.condition_number_raw,
            "samples_used": self.samples_used,
            "windows_used": self.windows_used,
            "windows_skipped_reversal": self.windows_skipped,
            "windows_independent": self.windows_independent,
            "covariance_batches": self.batches,
            "covariance_method": self.covariance_method,
            "residual_rms_Nm": list(self.residual_rms_Nm),
            "window_s": self.window,
            "dt_s": self.dt,
            "duration_s": self.duration,
            "policy": self.gains.policy.name,
            "advice": self.advice,
            "notes": list(self.notes),
            "warnings": list(self.warnings),
        }

    def text(self) -> str:
        """A human summary."""
        m = self.mass
        lines = [f"log: {self.log_path}  ({self.duration:.4g} s at {1 / self.dt:.6g} Hz)"]
        if self.identifiable and m.identifiable:
            value = format_with_std(m.kg, m.std_kg, "kg")
            lines.append(f"regolith mass ({self.default_estimator}): {value} (1σ)")
        else:
            lines.append(f"regolith mass: NOT IDENTIFIABLE ({m.reason or 'weak excitation'})")
        if self.advice:
            lines.append(f"advice: {self.advice}")
        for name, est in self.masses.items():
            if est.identifiable:
                lines.append(f"  {name:18s} {format_with_std(est.kg, est.std_kg, 'kg')}")
            else:
                lines.append(f"  {name:18s} not identifiable: {est.reason}")
        icl = self.masses_icl.get(self.default_estimator)
        if icl is not None and icl.identifiable:
            lines.append(f"  ICL replay ({self.default_estimator}): {icl.kg:.6g} kg")
        exc = "never" if self.excitation_time is None else f"t = {self.excitation_time:.4g} s"
        lines += [
            f"λ_min = {self.lambda_min:.4g} (excitation reached: {exc}); condition number "
            f"{self.condition_number:.3g} (column-scaled)",
            f"windows: {self.windows_used} used, {self.windows_skipped} skipped (reversals), "
            f"{self.windows_independent} independent; residual rms "
            f"{self.residual_rms_Nm[0]:.3g}, {self.residual_rms_Nm[1]:.3g} N·m",
            "θ̂ (batch LS ± 1σ):",
        ]
        for name, v, s, u in zip(
            THETA_NAMES, self.theta_ls, self.theta_std, THETA_UNITS, strict=True
        ):
            lines.append(f"  {name:4s} = {v:.7g} ± {s:.2g} {u}")
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"WARNING: {w}" for w in self.warnings]
        return "\n".join(lines)


# --- the estimate --------------------------------------------------------------------------


def estimate_log(
    log: SampledLog,
    robot: RobotModel,
    *,
    window: float | None = None,
    gains: Gains | None = None,
    run_icl: bool = True,
    tau_offsets: bool = True,
    progress: Callable[[int], None] | None = None,
) -> LogEstimate:
    """Replay the ICL estimator and solve the batch least squares on a log.

    A pipeline of named steps: :func:`_setup` (window, weight, regressor blocks, limit
    checks), :class:`_Accumulator` (the windows of every segment, chunk by chunk, into the
    streaming least squares, the covariance batches, the histories and the ICL replay) and
    :func:`_finish` (covariance, conditioning, identifiability, masses, notes).

    Args:
        log: The log (e.g. from :func:`rassor_pin.io.datalog.read_log`).
        robot: The robot's model (its URDF, gravity and ``q_offset``).
        window: Δt [s] (default: ``gains.window``, the paper's 0.2 s); rounded to a whole
            number of sample periods.
        gains: Γ, k_icl and the stack policy of the ICL replay (default: paper Table 1);
            ``k`` and ``alpha`` are not used (no tracking controller in a replay).
        run_icl: Also run the (slower, sample-by-sample) ICL replay.
        tau_offsets: Give the stack-based mass estimators a constant torque-offset column per
            joint (a motor-current or torque-sensor zero error is then estimated, not absorbed
            into the mass).
        progress: Called with the number of samples done.

    Returns:
        The estimate.
    """
    gains = gains or Gains()
    setup = _setup(log, robot, gains, window)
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


@dataclass(frozen=True)
class _Setup:
    """The fixed quantities of a log estimate."""

    n: int  # periods per window
    win: float  # Δt [s]
    h: float  # sample period [s]
    weight: float  # weight of each stack point
    policy: StackPolicy
    blocks: RegressorBlocks
    notes: list[str]
    warns: list[str]


def _setup(log: SampledLog, robot: RobotModel, gains: Gains, window: float | None) -> _Setup:
    """Window length, point weight, regressor blocks; notes on rounding, speed, limits; the
    torques' scale checked against the URDF (:func:`plausibility.check_torque_scale`)."""
    h = float(log.dt)
    want = float(gains.window if window is None else window)
    if not (want > 0 and math.isfinite(want)):
        raise ValueError(f"window = {want!r} s must be > 0")
    n = max(1, int(round(want / h)))
    win = n * h
    notes: list[str] = list(log.notes)
    if abs(win - want) > 1e-9 * want:
        notes.append(f"window Δt = {want:g} s rounded to {n} samples = {win:.6g} s")
    blocks = RegressorBlocks(robot)
    if not blocks.vectorized:
        notes.append(
            "the regressor blocks are not of the two-parallel-joint trigonometric form "
            f"(fit error {blocks.fit_error:.2g}): evaluated by Pinocchio sample by sample (slow)"
        )
    _check_limits(log, robot, notes)
    plausibility.check_torque_scale(
        log, robot.effort_limit, plausibility.gravity_torque(log, robot, blocks)
    )
    policy = gains.policy
    return _Setup(n, win, h, policy.weight(h), policy, blocks, notes, list(log.warnings))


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
        self.setup = setup
        self.log = log
        self.n_extra = 2 if tau_offsets else 0
        self.ls = _StreamLS(self.n_extra)
        self.batches: dict[tuple[int, int], list[Any]] = {}  # (segment, batch) → [Σ u, Σ A]
        self.n_indep = 0
        self.skipped = 0
        self.excitation: float | None = None
        self.S_theta = np.zeros((N_THETA, N_THETA))  # unweighted Σ 𝒴ᵀ𝒴 of the windows used
        self.est: ICLEstimator | None = None
        if run_icl:
            self.est = ICLEstimator(
                gains.gamma_matrix(),
                gains.k_icl,
                setup.win,
                setup.h,
                setup.policy,
                np.zeros(N_THETA),
                implicit=True,
            )
        n = setup.n
        # history records (and QR updates) every BLOCK_S, or coarser for long logs
        self.block = max(1, int(round(max(BLOCK_S, log.duration / MAX_HISTORY) / setup.h)))
        stride = max(1, n // 10)  # residual figure: windows every Δt/10
        self.plot_stride = stride if n % stride == 0 else 1
        self.hist = _Thinned(MAX_HISTORY)
        self.resid = _Thinned(MAX_RESIDUALS)
        self._zero_grad = np.zeros(N_THETA)
        self._zero_tau = np.zeros(2)

    def start_segment(self) -> None:
        """A new contiguous segment: the ICL replay's window starts empty."""
        if self.est is not None:
            self.est.reset_window()

    def chunk(self, seg: int, a: int, c0: int, c1: int) -> None:
        """Samples c0 … c1 − 1 of the segment starting at row a."""
        n = self.setup.n
        lo = max(a, c0 - n)
        log = self.log
        inertial, gravity = self.setup.blocks(log.q[lo:c1])
        P, Y4 = batch_regressors(inertial, gravity, log.dq[lo:c1])
        w = self._windows(P, Y4, lo, a, c0, c1)
        indep = w.sel & ((w.ks - a - n) % n == 0)
        shown = w.sel & ((w.ks - a - n) % self.plot_stride == 0)
        self.skipped += int(w.ks.size - w.sel.sum())
        for s0 in range(c0, c1, self.block):
            s1 = min(c1, s0 + self.block)
            m = (w.ks >= s0) & (w.ks < s1)
            self._fit_block(w, m & w.sel, seg, a)
            self.n_indep += int(np.count_nonzero(m & indep))
            self._keep_residuals(w, m & shown, indep)
            if self.est is not None:
                self._replay(P, Y4, lo, a, s0, s1)
            self.hist.offer_lazy(self._record_maker(s1))

    def _windows(
        self, P: np.ndarray, Y4: np.ndarray, lo: int, a: int, c0: int, c1: int
    ) -> _Windows:
        """The chunk's windows ending at t > Δt after the segment's start (eq. 19)."""
        n, h = self.setup.n, self.setup.h
        first = max(c0, a + n + 1)  # first sample (global) whose window lies in the segment
        if first >= c1:
            e2 = np.zeros((0, 2), dtype=bool)
            return _Windows(
                np.zeros(0, np.int64), np.zeros((0, 2, N_THETA)), e2 * 0.0, e2, e2[:, 0]
            )
        log = self.log
        calY, calT, rev = window_batch(P, Y4, log.dq[lo:c1], log.tau[lo : c1 - 1], n, h, first - lo)
        if self.setup.policy.skips_reversals:
            calY, calT, rows, sel = mask_reversals(calY, calT, rev)
        else:
            rows = np.ones(calT.shape, dtype=bool)
            sel = np.ones(calT.shape[0], dtype=bool)
        return _Windows(np.arange(first, c1), calY, calT, rows, sel)

    def _fit_block(self, w: _Windows, ms: np.ndarray, seg: int, a: int) -> None:
        """Add the block's selected windows to the least squares, the covariance batches and
        the stack's excitation watch."""
        Yb, Tb = w.calY[ms], w.calT[ms]
        if not Yb.shape[0]:
            return
        s = self.setup
        ex = None
        if self.n_extra:  # 𝒴 columns of a constant torque offset: Δt on its row
            ex = (np.eye(2) * s.win)[None] * w.rows[ms][:, :, None]
        self.ls.add(Yb, Tb, ex)
        G = np.einsum("pri,prj->pij", Yb, Yb)
        u = np.einsum("pri,pr->pi", Yb, Tb)
        bid = (w.ks[ms] - a - s.n) // (BATCH_WINDOWS * s.n)
        for j in np.unique(bid):
            sel_b = bid == j
            acc = self.batches.setdefault((seg, int(j)), [np.zeros(N_THETA), 0.0])
            acc[0] = acc[0] + u[sel_b].sum(axis=0)
            acc[1] = acc[1] + G[sel_b].sum(axis=0)
        if self.excitation is None:
            cum = self.S_theta + np.cumsum(G, axis=0)
            if is_excited(s.weight * cum[-1], s.policy.lambda_stop):
                lam = np.linalg.eigvalsh(s.weight * cum)[:, 0]
                hit = excitation_time(self.log.t[w.ks[ms]], lam, s.policy.lambda_stop)
                self.excitation = hit
        self.S_theta += G.sum(axis=0)

    def _keep_residuals(self, w: _Windows, mp: np.ndarray, indep: np.ndarray) -> None:
        t = self.log.t
        for k, Yi, Ti, ind in zip(w.ks[mp], w.calY[mp], w.calT[mp], indep[mp], strict=True):
            self.resid.offer((float(t[k]), Yi.copy(), Ti.copy(), bool(ind)))

    def _replay(self, P: np.ndarray, Y4: np.ndarray, lo: int, a: int, s0: int, s1: int) -> None:
        """The ICL update law (26), sample by sample, without its tracking term."""
        assert self.est is not None
        log = self.log
        # writable, contiguous copies: the compiled ICL kernels are specialized on array
        # types (a read-only view would compile a new specialization)
        dq_c = np.array(log.dq[s0:s1], dtype=float)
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
                ls.solve()[0] if ls.points >= N_THETA else np.full(N_THETA, np.nan),
                None if est is None else est.theta_hat.copy(),
                weight * float(np.linalg.eigvalsh(S_theta)[0]),
                (ls.S.copy(), ls.b.copy(), ls.points),
            )

        return record


def _check_limits(log: SampledLog, robot: RobotModel, notes: list[str]) -> None:
    lower, upper = robot.position_limits
    margin = 0.05  # rad
    for j in (0, 1):
        lo_q, hi_q = float(log.q[:, j].min()), float(log.q[:, j].max())
        if lo_q < lower[j] - margin or hi_q > upper[j] + margin:
            notes.append(
                f"q{j + 1} spans [{lo_q:.4g}, {hi_q:.4g}] rad, outside the URDF's joint "
                f"limits [{lower[j]:.4g}, {upper[j]:.4g}] rad: the wrong URDF, a zero offset "
                "(--q-offset), or degrees?"
            )
        vmax = float(np.abs(log.dq[:, j]).max())
        vlim = float(robot.velocity_limit[j])
        if vlim > 0 and vmax > 1.5 * vlim:
            notes.append(
                f"|q̇{j + 1}| reaches {vmax:.4g} rad/s, above 1.5 × the URDF's velocity limit "
                f"{vlim:g} rad/s: degrees/s, or the wrong URDF?"
            )


# --- finishing: covariance, conditioning, masses, notes ------------------------------------


@dataclass(frozen=True)
class _Covariance:
    theta: np.ndarray
    cov: np.ndarray
    cov_naive: np.ndarray
    method: str
    batches: int
    ok: bool


def _covariance(ls: _StreamLS, batches: dict[tuple[int, int], list[Any]], n: int) -> _Covariance:
    """θ_LS and its covariance: n σ² S⁻¹ for windows overlapping n-fold, or batch means when
    those are larger (module docstring)."""
    N = ls.points
    theta, RtR_inv, rss, ok = ls.solve()
    cov_naive = np.full((N_THETA, N_THETA), np.nan)
    if ok and 2 * N > N_THETA:
        cov_naive = rss / (2 * N - N_THETA) * RtR_inv
    G_b = len(batches)
    cov, method = cov_naive * n, "overlap"
    if ok and G_b >= MIN_BATCHES:
        S_all = sum(v[1] for v in batches.values())
        scores = np.array([v[0] - v[1] @ theta for v in batches.values()])
        omega = scores.T @ scores * (G_b / (G_b - 1))
        S_inv = np.linalg.inv(S_all)
        cov_b = S_inv @ omega @ S_inv
        cov_b = 0.5 * (cov_b + cov_b.T)
        if np.trace(cov_b @ S_all) > np.trace(cov @ S_all):
            cov, method = cov_b, "batch"
    return _Covariance(theta, cov, cov_naive, method, G_b, bool(ok))


def _conditioning(ls: _StreamLS) -> tuple[float, float, list[str]]:
    """Condition number of the stacked 𝒴 (columns scaled; raw) and the weakest parameters."""
    cond = cond_raw = math.inf
    weakest: list[str] = []
    if ls.R.shape[0] < N_THETA:
        return cond, cond_raw, weakest
    R9 = ls.R[:N_THETA, :N_THETA]
    sv = np.linalg.svd(R9, compute_uv=False)
    cond_raw = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    d = np.linalg.norm(R9, axis=0)  # column norms of the stacked 𝒴
    dead = d <= 1e-9 * max(float(d.max()), 1e-300)
    if dead.any():  # columns the motion does not excite at all
        return cond, cond_raw, [THETA_NAMES[i] for i in np.flatnonzero(dead)]
    _, svs, Vt = np.linalg.svd(R9 / d)
    cond = float(svs[0] / svs[-1]) if svs[-1] > 0 else math.inf
    v = Vt[-1]
    weakest = [THETA_NAMES[i] for i in np.argsort(-np.abs(v)) if abs(v[i]) > 0.3]
    return cond, cond_raw, weakest


def _advice(
    log: SampledLog, N: int, win: float, identifiable: bool, cond: float, weakest: list[str]
) -> tuple[str, str]:
    """(reason, advice) when the log is not (or weakly) identifying θ; empty otherwise."""
    if N == 0:
        reason = f"no complete window of Δt = {win:g} s in the log"
        advice = (
            f"the log has no complete window of Δt = {win:g} s (it is {log.duration:.3g} s "
            f"long, in {len(log.segments)} segment(s)): record at least tens of seconds of "
            f"motion of both joints; {PAPER_MOTION}"
        )
        return reason, advice
    if identifiable and cond <= COND_WEAK:
        return "", ""
    what = "; ".join(dict.fromkeys(ADVICE[w] for w in weakest[:4])) or "move both joints"
    level = "not identifiable" if not identifiable else "weakly excited"
    reason = (
        f"the log does not excite {', '.join(weakest[:4]) or 'θ'} (condition number {cond:.3g})"
    )
    return reason, f"{level}: {reason}: {what}; {PAPER_MOTION}"


def _masses(
    theta: np.ndarray,
    cov: np.ndarray,
    stack: StackData,
    est: ICLEstimator | None,
    constants: KnownConstants,
    identifiable: bool,
    reason: str,
) -> tuple[dict[str, payload.MassEstimate], dict[str, payload.MassEstimate]]:
    """Every estimator on θ_LS (with the stack) and on the ICL replay's final θ̂."""
    if identifiable:
        masses = payload.estimate_all(theta, constants, cov, stack=stack)
    else:
        masses = {
            name: payload.MassEstimate(name, math.nan, math.nan, False, reason or "?")
            for name in payload.ESTIMATORS
        }
    masses_icl: dict[str, payload.MassEstimate] = {}
    if est is not None and identifiable:
        th = est.theta_hat.copy()
        masses_icl = {name: f(th, constants) for name, f in payload.ESTIMATORS.items()}
    return masses, masses_icl


def _histories(
    acc: _Accumulator, stack: StackData, constants: KnownConstants
) -> dict[str, np.ndarray]:
    """m̂_reg(t) of the default estimator on the batch LS and on the ICL replay, λ_min(t)."""
    items = acc.hist.items
    hist_t = np.array([x[0] for x in items]) if items else np.zeros(0)
    m_ls = np.full(hist_t.size, np.nan)
    m_icl = np.full(hist_t.size, np.nan)
    lam = np.array([x[3] for x in items]) if items else np.zeros(0)
    default = payload.DEFAULT_ESTIMATOR
    f_default = payload.ESTIMATORS[default]
    for i, (_, th_i, _, _, (S_i, b_i, p_i)) in enumerate(items):
        if p_i < MIN_WINDOWS or not np.all(np.isfinite(th_i)):
            continue
        e = f_default(th_i, constants, stack=StackData(S_i, b_i, p_i, stack.extra))
        m_ls[i] = e.kg if e.identifiable else np.nan
    if acc.est is not None and items:
        th_icl_hist = np.array([x[2] for x in items])
        m_icl = np.asarray(payload.series(default, th_icl_hist, constants, stack=stack), float)
    return {"t": hist_t, "m_ls": m_ls, "m_icl": m_icl, "lambda_min": lam}


def _residuals(
    acc: _Accumulator, theta: np.ndarray, win: float
) -> tuple[dict[str, np.ndarray], tuple[float, float]]:
    """(𝒯 − 𝒴θ_LS) on the kept windows, and its RMS / Δt on the independent ones [N·m]."""
    items = acc.resid.items
    if not (items and np.all(np.isfinite(theta))):
        e = np.zeros(0)
        return {"t": e, "r1": e, "r2": e}, (math.nan, math.nan)
    rt = np.array([x[0] for x in items])
    r = np.array([x[2] - x[1] @ theta for x in items])
    ind = np.array([x[3] for x in items])
    ri = r[ind] if ind.any() else r
    rms = (
        float(np.sqrt(np.mean(ri[:, 0] ** 2)) / win),
        float(np.sqrt(np.mean(ri[:, 1] ** 2)) / win),
    )
    return {"t": rt, "r1": r[:, 0], "r2": r[:, 1]}, rms


def _method_notes(
    setup: _Setup, acc: _Accumulator, cv: _Covariance, gains: Gains, tau_offsets: bool
) -> list[str]:
    """What the estimate did, for the notes."""
    n, win, G_b = setup.n, setup.win, cv.batches
    if cv.method == "batch":
        how = f"batch means over {G_b} batches of {BATCH_WINDOWS * win:g} s, larger than n σ² S⁻¹"
    elif G_b >= MIN_BATCHES:
        how = f"n σ² S⁻¹ with n = {n}, not smaller than a batch-means estimate"
    else:
        how = f"n σ² S⁻¹ with n = {n}; too few batches ({G_b}) for a batch-means check"
    skipped = (
        f" ({acc.skipped} windows with a velocity reversal left out by the stack policy)"
        if acc.skipped
        else ""
    )
    notes = [
        f"batch least squares over {acc.ls.points} windows of Δt = {win:.6g} s{skipped}; θ's "
        f"covariance corrected for the overlap of the windows ({how}; see "
        "rassor_pin.estimation.log)"
    ]
    if acc.est is not None:
        froze = (
            " (the paper policy froze its stack at the excitation time; the batch LS uses "
            "every window)"
            if gains.policy.freezes
            else ""
        )
        notes.append(
            "ICL replay: the update law (26) without its tracking term Γ Y2ᵀ r (a log has no "
            "desired trajectory): gradient = 0, θ̂(0) = 0, Γ and k_icl of the gains, stack "
            f"policy {gains.policy.name!r}{froze}"
        )
    if tau_offsets:
        notes.append(
            "the stack-based estimators (physical) also fit a constant torque offset per joint "
            "(see their details)"
        )
    return notes


@dataclass(frozen=True)
class _Verdict:
    """Whether θ_LS determines the mass, and why not."""

    fit_ok: bool  # enough windows, well conditioned, a physical arm: masses are computed
    identifiable: bool  # ... and consistent with the given g
    reason: str
    advice: str
    warnings: tuple[str, ...] = ()
    gravity_problem: str = ""


NOT_PHYSICAL_ADVICE = (
    "spikes or outliers in the log (read_log drops them unless outliers='keep'), a "
    "torque-sensor offset (estimated unless --no-offsets / tau_offsets=False), torques not in "
    "N·m, the wrong URDF or q_offset, or forces the model lacks (contact, backlash)"
)


def _verdict(
    log: SampledLog,
    robot: RobotModel,
    win: float,
    ls: _StreamLS,
    stack: StackData,
    cv: _Covariance,
    cond: float,
    weakest: list[str],
) -> _Verdict:
    """Enough windows and conditioning (:func:`_advice`), then a θ̂ of the payload
    estimators' stack (fitted with the torque offsets when they are estimated) that is a
    physical arm and agrees with the given g (:mod:`rassor_pin.estimation.plausibility`)."""
    N = ls.points
    ok = bool(cv.ok and N >= MIN_WINDOWS and cond <= COND_MAX)
    reason, advice = _advice(log, N, win, ok, cond, weakest)
    if not ok:
        return _Verdict(False, False, reason, advice)
    theta = _theta_of_stack(stack, cv.theta)
    label = "θ̂" if theta is cv.theta else "θ̂ (fitted with the torque offsets)"
    cov = cv.cov
    # Without rate columns the payload stack is the velocity-free one, whose unconstrained p2
    # is poorly determined (the physical fit does not rest on it): there the check is left to
    # the masses' range and σ (_judge_masses); with rates, θ̂ must be a physical arm.
    bad = "" if log.velocity_source != "log" else plausibility.theta_problem(theta, cov, label)
    if bad:
        what = f"the least-squares fit is not a physical arm ({bad})"
        return _Verdict(
            False,
            False,
            "the least-squares θ̂ is not a physical arm (see the advice)",
            f"not identifiable: {what}: look for {NOT_PHYSICAL_ADVICE}",
            (f"{what}: no mass is reported; look for {NOT_PHYSICAL_ADVICE}",),
        )
    g_bad = plausibility.gravity_problem(theta, cov, robot)
    if g_bad:
        reason = f"the fit contradicts the given g = {robot.gravity:g} m/s² (see the advice)"
        return _Verdict(True, False, reason, f"not identifiable: {g_bad}", (), g_bad)
    return _Verdict(True, True, reason, advice)


def _theta_of_stack(stack: StackData, theta: np.ndarray) -> np.ndarray:
    """θ of the unconstrained least squares on the payload estimators' stack, over θ and its
    nuisance columns (a torque-sensor zero error makes the plain θ_LS unphysical); over θ
    alone when the stack cannot separate the nuisance columns (condition number of the scaled
    normal equations above COND_MAX²); ``theta`` when neither is solvable."""
    for k in (stack.S.shape[0], stack.n_theta):
        S, b = stack.S[:k, :k], stack.b[:k]
        d = np.sqrt(np.diag(S))
        if not np.all(d > 0):
            continue
        Ss = S / np.outer(d, d)
        if np.linalg.cond(Ss) <= COND_MAX**2:
            return np.asarray(np.linalg.solve(Ss, b / d) / d)[:N_THETA]
    return theta


def _judge_masses(
    masses: dict[str, payload.MassEstimate],
    masses_icl: dict[str, payload.MassEstimate],
    v: _Verdict,
    robot: RobotModel,
) -> tuple[dict[str, payload.MassEstimate], dict[str, payload.MassEstimate], tuple[str, ...]]:
    """Masses outside the URDF's plausible range, or too uncertain, made not identifiable
    (with the reason); all of them when the given g contradicts the fit (a warning then
    quotes the estimators that do not use g)."""
    if v.gravity_problem:
        free = [
            f"{name} {format_with_std(m.kg, m.std_kg, 'kg')}"
            for name, m in masses.items()
            if name in plausibility.GRAVITY_FREE_ESTIMATORS and m.identifiable
        ]
        quoted = (
            f"; the estimators that do not use g give {', '.join(free)} (right if the URDF's a1 is)"
            if free
            else ""
        )
        out = {n: _not_identifiable(m, v.reason) for n, m in masses.items()}
        return out, {}, (f"{v.gravity_problem}; no mass is reported{quoted}",)
    limit = plausibility.payload_limit(robot)

    def judged(ms: dict[str, payload.MassEstimate]) -> dict[str, payload.MassEstimate]:
        out = {}
        for name, m in ms.items():
            bad = plausibility.mass_problem(m.kg, m.std_kg, limit) if m.identifiable else ""
            out[name] = _not_identifiable(m, f"implausible: {bad}") if bad else m
        return out

    return judged(masses), judged(masses_icl), ()


def _not_identifiable(m: payload.MassEstimate, reason: str) -> payload.MassEstimate:
    return payload.MassEstimate(m.name, math.nan, math.nan, False, reason, m.details)


def _payload_stack(
    log: SampledLog, robot: RobotModel, gains: Gains, acc: _Accumulator, tau_offsets: bool
) -> tuple[StackData, list[str]]:
    """The stack the payload estimators see: the windows of the least squares when the log
    has rate columns; without them (q̇ estimated from q), the velocity-free Hann-weighted
    windows of :func:`rassor_pin.estimation.restack.log_stack`, which never differentiate q
    (and fall back to the plain windows if no segment is long enough)."""
    extra = OFFSET_COLUMNS if tau_offsets else ()
    plain = StackData(acc.ls.S.copy(), acc.ls.b.copy(), acc.ls.points, extra, acc.ls.tss)
    if log.velocity_source == "log":
        return plain, []
    from .restack import log_stack

    try:
        st = log_stack(log, robot, gains, offsets=tau_offsets)
    except ValueError as exc:
        return plain, [f"velocity-free stack not used ({exc}); windows on estimated rates"]
    return st, [
        "no rate columns: the mass estimators use velocity-free Hann-weighted windows "
        f"(restack.log_stack, {st.points} windows; rates only in the Coriolis and Coulomb "
        "terms, from a zero-phase Savitzky–Golay fit of q)"
    ]


def _finish(
    log: SampledLog,
    robot: RobotModel,
    gains: Gains,
    setup: _Setup,
    acc: _Accumulator,
    tau_offsets: bool,
) -> LogEstimate:
    """The estimate from everything accumulated."""
    constants = robot.constants
    N = acc.ls.points
    cv = _covariance(acc.ls, acc.batches, setup.n)
    cond, cond_raw, weakest = _conditioning(acc.ls)
    stack, stack_note = _payload_stack(log, robot, gains, acc, tau_offsets)
    v = _verdict(log, robot, setup.win, acc.ls, stack, cv, cond, weakest)
    theta = cv.theta if cv.ok else np.full(N_THETA, np.nan)
    masses, masses_icl = _masses(theta, cv.cov, stack, acc.est, constants, v.fit_ok, v.reason)
    masses, masses_icl, mass_warns = _judge_masses(masses, masses_icl, v, robot)
    residuals, r_rms = _residuals(acc, theta, setup.win)
    notes = setup.notes + _method_notes(setup, acc, cv, gains, tau_offsets) + stack_note
    return LogEstimate(
        theta_ls=theta,
        theta_cov=cv.cov,
        theta_cov_naive=cv.cov_naive,
        theta_icl=None if acc.est is None else acc.est.theta_hat.copy(),
        masses=masses,
        masses_icl=masses_icl,
        default_estimator=payload.DEFAULT_ESTIMATOR,
        identifiable=v.identifiable,
        advice=v.advice,
        lambda_min=setup.weight * float(np.linalg.eigvalsh(acc.S_theta)[0]),
        lambda_min_icl_stack=None if acc.est is None else float(acc.est.stack.lambda_min()),
        excitation_time=acc.excitation,
        condition_number=cond,
        condition_number_raw=cond_raw,
        samples_used=int(sum(b - a for a, b in log.segments)),
        windows_used=N,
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
        history=_histories(acc, stack, constants),
        residuals=residuals,
        notes=tuple(notes),
        warnings=tuple(setup.warns) + v.warnings + mass_warns,
        log_path=log.path,
        urdf=robot.urdf_path,
        gravity=robot.gravity,
    )
