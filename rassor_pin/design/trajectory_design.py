"""Exciting trajectories for RASSOR within its §V constraints.

Starting on the paper's trajectory, a robot never identifies the regolith mass: along
q = q_d the drum's absolute angle φ = q1 + q2 + π/2 is a single slow cosine, so its
acceleration φ̈ — the only signal of p1 + p2 — is proportional to sin φ ≈ φ — the signal of
G2 — and λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} stays ~1e-9 (:mod:`rassor_pin.design.excitation`). This module finds
"offset + sum of cosines" trajectories that excite every direction of θ while keeping

* the arm angle q1 within ``q1_range`` (§V: 52°–63°, the drum off the ground),
* the drum's combined centre of mass within ``drum_tilt`` of vertical (§V: ±5.5°,
  the regolith still): |q1 + q2 + π/2| <= tilt,
* |q̇_i| within the URDF's ``<limit velocity>``, |q̈_i| <= ``max_accel``, and the torque
  of the true model, τ = Y1(q_d, q̇_d, q̈_d) θ (eq. 7), within the URDF's ``<limit effort>``,
* q within the URDF's joint limits.

Parametrization (a finite Fourier series on a base frequency ω0, after Swevers et al.'s
optimal robot excitation): with s = ω0 t,

    q1(t) = c1 + h1 (u0 + Σ_k a_k cos ks + b_k sin ks),
    φ(t)  = tilt (w0 + Σ_k α_k cos ks + β_k sin ks),
    q2(t) = −π/2 − q1(t) + φ(t),

c1, h1 the centre and half-width of the q1 range, k = 1..K. The trajectory is periodic
with period 2π/ω0, so constraints sampled on one period (with Bernstein's bound on what a
trigonometric polynomial of degree K can do between samples) hold for all t. For a fixed
ω0 every constraint except the torque is linear in the coefficients; ω0 is scanned on a
grid and polished by a bounded scalar search, the coefficients are found by SLSQP
(multi-start, deterministic for a seed). The objective is log λ_min{Σ(horizon)}, smoothed
as a soft minimum −(1/p) log Σ λ_i^{−p} of the eigenvalues.

Velocity reversals: the package's default stack policy leaves out every window in which a
joint's velocity changes sign (:class:`rassor_pin.control.icl.StackPolicy`, ``skip_reversals``).
With ``reversals="sync"`` (default) both joints are constrained to reverse together, twice
per period (at s = 0 and s = π, so q̇_d(0) = 0: starting on the trajectory is starting
from rest), and the objective counts only the reversal-free windows; only 2Δt per period
is lost.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from ..control.icl import StackPolicy, sign_changes
from ..control.trajectory import CosineTrajectory, JointCosines
from ..dynamics.paper import batch_Y1
from ..exceptions import NonPhysicalParameterError
from ..model.loading import RobotModel
from .excitation import (
    Excitation,
    MassErrorPrediction,
    excitation,
    integral_regressors,
    mass_error_prediction,
    mass_gradient,
    noise_matrix,
)

__all__ = [
    "REVERSAL_MODES",
    "ConstraintReport",
    "DesignConstraints",
    "DesignResult",
    "DesignSettings",
    "FourierTrajectory",
    "check_constraints",
    "design_trajectory",
    "drum_tilt",
]

REVERSAL_MODES = ("sync", "free")
"""``"sync"``: both joints reverse together twice per period; ``"free"``: no such constraint."""

OBJECTIVES = ("lambda_min", "mass")
"""``"lambda_min"``: maximize (a soft minimum of) log λ_min{Σ(horizon)}; ``"mass"``: minimize
the predicted mean-square error of eq. (17) at the horizon under white q̇ and τ noise
(errors-in-variables bias + variance)."""

TORQUE_MARGIN = 0.01
"""Fraction of each torque limit kept free in the design (torque is not a trigonometric
polynomial, so the sampled constraint gets a relative margin instead of Bernstein's)."""


def drum_tilt(q: np.ndarray) -> np.ndarray:
    """Angle of the drum's centre of mass from vertical-down, q1 + q2 + π/2 wrapped to (−π, π]
    [rad], for q of shape (..., 2)."""
    q = np.asarray(q, dtype=float)
    phi = q[..., 0] + q[..., 1] + 0.5 * math.pi
    return -((-phi + math.pi) % (2 * math.pi) - math.pi)


# --- constraints -----------------------------------------------------------------------------


def _pair(value: float | Sequence[float], name: str) -> tuple[float, float]:
    if isinstance(value, int | float):
        out = (float(value), float(value))
    else:
        seq = list(value)
        if len(seq) != 2:
            raise NonPhysicalParameterError(
                f"{name} must be one number or one per joint (two), got {value!r}", name, value
            )
        out = (float(seq[0]), float(seq[1]))
    return out


def _checked_q1_range(q1_range: Sequence[float]) -> tuple[float, float]:
    lo_hi = _pair(q1_range, "q1_range")  # type: ignore[arg-type]
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise NonPhysicalParameterError(
            f"q1_range = {q1_range!r} rad must be two finite angles", "q1_range", lo_hi
        )
    if not lo < hi:
        raise NonPhysicalParameterError(
            f"q1_range = ({math.degrees(lo):.4g}°, {math.degrees(hi):.4g}°) is empty or "
            "inverted: give the lowest arm angle first, then a strictly higher one "
            "(e.g. 52 63)",
            "q1_range",
            lo_hi,
        )
    return lo_hi


def _checked_tilt(drum_tilt: float) -> float:
    tilt = float(drum_tilt)
    if not (math.isfinite(tilt) and 0.0 < tilt < 0.5 * math.pi):
        raise NonPhysicalParameterError(
            f"drum_tilt = {math.degrees(tilt) if math.isfinite(tilt) else tilt!r}° must be "
            "> 0 and < 90°: the largest angle of the drum's centre of mass from vertical "
            "(a drum held exactly vertical cannot identify G2, hence the mass)",
            "drum_tilt",
            tilt,
        )
    return tilt


def _checked_limit(values: float | Sequence[float], name: str) -> tuple[float, float]:
    pair = _pair(values, name)
    if not all(v > 0 and not math.isnan(v) for v in pair):
        raise NonPhysicalParameterError(
            f"{name} = {values!r} must be > 0 for both joints", name, values
        )
    return pair


@dataclass(frozen=True)
class DesignConstraints:
    """What a RASSOR excitation trajectory must respect (paper §V by default).

    Attributes:
        q1_range: (lowest, highest) arm angle [rad]; default 52°–63° (drum off the ground).
        drum_tilt: Largest angle of the drum's centre of mass from vertical, |q1 + q2 + π/2|
            [rad]; default 5.5° (regolith still).
        max_accel: Largest |q̈_i| [rad/s²], one number or one per joint.
        max_speed: Largest |q̇_i| [rad/s] per joint; ``None``: the URDF's ``<limit velocity>``.
        max_torque: Largest |τ_i| [N·m] per joint; ``None``: the URDF's ``<limit effort>``.

    A URDF limit that is 0 or not finite is taken as "no limit".

    Raises:
        NonPhysicalParameterError: an inverted or non-finite q1 range, a tilt <= 0 (or
            >= 90°), a limit <= 0.
    """

    q1_range: tuple[float, float] = (math.radians(52.0), math.radians(63.0))
    drum_tilt: float = math.radians(5.5)
    max_accel: float | tuple[float, float] = 5.0
    max_speed: tuple[float, float] | None = None
    max_torque: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "q1_range", _checked_q1_range(self.q1_range))
        object.__setattr__(self, "drum_tilt", _checked_tilt(self.drum_tilt))
        for name in ("max_accel", "max_speed", "max_torque"):
            values = getattr(self, name)
            if values is not None:
                object.__setattr__(self, name, _checked_limit(values, name))

    @classmethod
    def from_degrees(
        cls,
        q1_range_deg: Sequence[float] = (52.0, 63.0),
        drum_tilt_deg: float = 5.5,
        max_accel: float | tuple[float, float] = 5.0,
        max_speed: tuple[float, float] | None = None,
        max_torque: tuple[float, float] | None = None,
    ) -> DesignConstraints:
        """The same with angles in degrees (as the command line takes them)."""
        lo_hi = list(q1_range_deg)
        if len(lo_hi) != 2:
            raise NonPhysicalParameterError(
                f"q1 range needs two angles (lowest, highest) in degrees, got {q1_range_deg!r}",
                "q1_range",
                q1_range_deg,
            )
        return cls(
            (math.radians(float(lo_hi[0])), math.radians(float(lo_hi[1]))),
            math.radians(float(drum_tilt_deg)),
            max_accel,
            max_speed,
            max_torque,
        )

    def limits(self, robot: RobotModel) -> dict[str, np.ndarray]:
        """The limits in force for ``robot``: speed [rad/s], accel [rad/s²], torque [N·m]
        (inf where none), each shape (2,)."""

        def urdf(values: np.ndarray) -> np.ndarray:
            v = np.asarray(values, dtype=float).copy()
            v[~np.isfinite(v) | (v <= 0)] = np.inf
            return v

        speed = (
            urdf(robot.velocity_limit)
            if self.max_speed is None
            else np.asarray(self.max_speed, float)
        )
        torque = (
            urdf(robot.effort_limit) if self.max_torque is None else np.asarray(self.max_torque)
        )
        return {
            "speed": speed,
            "accel": np.asarray(_pair(self.max_accel, "max_accel"), dtype=float),
            "torque": np.asarray(torque, dtype=float),
        }

    def to_dict(self) -> dict[str, object]:
        """Degrees for angles, SI otherwise."""
        return {
            "q1_range_deg": [math.degrees(v) for v in self.q1_range],
            "drum_tilt_deg": math.degrees(self.drum_tilt),
            "max_accel_rad_s2": list(_pair(self.max_accel, "max_accel")),
            "max_speed_rad_s": None if self.max_speed is None else list(self.max_speed),
            "max_torque_Nm": None if self.max_torque is None else list(self.max_torque),
        }


