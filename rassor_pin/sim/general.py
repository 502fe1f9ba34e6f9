"""The fixed-rate closed loop of any fixed-base URDF: Pinocchio ABA plant with friction, the
general ICL controller, optional sensor noise, and the payload masses it estimates.

Each control period h = 1/rate:

1. the sensors read the plant (q, q̇, with optional white noise) and the torque applied over
   the last period (optional white noise);
2. :class:`~rassor_pin.control.general_controller.GeneralICLController` returns τ for
   [t, t + h), held constant (zero-order hold), clipped at the effort limits if asked;
3. the plant q̈ = ABA(q, q̇, τ − F_v q̇ − F_s sgn q̇) is integrated over h by RK4 in
   ``substeps`` steps, the Coulomb sign held per step and each velocity reversal located
   (regula falsi), as the 2-joint plant does.

Payload masses (:class:`PayloadTracker`): the online estimate m̂_p(t) is the payload model's
fit of θ̂(t) in the metric of the stack S(t), every ``mass_every`` periods (held between);
the final estimate with σ and the identifiable
flag is :func:`~rassor_pin.estimation.payloads.fit_payloads` on the controller's history
stack.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.gains_scaling import GeneralGains, default_gains
from ..control.general_controller import GeneralICLController
from ..control.general_trajectory import MultiCosineTrajectory
from ..control.icl import StackData
from ..dynamics.base_params import BaseParameters, UrdfRobot, base_parameters
from ..estimation.payloads import (
    IDENTIFIABLE_TOL,
    RCOND,
    PayloadFit,
    PayloadModel,
    fit_payloads,
)
from ..exceptions import NonPhysicalParameterError, SimulationDivergedError, UrdfError

__all__ = [
    "GeneralResult",
    "GeneralSensors",
    "PayloadTracker",
    "plant_with_payloads",
    "settle_time",
    "simulate_general",
]

MAX_RATE = 1e3
"""|q̇| [rad/s or m/s] beyond which the run is declared diverged."""
MAX_POSITION = 1e4
"""|q| [rad or m] beyond which the run is declared diverged."""


@dataclass(frozen=True)
class GeneralSensors:
    """What the controller measures: white noise on q [rad], q̇ [rad/s] and the measured
    torque [N·m], from one seeded generator (defaults: perfect sensors)."""

    q_noise_std: float = 0.0
    dq_noise_std: float = 0.0
    tau_noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("q_noise_std", "dq_noise_std", "tau_noise_std"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise NonPhysicalParameterError(f"{name} = {v!r} must be >= 0", name, v)

    @property
    def perfect(self) -> bool:
        """No noise at all."""
        return self.q_noise_std == 0 and self.dq_noise_std == 0 and self.tau_noise_std == 0


def settle_time(t: np.ndarray, err: np.ndarray, bound: float) -> float | None:
    """First time after which |err| stays below ``bound`` (NaN counts as above), or ``None``."""
    bad = ~(np.abs(err) < bound)
    if bad[-1]:
        return None
    idx = np.flatnonzero(bad)
    return float(t[0]) if idx.size == 0 else float(t[idx[-1] + 1])


def plant_with_payloads(robot: UrdfRobot, masses: Mapping[str, float]) -> UrdfRobot:
    """The robot with each named payload link's mass set (its centre of mass and its inertia
    per kilogram kept: the 10 parameters scaled by m_new / m_urdf).

    Raises:
        NonPhysicalParameterError: a negative or non-finite mass.
        UrdfError: an unknown link, or one without mass to scale.
    """
    out = robot
    for link, m in masses.items():
        if not (math.isfinite(m) and m >= 0):
            raise NonPhysicalParameterError(
                f"payload mass of {link!r} = {m!r} kg must be >= 0", link, m
            )
        robot.link_frame(link)  # raises on an unknown or world-fixed link
        phi = robot.link_inertials.get(link, np.zeros(10))
        if phi[0] <= 0:
            raise UrdfError(
                f"link {link!r} has no <inertial> mass to scale; give it one in the URDF "
                "(its centre of mass and inertia shape are kept)",
                robot.urdf_path,
            )
        out = out.with_link_parameters(link, phi * (m / phi[0]))
    return out


class PayloadTracker:
    """Payload masses from θ̂ (online) and from the stack (final, with σ).

    Online, m̂_p(t) is the payload model's least-squares fit of θ̂(t) in the metric of the
    current stack S(t): x = argmin (A x + c − θ̂)ᵀ S (A x + c − θ̂), unconstrained, in the
    directions S determines (relative eigenvalue cut :data:`~rassor_pin.estimation.payloads.RCOND`
    of the Jacobi-scaled AᵀSA; NaN while a mass is not among them). The metric weights each
    direction of θ̂ by how well the data determine it, so the poorly excited entries of θ̂
    (which the gradient term moves with the tracking error's noise) do not leak into the
    masses. Causal: S(t) holds data up to t only.

    Args:
        base: The controller's base parameters (from the URDF's structure).
        links: Payload links.
    """

    def __init__(self, base: BaseParameters, links: Sequence[str]) -> None:
        self.model = PayloadModel(base, links)
        self.links = tuple(links)
        self._rows = [10 * k for k in range(len(self.links))]

    def online(self, theta_hat: np.ndarray, S: np.ndarray, out: np.ndarray) -> None:
        """Write m̂_p of every payload into ``out`` (shape (P,)), NaN if not determined."""
        A, c, x0 = self.model.A, self.model.c, self.model.nominal
        H = A.T @ S @ A
        d = np.sqrt(np.clip(np.diag(H), 0.0, None))
        d = np.where(d > 0, d, 1.0)
        w, V = np.linalg.eigh(0.5 * (H + H.T) / np.outer(d, d))
        keep = w > RCOND * max(float(w[-1]), 0.0) if w[-1] > 0 else np.zeros(w.size, dtype=bool)
        if not keep.any():
            out[:] = np.nan
            return
        U, lam = V[:, keep], w[keep]
        r = A.T @ (S @ (theta_hat - c)) - H @ x0
        x = x0 + (U @ ((U.T @ (r / d)) / lam)) / d
        null = V[:, ~keep]
        for k, row in enumerate(self._rows):
            ok = not null.size or float(np.linalg.norm(null[row])) < IDENTIFIABLE_TOL
            out[k] = x[row] if ok else np.nan

    def final(self, stack: StackData) -> PayloadFit:
        """The constrained physical fit on the stack."""
        return fit_payloads(self.model, (stack.S, stack.b, stack.points))


@dataclass(frozen=True, eq=False)
class GeneralResult:
    """One closed-loop run of the general route (one row per control period).

    Attributes:
        t: Times [s], (n,).
        q, dq: True positions and rates, (n, N).
        qd: Desired positions, (n, N).
        tau: Applied torque, (n, N).
        theta_hat: θ̂ (base coordinates) at each sample, (n, p).
        theta: True θ_b of the plant, (p,).
        mass_history: Online m̂_p(t) [kg], (n, P).
        mass_true: True payload masses [kg], (P,).
        fit: The final payload fit on the history stack.
        links: Payload links.
        t_lambda, lambda_min: λ_min of the stack, sampled.
        excitation_time: When λ_min first reached the policy's threshold [s], or ``None``.
        stack: The final stack.
        gains: The gains used.
        rate: Control rate [Hz].
        wall_s: Wall-clock time [s].
        base: The base parameters.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    theta_hat: np.ndarray
    theta: np.ndarray
    mass_history: np.ndarray
    mass_true: np.ndarray
    fit: PayloadFit
    links: tuple[str, ...]
    t_lambda: np.ndarray
    lambda_min: np.ndarray
    excitation_time: float | None
    stack: StackData
    gains: GeneralGains
    rate: float
    wall_s: float
    base: BaseParameters = field(repr=False)

    @property
    def mass_final(self) -> dict[str, float]:
        """Link → final mass from the stack fit [kg] (NaN if not identifiable)."""
        return self.fit.masses()

    def time_to(self, fraction: float) -> dict[str, float | None]:
        """Link → first time after which |m̂_p(t) − m_p| stays below fraction · m_p."""
        return {
            link: settle_time(
                self.t,
                self.mass_history[:, k] - self.mass_true[k],
                fraction * max(abs(self.mass_true[k]), 1e-12),
            )
            for k, link in enumerate(self.links)
        }

    def payloads(self) -> dict[str, dict[str, Any]]:
        """The JSON form ``{link: {mass_true_kg, mass_hat_kg, mass_std_kg, time_to_1pct_s,
        identifiable, mass_online_kg}}``."""

        def f(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        times = self.time_to(0.01)
        out: dict[str, dict[str, Any]] = {}
        for k, link in enumerate(self.links):
            est = self.fit.payloads[link]
            out[link] = {
                "mass_true_kg": float(self.mass_true[k]),
                "mass_hat_kg": f(est.mass_kg),
                "mass_std_kg": f(est.std_kg),
                "time_to_1pct_s": times[link],
                "identifiable": est.identifiable,
                "mass_online_kg": f(float(self.mass_history[-1, k])),
            }
        return out


class _Plant:
    """RK4 on Pinocchio's ABA with viscous + Coulomb friction for N joints, exact at
    friction switches: the Coulomb sign is held over each RK4 step; when a velocity changes
    sign inside it, the earliest crossing is located (Illinois regula falsi on the step
    fraction), the state is advanced to it and the rest of the step integrated with the new
    sign (a joint at rest takes the sign of its acceleration without Coulomb friction: no
    stiction)."""

    def __init__(self, robot: UrdfRobot) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.fv = np.asarray(robot.model.damping, dtype=float).copy()
        self.fs = np.asarray(robot.model.friction, dtype=float).copy()
        self.has_coulomb = bool(np.any(self.fs != 0))

    def accel(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, sgn: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, q, v, tau - self.fv * v - self.fs * sgn)

    def rk4(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, sgn: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        te = tau - self.fs * sgn
        m, d, fv = self.model, self.data, self.fv
        a1 = pin.aba(m, d, q, v, te - fv * v)
        v2 = v + 0.5 * dt * a1
        a2 = pin.aba(m, d, q + 0.5 * dt * v, v2, te - fv * v2)
        v3 = v + 0.5 * dt * a2
        a3 = pin.aba(m, d, q + 0.5 * dt * v2, v3, te - fv * v3)
        v4 = v + dt * a3
        a4 = pin.aba(m, d, q + dt * v3, v4, te - fv * v4)
        qn = q + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        vn = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return qn, vn

    def _start_sign(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        sgn = np.sign(v)
        if self.has_coulomb and np.any(v == 0.0):
            a = self.accel(q, v, tau, sgn)
            sgn = np.where(v == 0.0, np.sign(a), sgn)
        return sgn

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int
    ) -> tuple[np.ndarray, np.ndarray]:
        for _ in range(n):
            q, v = self._step_one(q, v, tau, h / n)
        return q, v

    def _crossing(self, q, v, vn, tau, sgn, dt, j):  # type: ignore[no-untyped-def]
        lo, hi, v_lo, v_hi, f = 0.0, 1.0, float(v[j]), float(vn[j]), 1.0
        for _ in range(6):
            f = lo + (hi - lo) * v_lo / (v_lo - v_hi)
            vj = float(self.rk4(q, v, tau, sgn, f * dt)[1][j])
            if abs(vj) <= 1e-12:
                break
            if vj * v_lo > 0:
                lo, v_lo, v_hi = f, vj, 0.5 * v_hi
            else:
                hi, v_hi, v_lo = f, vj, 0.5 * v_lo
        return f

    def _step_one(self, q, v, tau, dt):  # type: ignore[no-untyped-def]
        sgn = self._start_sign(q, v, tau)
        remaining = dt
        for _ in range(4):  # at most a few switches per step
            qn, vn = self.rk4(q, v, tau, sgn, remaining)
            crossed = (sgn != 0) & (vn * sgn < 0)
            if not self.has_coulomb or not crossed.any():
                return qn, vn
            fs = {
                int(j): self._crossing(q, v, vn, tau, sgn, remaining, j)
                for j in np.flatnonzero(crossed)
            }
            j_best = min(fs, key=fs.__getitem__)
            q, v = self.rk4(q, v, tau, sgn, fs[j_best] * remaining)
            v[j_best] = 0.0
            remaining *= 1.0 - fs[j_best]
            sgn = sgn.copy()
            sgn[j_best] = 0.0
            sgn[j_best] = np.sign(self.accel(q, v, tau, sgn)[j_best])
            if remaining <= 0.0:
                return q, v
        return self.rk4(q, v, tau, sgn, remaining)


@dataclass
class _Log:
    """The preallocated per-sample record of a run."""

    n: int
    N: int
    p: int
    P: int

    def __post_init__(self) -> None:
        n, N = self.n, self.N
        self.q, self.dq, self.qd, self.tau = (np.empty((n, N)) for _ in range(4))
        self.theta = np.empty((n, self.p))
        self.mass = np.empty((n, self.P))
        self.lam_t: list[float] = []
        self.lam: list[float] = []


def _check_diverged(k: int, h: float, q: np.ndarray, dq: np.ndarray, ctl: Any) -> None:
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))) or (
        np.abs(dq).max() > MAX_RATE or np.abs(q).max() > MAX_POSITION
    ):
        t = (k + 1) * h
        raise SimulationDivergedError(
            f"the closed loop diverged at t = {t:.4f} s (q = {q.tolist()}, q̇ = {dq.tolist()}); "
            "lower the gains (k, gamma, k_icl) or the trajectory's speed, or check the limits",
            t,
            q,
            dq,
            ctl.theta_hat.copy(),
        )