@dataclass(frozen=True)
class ConstraintReport:
    """Margins of a trajectory to each constraint, sampled over a duration.

    Attributes:
        margins: limit − value at the worst sample, per constraint (> 0: satisfied), in the
            constraint's unit ([rad], [rad/s], [rad/s²], [N·m]); keys ``q1_low``,
            ``q1_high``, ``drum_tilt``, ``speed1``, ``speed2``, ``accel1``, ``accel2``,
            ``torque1``, ``torque2``, ``q1_joint_limits``, ``q2_joint_limits``.
        extremes: The worst values: ``q1_min``, ``q1_max``, ``tilt_max`` [rad], ``speed``,
            ``accel``, ``torque`` (per joint).
        duration: Checked span [s].
        samples: Number of samples.
    """

    margins: dict[str, float]
    extremes: dict[str, object]
    duration: float
    samples: int

    @property
    def ok(self) -> bool:
        """Every margin >= 0 (to 1e-9 of its unit)."""
        return all(m >= -1e-9 for m in self.margins.values())

    def violations(self) -> dict[str, float]:
        """The constraints with a negative margin."""
        return {k: m for k, m in self.margins.items() if m < -1e-9}


def check_constraints(
    trajectory: CosineTrajectory,
    robot: RobotModel,
    constraints: DesignConstraints | None = None,
    *,
    duration: float = 20.0,
    rate: float = 5000.0,
) -> ConstraintReport:
    """Sample ``trajectory`` over [0, duration] at ``rate`` [Hz] and measure every margin."""
    c = constraints or DesignConstraints()
    lim = c.limits(robot)
    t = np.arange(int(math.floor(duration * rate)) + 1) / rate
    q, dq, ddq = trajectory.evaluate(t)
    tau = batch_Y1(q, dq, ddq) @ robot.theta
    phi = drum_tilt(q)
    speed = np.abs(dq).max(axis=0)
    accel = np.abs(ddq).max(axis=0)
    torque = np.abs(tau).max(axis=0)
    lo, hi = robot.position_limits
    margins = {
        "q1_low": float(q[:, 0].min() - c.q1_range[0]),
        "q1_high": float(c.q1_range[1] - q[:, 0].max()),
        "drum_tilt": float(c.drum_tilt - np.abs(phi).max()),
        "speed1": float(lim["speed"][0] - speed[0]),
        "speed2": float(lim["speed"][1] - speed[1]),
        "accel1": float(lim["accel"][0] - accel[0]),
        "accel2": float(lim["accel"][1] - accel[1]),
        "torque1": float(lim["torque"][0] - torque[0]),
        "torque2": float(lim["torque"][1] - torque[1]),
        "q1_joint_limits": float(min(q[:, 0].min() - lo[0], hi[0] - q[:, 0].max())),
        "q2_joint_limits": float(min(q[:, 1].min() - lo[1], hi[1] - q[:, 1].max())),
    }
    extremes: dict[str, object] = {
        "q1_min": float(q[:, 0].min()),
        "q1_max": float(q[:, 0].max()),
        "tilt_max": float(np.abs(phi).max()),
        "speed": speed.tolist(),
        "accel": accel.tolist(),
        "torque": torque.tolist(),
    }
    return ConstraintReport(margins, extremes, float(t[-1]), int(t.size))