def _loop(  # type: ignore[no-untyped-def]
    ctl, plant, tracker, sensors, limits, q, dq, n, substeps, lambda_every, mass_every
) -> tuple[_Log, float]:
    """The closed loop of :func:`simulate_general`: n control periods from (q, q̇)."""
    h, N = ctl.dt, ctl.n
    log = _Log(n, N, ctl.p, len(tracker.links))
    rng = np.random.default_rng(sensors.seed)
    tau_applied, tau_meas = np.zeros(N), np.zeros(N)
    start = time.perf_counter()
    for k in range(n):
        t = k * h
        log.theta[k] = ctl.theta_hat
        if k % mass_every == 0:
            tracker.online(ctl.theta_hat, ctl.stack.S_raw, log.mass[k])
        else:
            log.mass[k] = log.mass[k - 1]
        qm, dqm = q, dq
        if not sensors.perfect:
            qm = q + rng.normal(0.0, sensors.q_noise_std, N)
            dqm = dq + rng.normal(0.0, sensors.dq_noise_std, N)
            tau_meas[:] = tau_applied + rng.normal(0.0, sensors.tau_noise_std, N)
        tau_cmd = ctl.step(t, qm, dqm, tau_meas if (k > 0 and not sensors.perfect) else None)
        tau_applied = tau_cmd.copy() if limits is None else np.clip(tau_cmd, -limits, limits)
        log.q[k], log.dq[k], log.qd[k], log.tau[k] = q, dq, ctl.trajectory.q, tau_applied
        if k % lambda_every == 0:
            log.lam_t.append(t)
            log.lam.append(ctl.stack.lambda_min())
        q, dq = plant.step(q, dq, tau_applied, h, substeps)
        _check_diverged(k, h, q, dq, ctl)
    return log, time.perf_counter() - start