# --- the Fourier parametrization -------------------------------------------------------------


@dataclass(frozen=True)
class FourierTrajectory:
    """q1 and the drum tilt φ as Fourier series on one base frequency (module docstring).

    Attributes:
        omega: Base angular frequency ω0 [rad/s].
        q1: (offset, a_1..a_K, b_1..b_K) of q1 [rad]: q1 = q1[0] + Σ a_k cos kω0t + b_k sin kω0t.
        tilt: The same for φ = q1 + q2 + π/2 [rad].
    """

    omega: float
    q1: tuple[float, ...]
    tilt: tuple[float, ...]

    @property
    def harmonics(self) -> int:
        """K."""
        return (len(self.q1) - 1) // 2

    @property
    def period(self) -> float:
        """2π/ω0 [s]."""
        return 2 * math.pi / self.omega

    def trajectory(self) -> CosineTrajectory:
        """As offset + Σ A cos(ω t + φ) per joint, q2 = −π/2 − q1 + φ."""
        K = self.harmonics
        c1 = np.asarray(self.q1, dtype=float)
        cp = np.asarray(self.tilt, dtype=float)
        c2 = cp - c1
        offset2 = -0.5 * math.pi + float(c2[0])

        def terms(c: np.ndarray) -> tuple[tuple[float, float, float], ...]:
            out = []
            for k in range(1, K + 1):
                a, b = float(c[k]), float(c[K + k])
                amp = math.hypot(a, b)
                if amp > 1e-12:
                    out.append((amp, k * self.omega, math.atan2(-b, a)))
            return tuple(out)

        return CosineTrajectory(
            JointCosines(float(c1[0]), terms(c1)), JointCosines(offset2, terms(c2))
        )