def simulate_general(
    robot: UrdfRobot,
    trajectory: MultiCosineTrajectory,
    payload_links: Sequence[str],
    *,
    payload_masses: Mapping[str, float] | None = None,
    gains: GeneralGains | None = None,
    duration: float = 10.0,
    rate: float = 1000.0,
    q0: np.ndarray | None = None,
    dq0: np.ndarray | None = None,
    theta_hat0: np.ndarray | None = None,
    sensors: GeneralSensors | None = None,
    saturate: bool = False,
    substeps: int = 1,
    lambda_every: int = 10,
    mass_every: int = 100,
    base: BaseParameters | None = None,
) -> GeneralResult:
    """Run the general closed loop and estimate the payload masses.

    Args:
        robot: The URDF (its structure gives the controller's base parameters).
        trajectory: Desired q_d(t) (Pinocchio's joint order).
        payload_links: Links whose inertial parameters the estimate treats as unknown.
        payload_masses: True masses of payload links in the plant [kg] (the URDF's otherwise).
        gains: Gains (default: :func:`~rassor_pin.control.gains_scaling.default_gains`).
        duration: Simulated time [s] (> the window Δt).
        rate: Control rate [Hz].
        q0, dq0: Initial state (default: q_d(0), at rest).
        theta_hat0: θ̂(0) (zeros by default).
        sensors: Sensor noise (perfect by default).
        saturate: Clip τ at the URDF's effort limits.
        substeps: RK4 steps per control period.
        lambda_every: Record λ_min every this many periods.
        mass_every: Update the online masses every this many periods (held between).
        base: Precomputed base parameters of ``robot`` (found if ``None``).

    Raises:
        SimulationDivergedError: the state became non-finite or ran away.
        ValueError: bad duration, substeps, sizes; UrdfError for unknown payload links.
    """
    base = base or base_parameters(robot)
    gains = gains or default_gains(base, rate)
    sensors = sensors or GeneralSensors()
    if not (duration > gains.window):
        raise ValueError(f"duration = {duration!r} s must exceed the window Δt = {gains.window} s")
    if substeps < 1:
        raise ValueError(f"substeps = {substeps!r} must be >= 1")
    truth = plant_with_payloads(robot, payload_masses or {})
    limits = np.asarray(robot.effort_limit, dtype=float) if saturate else None
    ctl = GeneralICLController(base, trajectory, gains, rate, theta_hat0, tau_limit=limits)
    tracker = PayloadTracker(base, payload_links)
    plant, N = _Plant(truth), ctl.n
    q = np.array(trajectory(0.0)[0] if q0 is None else q0, dtype=float).reshape(N)
    dq = np.zeros(N) if dq0 is None else np.array(dq0, dtype=float).reshape(N)
    n = round(duration * rate) + 1
    log, wall = _loop(
        ctl, plant, tracker, sensors, limits, q, dq, n, substeps, lambda_every, mass_every
    )
    return _result(log, wall, ctl, tracker, truth, base, gains, n, float(rate))


def _result(  # type: ignore[no-untyped-def]
    log, wall, ctl, tracker, truth, base, gains, n, rate
) -> GeneralResult:
    """The run's record, the final payload fit on the controller's stack, the truth."""
    stack = ctl.stack.snapshot()
    masses = [truth.link_inertials[link][0] for link in tracker.links]
    return GeneralResult(
        t=np.arange(n) * ctl.dt,
        q=log.q,
        dq=log.dq,
        qd=log.qd,
        tau=log.tau,
        theta_hat=log.theta,
        theta=base_parameters_of(base, truth),
        mass_history=log.mass,
        mass_true=np.asarray(masses, dtype=float),
        fit=tracker.final(stack),
        links=tracker.links,
        t_lambda=np.asarray(log.lam_t),
        lambda_min=np.asarray(log.lam),
        excitation_time=ctl.stack.excitation_time,
        stack=stack,
        gains=gains,
        rate=rate,
        wall_s=wall,
        base=base,
    )


def base_parameters_of(base: BaseParameters, robot: UrdfRobot) -> np.ndarray:
    """θ_b of ``robot``'s standard parameters in ``base``'s coordinates (same structure)."""
    return base.from_standard(robot.pi, robot.model.damping, robot.model.friction)