def _basis(s: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[1, cos ks, sin ks] and its first and second derivatives in s, each (n, 1 + 2K)."""
    k = np.arange(1, K + 1)
    ks = np.outer(s, k)
    c, sn = np.cos(ks), np.sin(ks)
    one = np.ones((s.size, 1))
    zero = np.zeros((s.size, 1))
    B = np.hstack([one, c, sn])
    dB = np.hstack([zero, -k * sn, k * c])
    ddB = np.hstack([zero, -(k**2) * c, -(k**2) * sn])
    return B, dB, ddB


# --- the design --------------------------------------------------------------------------------


@dataclass(frozen=True)
class DesignSettings:
    """What the optimizer optimizes, and how hard it works.

    Attributes:
        horizon: The objective is evaluated on the stack at this time [s].
        objective: ``"mass"`` (default) or ``"lambda_min"``, see :data:`OBJECTIVES`.
        harmonics: K, harmonics of ω0 per joint.
        omega_range: Bounds of ω0 [rad/s].
        omega_grid: ω0 values scanned (log-spaced over ``omega_range``).
        starts: SLSQP starts at each of the two best (ω0, direction) pairs of the scan.
        polish: Polish the best ω0 by a bounded scalar search.
        rate: Sample rate of the objective's stack [Hz] (weight scaled to 1 per 1 kHz).
        grid: Constraint samples per period.
        maxiter: SLSQP iterations per start.
        softmin_power: p of the soft minimum −(1/p) log Σ λ_i^{−p} (``"lambda_min"``).
        reversals: ``"sync"`` or ``"free"``, see :data:`REVERSAL_MODES`.
        skip_reversals: Count only windows without a velocity reversal in the objective (as
            the default cumulative stack does); with ``"sync"`` only (the reversal times are
            then known, so the objective stays smooth).
        reversal_margin: With ``"sync"``, |q̇_i| >= this × ω0 × min(h1, tilt) × |sin ω0t|:
            the joints leave a reversal promptly (noise on q̇ then flips its sign only
            briefly).
        seed: Seed of the random starts.
        window: Δt of the stack [s].
        dq_noise_std: σ of white noise on q̇ [rad/s] per 1 kHz sample (``"mass"``).
        tau_noise_std: σ of white noise on τ [N·m] per 1 kHz sample (``"mass"``).
    """

    horizon: float = 20.0
    objective: str = "mass"
    harmonics: int = 3
    omega_range: tuple[float, float] = (0.6, 8.0)
    omega_grid: int = 6
    starts: int = 3
    polish: bool = True
    rate: float = 100.0
    grid: int = 128
    maxiter: int = 150
    softmin_power: float = 8.0
    reversals: str = "sync"
    skip_reversals: bool = True
    reversal_margin: float = 0.1
    seed: int = 0
    window: float = 0.2
    dq_noise_std: float = 1e-3
    tau_noise_std: float = 0.01

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective = {self.objective!r} is not one of {OBJECTIVES}")
        if self.reversals not in REVERSAL_MODES:
            raise ValueError(f"reversals = {self.reversals!r} is not one of {REVERSAL_MODES}")
        if not (self.horizon > self.window and math.isfinite(self.horizon)):
            raise ValueError(f"horizon = {self.horizon!r} s must exceed Δt = {self.window} s")
        lo, hi = self.omega_range
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(f"omega_range = {self.omega_range!r} rad/s must be 0 < lo <= hi")
        for name in ("harmonics", "omega_grid", "starts", "grid", "maxiter"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be >= 1")
        for name in ("dq_noise_std", "tau_noise_std"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"{name} = {v!r} must be >= 0")
        if self.grid < 8 * self.harmonics:
            raise ValueError(f"grid = {self.grid} must be >= 8 × harmonics")

    @classmethod
    def fast(cls, **overrides: object) -> DesignSettings:
        """A quicker, smaller search (the command line's ``--fast``, notebooks): three base
        frequencies, one start each, no polish; ~3–8 s instead of ~15–30 s."""
        base: dict[str, object] = {
            "omega_grid": 3,
            "starts": 1,
            "maxiter": 60,
            "grid": 96,
            "polish": False,
        }
        base.update(overrides)
        return cls(**base)  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class DesignResult:
    """The optimised trajectory and how it was found.

    Attributes:
        fourier: The optimum in the Fourier parametrization.
        trajectory: The same as offset + sum of cosines (scenario form).
        objective: The minimized value at the design rate: −(soft min of log λ) for
            ``"lambda_min"``, log(predicted mass error² [kg²]) for ``"mass"``.
        log_lambda_min: log λ_min{Σ(horizon)} at the design rate (the windows counted by
            the design: reversal-free if ``settings.skip_reversals``).
        excitation: :func:`rassor_pin.design.excitation.excitation` at 1 kHz over the horizon
            (weighted by the ``policy`` given, default 1 per sample, every window).
        prediction: :func:`rassor_pin.design.excitation.mass_error_prediction` over the horizon
            with the settings' noise levels.
        constraints: The constraints designed for.
        report: :func:`check_constraints` over max(horizon, one period) at 5 kHz.
        settings: The optimizer settings.
        evaluations: Objective evaluations.
        solves: Successful SLSQP solves.
        wall_s: Wall-clock time [s].
        scan: (ω0, best objective) per scanned base frequency.
    """

    fourier: FourierTrajectory
    trajectory: CosineTrajectory
    objective: float
    log_lambda_min: float
    excitation: Excitation
    prediction: MassErrorPrediction
    constraints: DesignConstraints
    report: ConstraintReport
    settings: DesignSettings
    evaluations: int
    solves: int
    wall_s: float
    scan: tuple[tuple[float, float], ...] = field(default=())


def _q1_band(robot: RobotModel, c: DesignConstraints) -> tuple[float, float]:
    """The q1 range allowed by both the constraints and the URDF's joint limits [rad]."""
    plo, phi_ = robot.position_limits
    lo, hi = max(c.q1_range[0], float(plo[0])), min(c.q1_range[1], float(phi_[0]))
    if not lo < hi:
        raise NonPhysicalParameterError(
            f"q1_range {[math.degrees(v) for v in c.q1_range]}° lies outside the URDF's "
            f"joint limits {[math.degrees(float(plo[0])), math.degrees(float(phi_[0]))]}°",
            "q1_range",
            c.q1_range,
        )
    return lo, hi


def _adjoint_weights(
    R: np.ndarray, n: int, m: int, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights of the samples' P and Y4 in d tr(W Σ), from R_k = 𝒴_k W (shape (n − m, 2, 9),
    zero in skipped windows), for n samples, windows of m periods h [s]: (aP, aY, Ω), Ω_l the
    sum of R over the windows that hold the interval [t_{l−1}, t_l]."""
    # Weights of P_j: +R_{j−m} (j >= m), −R_j (j <= n − m − 1).
    aP = np.zeros((n, 2, 9))
    aP[m:] += R
    aP[: n - m] -= R
    # Interval l = [t_{l−1}, t_l] (l = 1..n−1) is in windows i = l − m .. l − 1.
    cs = np.zeros((n - m + 1, 2, 9))
    np.cumsum(R, axis=0, out=cs[1:])
    l = np.arange(1, n)
    stop_i = np.clip(l - 1, -1, n - m - 1) + 1
    start_i = np.minimum(np.clip(l - m, 0, n - m), stop_i)
    Om = cs[stop_i] - cs[start_i]
    aY = np.zeros((n, 2, 9))
    aY[:-1] += 0.5 * h * Om
    aY[1:] += 0.5 * h * Om
    return aP, aY, Om


def _state_gradient(
    q: np.ndarray, dq: np.ndarray, aP: np.ndarray, aY: np.ndarray, Om: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """∂/∂(q1, q2, q̇1, q̇2) of ⟨aP, P⟩ + ⟨aY, Y4⟩ per sample (the paper's P and Y4 of eq. 25,
    with the Coulomb columns' exact integration over sign changes)."""
    q1, q2 = q[:, 0], q[:, 1]
    v1, v2 = dq[:, 0], dq[:, 1]
    c2, s2 = np.cos(q2), np.sin(q2)
    s1, s12 = np.sin(q1), np.sin(q1 + q2)
    g_q1 = -s1 * aY[:, 0, 3] - s12 * (aY[:, 0, 4] + aY[:, 1, 4])
    g_q2 = (
        -s2 * (2 * v1 + v2) * aP[:, 0, 2]
        - s2 * v1 * aP[:, 1, 2]
        - s12 * (aY[:, 0, 4] + aY[:, 1, 4])
        + c2 * v1 * (v1 + v2) * aY[:, 1, 2]
    )
    g_v1 = (
        aP[:, 0, 0]
        + 2 * c2 * aP[:, 0, 2]
        + aP[:, 1, 1]
        + c2 * aP[:, 1, 2]
        + s2 * (2 * v1 + v2) * aY[:, 1, 2]
        + aY[:, 0, 5]
    )
    g_v2 = aP[:, 0, 1] + c2 * aP[:, 0, 2] + aP[:, 1, 1] + s2 * v1 * aY[:, 1, 2] + aY[:, 1, 6]
    # Coulomb columns in an interval where q̇_i changes sign: h σ0 (2f − 1) with
    # f = |v0| / (|v0| + |v1|) (the crossing's position), a function of v0 and v1.
    for i, g_v in enumerate((g_v1, g_v2)):
        a0, b0 = np.abs(dq[:-1, i]), np.abs(dq[1:, i])
        cross = sign_changes(dq[:-1, i], dq[1:, i]) & (a0 > 0) & (b0 > 0)
        if cross.any():
            wgt = Om[:, i, 7 + i] * cross * 2 * h / np.where(cross, (a0 + b0) ** 2, 1.0)
            g_v[:-1] += wgt * b0
            g_v[1:] += wgt * a0
    return g_q1, g_q2, g_v1, g_v2


class _Problem:
    """The coefficient problem at one ω0: linear constraints, torque, objective."""

    def __init__(
        self,
        robot: RobotModel,
        constraints: DesignConstraints,
        settings: DesignSettings,
        omega: float,
        kappa: float,
    ) -> None:
        self.settings = settings
        self.omega = omega
        self.kappa = kappa
        self.K = settings.harmonics
        self.nc = 1 + 2 * self.K
        lo, hi = _q1_band(robot, constraints)
        self.c1, self.h1 = 0.5 * (lo + hi), 0.5 * (hi - lo)
        self.tilt = constraints.drum_tilt
        self.theta = robot.theta
        lim = constraints.limits(robot)
        s = 2 * math.pi * np.arange(settings.grid) / settings.grid
        self._grid = _basis(s, self.K)
        self.G, self.g, self.E = self._linear_constraints(robot, lim, s, (lo, hi))
        # Torque on the grid: τ_i(x) must stay within (1 − margin) of its limit.
        self.tau_lim = lim["torque"] * (1 - TORQUE_MARGIN)
        self._objective_samples()
        self._grad_m = mass_gradient(self.theta, robot.constants.g)
        self.evaluations = 0

    def _linear_constraints(
        self,
        robot: RobotModel,
        lim: dict[str, np.ndarray],
        s: np.ndarray,
        q1_band: tuple[float, float],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Rows G x + g >= 0 (unit normals) and equalities E x = 0 of every linear constraint
        on the grid s: q1 and tilt bands, speed and acceleration, q2's joint limits, the
        synchronized reversals; Bernstein's bound keeps them between samples."""
        N, K = s.size, self.K
        B, dB, ddB = self._grid
        bern = (2 * math.pi / N * K) ** 2 / 8  # Bernstein: |f''| <= K² ||f||, between samples
        Z = np.zeros_like(B)
        L1, Lp = np.hstack([self.h1 * B, Z]), np.hstack([Z, self.tilt * B])
        w, w2 = self.omega, self.omega**2
        D1 = w * np.hstack([self.h1 * dB, Z])
        A1 = w2 * np.hstack([self.h1 * ddB, Z])
        D2 = w * np.hstack([Z, self.tilt * dB]) - D1
        A2 = w2 * np.hstack([Z, self.tilt * ddB]) - A1
        rows: list[np.ndarray] = []
        rhs: list[np.ndarray] = []

        def band(M: np.ndarray, limit: float, offset: float = 0.0) -> None:
            # |offset + M x| <= limit  →  limit − offset ∓ M x >= 0
            if not math.isfinite(limit):
                return
            rows.extend([-M, M])
            rhs.extend([np.full(N, limit - offset), np.full(N, limit + offset)])

        band(L1, self.h1 * (1 - 2 * bern))  # q1 − c1 within ±h1 (offset included: ||f|| <= 2)
        band(Lp, self.tilt * (1 - 2 * bern))
        for i, (D, A) in enumerate(((D1, A1), (D2, A2))):
            band(D, float(lim["speed"][i]) * (1 - bern))
            band(A, float(lim["accel"][i]) * (1 - bern))
        # q2 = −π/2 − c1 + L2 x within the URDF's limits, if the bands alone do not ensure it.
        lo, hi = q1_band
        plo, phi_ = (float(v[1]) for v in robot.position_limits)
        if -0.5 * math.pi - hi - self.tilt < plo or -0.5 * math.pi - lo + self.tilt > phi_:
            mid2, half2 = 0.5 * (plo + phi_), 0.5 * (phi_ - plo)
            band(Lp - L1, half2 * (1 - 2 * bern), offset=-0.5 * math.pi - self.c1 - mid2)
        E = None
        if self.settings.reversals == "sync":
            E = self._sync_reversals(s, D1, D2, rows, rhs)
        G, g = np.vstack(rows), np.concatenate(rhs)
        # Unit rows, without the empty ones (sin s = 0): SLSQP's subproblem is then well scaled.
        norm = np.linalg.norm(G, axis=1)
        used = norm > 1e-9 * norm.max()
        return G[used] / norm[used, None], g[used] / norm[used], E

    def _sync_reversals(
        self,
        s: np.ndarray,
        D1: np.ndarray,
        D2: np.ndarray,
        rows: list[np.ndarray],
        rhs: list[np.ndarray],
    ) -> np.ndarray:
        """Append the rows "q̇_i has the sign of κ_i sin s, and leaves 0 promptly"; return the
        equalities q̇(0) = q̇(π) = 0 for both joints."""
        sn = np.sin(s)[:, None]
        eps = self.settings.reversal_margin * self.omega * min(self.h1, self.tilt)
        for D, sign in ((D1, 1.0), (D2, self.kappa)):
            rows.append(sign * D * sn)
            rhs.append(-eps * sn[:, 0] ** 2)
        _, dB0, _ = _basis(np.array([0.0, math.pi]), self.K)
        z0 = np.zeros_like(dB0)
        E = np.vstack([np.hstack([dB0, z0]), np.hstack([z0, dB0])])
        E[np.abs(E) < 1e-12] = 0.0
        return E

    def _objective_samples(self) -> None:
        """The objective's samples in time, the windows it counts and how often each sample
        ends one of them."""
        st, omega = self.settings, self.omega
        dt = 1.0 / st.rate
        n = int(math.floor(st.horizon * st.rate + 1e-9)) + 1
        t = np.arange(n) * dt
        self.Bt, dBt, _ = _basis(omega * t, self.K)
        self.dBt = omega * dBt
        self.dt = dt
        self.weight = 1000.0 / st.rate
        m = round(st.window / dt)
        keep = np.ones(n - m, dtype=bool)
        if st.reversals == "sync" and st.skip_reversals:
            # Reversals at t = jπ/ω0 (j >= 1) spoil the windows ending in [t_r, t_r + Δt].
            j = np.arange(1, int(st.horizon * omega / math.pi) + 1)
            k_r = np.ceil(j * math.pi / omega / dt - 1e-9).astype(int)
            for k in k_r:
                keep[max(k - m, 0) : max(k, 0)] = False
            keep[:1] = False  # the window containing the start (q̇ = 0)
        self.keep = keep
        count = np.zeros(n)
        kept = np.flatnonzero(keep)
        np.add.at(count, kept + m, 1.0)
        np.add.at(count, kept, 1.0)
        self._count = count  # how often each sample is a window end (for N)

    # -- maps --------------------------------------------------------------------------------
    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[: self.nc], x[self.nc :]

    def fourier(self, x: np.ndarray) -> FourierTrajectory:
        x1, xp = self.split(np.asarray(x, dtype=float))
        c1 = self.h1 * x1
        c1[0] += self.c1
        return FourierTrajectory(self.omega, tuple(map(float, c1)), tuple(self.tilt * xp))

    def states(self, x: np.ndarray, B: np.ndarray, dB: np.ndarray) -> tuple[np.ndarray, ...]:
        x1, xp = self.split(x)
        q1 = self.c1 + self.h1 * (B @ x1)
        ph = self.tilt * (B @ xp)
        dq1 = self.h1 * (dB @ x1)
        dph = self.tilt * (dB @ xp)
        q = np.column_stack([q1, -0.5 * math.pi - q1 + ph])
        dq = np.column_stack([dq1, dph - dq1])
        return q, dq

    # -- constraints --------------------------------------------------------------------------
    def linear(self, x: np.ndarray) -> np.ndarray:
        return self.G @ x + self.g

    def torque(self, x: np.ndarray) -> np.ndarray:
        B, dB, ddB = self._grid
        w = self.omega
        q, dq = self.states(x, B, w * dB)
        x1, xp = self.split(x)
        a1 = w * w * self.h1 * (ddB @ x1)
        ap = w * w * self.tilt * (ddB @ xp)
        ddq = np.column_stack([a1, ap - a1])
        tau = batch_Y1(q, dq, ddq) @ self.theta
        out = []
        for i in (0, 1):
            if math.isfinite(self.tau_lim[i]):
                out.extend([self.tau_lim[i] - tau[:, i], self.tau_lim[i] + tau[:, i]])
        return np.concatenate(out) if out else np.ones(1)

    def torque_jac(self, x: np.ndarray) -> np.ndarray:
        f0 = self.torque(x)
        J = np.empty((f0.size, x.size))
        h = 1e-7
        for j in range(x.size):
            xj = x.copy()
            xj[j] += h
            J[:, j] = (self.torque(xj) - f0) / h
        return J

    # -- objective ---------------------------------------------------------------------------
    def _stack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        q, dq = self.states(x, self.Bt, self.dBt)
        # windows from t_m = Δt on (the adjoint below is written for that indexing)
        m = round(self.settings.window / self.dt)
        calY = integral_regressors(q, dq, self.dt, self.settings.window, first=m)
        calY[~self.keep] = 0.0
        Y = calY.reshape(-1, calY.shape[-1])
        return self.weight * (Y.T @ Y), calY, q, dq

    def sigma(self, x: np.ndarray) -> np.ndarray:
        return self._stack(x)[0]

    def _noise(self, q: np.ndarray) -> np.ndarray:
        """N of :func:`rassor_pin.design.excitation.noise_matrix` for the kept windows."""
        return self.weight * noise_matrix(q, self._count, self.settings.dq_noise_std)

    def _soft(self, S: np.ndarray) -> tuple[float, np.ndarray]:
        """Soft minimum of log λ(S) and its gradient with respect to S (symmetric)."""
        lam, V = np.linalg.eigh(S)
        lam = np.clip(lam, 1e-300, None)
        p = self.settings.softmin_power
        ll = np.log(lam)
        e = np.exp(-p * (ll - ll[0]))
        soft = float(ll[0] - math.log(float(e.sum())) / p)
        dlam = e / e.sum() / lam  # ∂soft/∂λ_i = λ_i^{−p−1} / Σ λ^{−p}
        return soft, (V * dlam) @ V.T

    def _value(self, S: np.ndarray, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray | None]:
        """The objective (minimized) and its gradients with respect to S and N."""
        if self.settings.objective == "lambda_min":
            soft, W = self._soft(S)
            return -soft, -W, None
        # Predicted mean-square error of eq. (17) [kg²]: errors-in-variables bias
        # β = ∇mᵀ b, b = −(S + N)⁻¹ N θ, and variance from torque noise,
        # V = (Δt σ_τ)² ∇mᵀ S⁻¹ ∇m (σ_τ per 1 kHz sample, Σ with weight 1 per 1 kHz sample;
        # windows overlapping by Δt, 𝒴 slowly varying).
        N = self._noise(q)
        gm, th = self._grad_m, self.theta
        A = S + N

        def inv(M: np.ndarray) -> np.ndarray:  # eigenvalues floored: far from identifiable
            lam, V = np.linalg.eigh(M)
            lam = np.maximum(lam, 1e-12 * max(float(lam[-1]), 1e-300))
            return (V / lam) @ V.T

        Ai, Si = inv(A), inv(S)
        u, z, us = Ai @ gm, Ai @ (N @ th), Si @ gm
        beta = -float(gm @ z)
        c = (self.settings.window * self.settings.tau_noise_std) ** 2  # Σ is per 1 kHz sample
        var = c * float(gm @ us)
        total = beta * beta + var + 1e-300
        zu = np.outer(z, u)
        zt = np.outer(z - th, u)
        W_S = (2 * beta * 0.5 * (zu + zu.T) - c * np.outer(us, us)) / total
        W_N = 2 * beta * 0.5 * (zt + zt.T) / total
        return math.log(total), W_S, W_N

    def objective(self, x: np.ndarray) -> float:
        """The value minimized: −(soft min of log λ{Σ}) or log(predicted mass error²)."""
        self.evaluations += 1
        S, _, q, _ = self._stack(x)
        return self._value(S, q)[0]

    def objective_and_gradient(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """The objective and its exact gradient (adjoint of eq. 25 along the samples).

        d f = tr(W dΣ) (+ tr(W_N dN)), dΣ = 2w Σ_k sym(𝒴_kᵀ d𝒴_k), and
        d𝒴_k = dP_k − dP_{k−m} + Σ_{l in window k} d inc_l: the weights of dP and dY4 at
        every sample follow from window sums of R_k = 𝒴_k W; the chain rule through
        (q, q̇) and the linear basis finishes. The Coulomb columns are piecewise constant
        except in an interval where q̇ changes sign (the crossing's position moves).
        """
        self.evaluations += 1
        S, calY, q, dq = self._stack(x)
        f, W, W_N = self._value(S, q)
        m = round(self.settings.window / self.dt)
        aP, aY, Om = _adjoint_weights(calY @ W, q.shape[0], m, self.dt)
        g_q1, g_q2, g_v1, g_v2 = (
            2.0 * self.weight * g for g in _state_gradient(q, dq, aP, aY, Om, self.dt)
        )
        if W_N is not None:
            # N depends on q2 through cos q2: tr(W_N ∂A/∂c2) = 4 W02 + 4 W12 + 12 c2 W22.
            c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
            tr = 4 * W_N[0, 2] + 4 * W_N[1, 2] + 12 * c2 * W_N[2, 2]
            g_q2 = g_q2 + self.weight * self.settings.dq_noise_std**2 * self._count * tr * -s2
        # q1 = c1 + h1 B x1, q2 = −π/2 − q1 + tilt B xφ (and the same with dB for q̇).
        gx1 = self.h1 * (self.Bt.T @ (g_q1 - g_q2) + self.dBt.T @ (g_v1 - g_v2))
        gxp = self.tilt * (self.Bt.T @ g_q2 + self.dBt.T @ g_v2)
        return f, np.concatenate([gx1, gxp])

    def log_lambda_min(self, x: np.ndarray) -> float:
        return float(math.log(max(np.linalg.eigvalsh(self.sigma(x))[0], 1e-300)))

    def feasible(self, x: np.ndarray, tol: float = 1e-7) -> bool:
        ok = bool(np.all(self.linear(x) >= -tol) and np.all(self.torque(x) >= -tol))
        if ok and self.E is not None:
            ok = bool(np.all(np.abs(self.E @ x) <= 1e-9 + tol))
        return ok

    def solve(self, x0: np.ndarray) -> tuple[np.ndarray, float] | None:
        """SLSQP from x0 with constraint generation: only the rows within reach of being
        active are passed (SLSQP's cost grows with their number); rows that turn out
        violated are added and the solve repeated. Returns (x, objective) or ``None``."""
        x = np.asarray(x0, dtype=float)
        sel = self.linear(x) < SELECT_SLACK
        use_tau = bool(self.torque(x).min() < SELECT_TORQUE * np.min(self.tau_lim))
        bounds = [(-1.0, 1.0)] * x.size
        for _ in range(6):
            G, g = self.G[sel], self.g[sel]
            cons: list[dict[str, object]] = [
                {"type": "ineq", "fun": lambda x, G=G, g=g: G @ x + g, "jac": lambda x, G=G: G}
            ]
            if use_tau:
                cons.append({"type": "ineq", "fun": self.torque, "jac": self.torque_jac})
            if self.E is not None:
                cons.append(
                    {"type": "eq", "fun": lambda x, E=self.E: E @ x, "jac": lambda x, E=self.E: E}
                )
            res = optimize.minimize(
                self.objective_and_gradient,
                x,
                jac=True,
                method="SLSQP",
                bounds=bounds,
                constraints=cons,
                options={"maxiter": self.settings.maxiter, "ftol": 1e-7},
            )
            x = np.asarray(res.x, dtype=float)
            lin = self.linear(x)
            tau_bad = bool(self.torque(x).min() < 0) and not use_tau
            if self.feasible(x) and not tau_bad:
                return x, self.objective(x)
            grow = (lin < 0.1 * SELECT_SLACK) & ~sel
            if not grow.any() and not tau_bad and use_tau:
                break
            sel |= grow
            use_tau = use_tau or tau_bad
        return None


SELECT_SLACK = 0.25
"""Linear constraint rows (unit normals, x in [−1, 1]) within this distance of active at the
start are passed to SLSQP; more are added when violated."""
SELECT_TORQUE = 0.3
"""Torque constraints are passed when some torque is within this fraction of its limit."""


def _initial(problem: _Problem, rng: np.random.Generator) -> np.ndarray:
    """A start that reverses at s = 0, π: q1 ∝ −cos s, φ ∝ −cos s (smaller than q1 when q2
    moves against q1, larger when with it), plus small random higher harmonics."""
    K, nc = problem.K, problem.nc
    ratio = problem.h1 / problem.tilt  # physical q1 amplitude per unit of φ's
    x = np.zeros(2 * nc)
    x1, xp = x[:nc], x[nc:]
    # q̇1 has the sign of sin s (the sync constraint's orientation): q1 ∝ −cos s.
    if problem.kappa < 0:
        x1[1] = -0.7
        xp[1] = -rng.uniform(-0.8, min(0.8, 0.6 * ratio))
    else:
        x1[1] = -0.3 * min(1.0, 1.0 / ratio)
        xp[1] = -0.9
    xp[0] = rng.uniform(-0.3, 0.3)
    extra = np.zeros(2 * nc)
    if K > 1:
        extra[2 : K + 1] = rng.normal(0.0, 0.03, K - 1)
        extra[nc + 2 : nc + K + 1] = rng.normal(0.0, 0.05, K - 1)
    for _ in range(30):
        y = x + extra
        if np.all(problem.linear(y) >= 0) and np.all(problem.torque(y) >= 0):
            return y
        extra *= 0.5
        if np.all(extra == 0) or np.abs(extra).max() < 1e-6:
            x[1:nc] *= 0.8  # a slower start for tight speed/accel/torque limits
            x[nc + 1 :] *= 0.8
    return x + extra


def _check_static(robot: RobotModel, c: DesignConstraints) -> None:
    """Refuse at once if the torque limits cannot even hold the robot still anywhere in the
    allowed ranges (a periodic motion's torque averages about its static torque)."""
    lim = c.limits(robot)["torque"] * (1 - TORQUE_MARGIN)
    q1 = np.linspace(c.q1_range[0], c.q1_range[1], 41)
    phi = np.linspace(-c.drum_tilt, c.drum_tilt, 21)
    Q1, PH = np.meshgrid(q1, phi)
    q = np.column_stack([Q1.ravel(), -0.5 * math.pi - Q1.ravel() + PH.ravel()])
    z = np.zeros_like(q)
    tau = batch_Y1(q, z, z) @ robot.theta
    if not np.any(np.all(np.abs(tau) <= lim, axis=1)):
        need = np.abs(tau).min(axis=0)
        raise NonPhysicalParameterError(
            "no trajectory satisfies the constraints: holding the arm still anywhere in "
            f"q1 {[round(math.degrees(v), 3) for v in c.q1_range]}° with the drum within "
            f"±{math.degrees(c.drum_tilt):.3g}° of vertical takes at least "
            f"{need.round(3).tolist()} N·m, above the torque limits "
            f"{c.limits(robot)['torque'].tolist()} N·m (less {TORQUE_MARGIN:.0%} margin)",
            "max_torque",
            c.limits(robot)["torque"].tolist(),
        )


def design_trajectory(
    robot: RobotModel,
    constraints: DesignConstraints | None = None,
    settings: DesignSettings | None = None,
    *,
    threshold: float = 1.0,
    policy: StackPolicy | None = None,
    progress: Callable[[int], None] | None = None,
) -> DesignResult:
    """Find the most exciting trajectory within ``constraints`` (module docstring).

    Search: every ω0 of a log-spaced grid and both relative reversal directions of the
    joints, one start each; then ``starts`` more random starts at the two best; then a
    bounded scalar search on ω0 around the best (warm-started). Deterministic for a seed.

    Args:
        robot: The robot (true θ for the torque, URDF limits, g for eq. 17).
        constraints: Defaults to the paper's §V constraints.
        settings: Optimizer settings (:meth:`DesignSettings.fast` for a quick search).
        threshold: λ_min threshold for the result's time to threshold [units of Σ].
        policy: Weighting of the reported excitation (``None``: 1 per 1 kHz sample).
        progress: Called with the number of local optimisations done after each one.

    Raises:
        NonPhysicalParameterError: constraints that admit no trajectory (e.g. a torque
            limit below the static torque somewhere in the q1 range).
    """
    c = constraints or DesignConstraints()
    st = settings or DesignSettings()
    start = time.perf_counter()
    _check_static(robot, c)
    search = _Search(robot, c, st, progress)
    lo, hi = st.omega_range
    omegas = np.geomspace(lo, hi, st.omega_grid) if st.omega_grid > 1 else np.array([lo])
    scan = search.scan(omegas)
    if st.starts > 1:  # more starts where it looks best (the two best (ω0, κ) pairs)
        for omega, kappa in search.best_pairs(2):
            search.run(omega, kappa, (), st.starts - 1)
    if st.polish and len(omegas) > 1:
        search.polish(omegas)
    val, _, _, x, prob = search.best()
    return _result(robot, c, st, prob, x, val, search, scan, threshold, policy, start)


_Found = tuple[float, float, float, np.ndarray, _Problem]
"""(value minimized, ω0, κ, x, problem) of one successful local optimisation."""


class _Search:
    """The local optimisations of :func:`design_trajectory` and what they found."""

    def __init__(
        self,
        robot: RobotModel,
        c: DesignConstraints,
        st: DesignSettings,
        progress: Callable[[int], None] | None,
    ) -> None:
        self.robot, self.c, self.st, self.progress = robot, c, st, progress
        self.rng = np.random.default_rng(st.seed)
        self.evaluations = 0
        self.solves = 0
        self.found: list[_Found] = []

    def run(self, omega: float, kappa: float, x0s: Sequence[np.ndarray], n_rand: int) -> None:
        """SLSQP at ω0 and κ from each of ``x0s`` and from ``n_rand`` random starts."""
        prob = _Problem(self.robot, self.c, self.st, float(omega), kappa)
        for x0 in [*x0s, *(_initial(prob, self.rng) for _ in range(n_rand))]:
            out = prob.solve(x0)
            if out is not None:
                self.found.append((out[1], float(omega), kappa, out[0], prob))
            self.solves += 1
            if self.progress is not None:
                self.progress(self.solves)
        self.evaluations += prob.evaluations

    def scan(self, omegas: np.ndarray) -> list[tuple[float, float]]:
        """One start at every ω0 and reversal direction; (ω0, best value) per ω0."""
        kappas = (-1.0, 1.0) if self.st.reversals == "sync" else (-1.0,)
        for omega in omegas:
            for kappa in kappas:
                self.run(float(omega), kappa, (), 1)
        if not self.found:
            robot, c = self.robot, self.c
            raise NonPhysicalParameterError(
                "no trajectory satisfies the constraints "
                f"{c.to_dict()} for this robot (torque limits {robot.effort_limit.tolist()} "
                f"N·m, speed limits {robot.velocity_limit.tolist()} rad/s): widen them",
                "constraints",
                c.to_dict(),
            )
        scan = []
        for omega in omegas:
            vals = [f[0] for f in self.found if f[1] == float(omega)]
            scan.append((float(omega), min(vals) if vals else math.inf))
        return scan

    def best_pairs(self, count: int) -> list[tuple[float, float]]:
        """The ``count`` best distinct (ω0, κ) pairs found so far."""
        seen: list[tuple[float, float]] = []
        for f in sorted(self.found, key=lambda f: f[0]):
            if (f[1], f[2]) not in seen:
                seen.append((f[1], f[2]))
            if len(seen) == count:
                break
        return seen

    def best(self) -> _Found:
        return min(self.found, key=lambda f: f[0])

    def polish(self, omegas: np.ndarray) -> None:
        """A bounded scalar search on ω0 between the best's neighbours on the grid,
        warm-started from the best coefficients."""
        best = self.best()
        i = int(np.argmin(np.abs(omegas - best[1])))
        a = float(omegas[max(i - 1, 0)])
        b = float(omegas[min(i + 1, len(omegas) - 1)])
        kappa, x_best = best[2], best[3]

        def value(omega: float) -> float:
            n_before = len(self.found)
            self.run(omega, kappa, (x_best,), 0)
            return self.found[-1][0] if len(self.found) > n_before else 1e3

        optimize.minimize_scalar(
            value, bounds=(a, b), method="bounded", options={"xatol": 0.01 * best[1]}
        )


def _result(
    robot: RobotModel,
    c: DesignConstraints,
    st: DesignSettings,
    prob: _Problem,
    x: np.ndarray,
    val: float,
    search: _Search,
    scan: list[tuple[float, float]],
    threshold: float,
    policy: StackPolicy | None,
    start: float,
) -> DesignResult:
    """The design result of the optimum x of ``prob``: its excitation at 1 kHz, constraint
    report and predicted mass error."""
    fourier = prob.fourier(x)
    traj = fourier.trajectory()
    ex = excitation(traj, horizon=st.horizon, policy=policy, threshold=threshold)
    report = check_constraints(traj, robot, c, duration=max(st.horizon, fourier.period))
    prediction = mass_error_prediction(
        traj,
        robot.theta,
        robot.constants.g,
        horizon=st.horizon,
        dq_noise_std=st.dq_noise_std,
        tau_noise_std=st.tau_noise_std,
        window=st.window,
        skip_reversals=st.skip_reversals,
    )
    return DesignResult(
        fourier=fourier,
        trajectory=traj,
        objective=val,
        log_lambda_min=prob.log_lambda_min(x),
        excitation=ex,
        prediction=prediction,
        constraints=c,
        report=report,
        settings=st,
        evaluations=search.evaluations,
        solves=len(search.found),
        wall_s=time.perf_counter() - start,
        scan=tuple(scan),
    )
