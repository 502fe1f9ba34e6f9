"""The fixed-rate closed loop: Pinocchio plant, sensor and actuator models, controller.

Each control period h = 1/rate:

1. the sensors read the plant (q, q̇) and the torque applied over the last period;
2. the controller (eq. 15 + ICL eq. 26) returns τ for [t, t + h), held constant (ZOH);
3. the actuators saturate τ at their limits;
4. the plant, q̈ = ABA(q, q̇, τ − F_v q̇ − F_s sgn(q̇)), is integrated over h by RK4 in
   ``substeps`` steps. The Coulomb sign is the same function as in the regressors
   (:func:`rassor_pin.params.coulomb_sign`, 0 at q̇ = 0: no stiction).

Divergence (a non-finite or runaway state) raises :class:`SimulationDivergedError` at once.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .._jit import compile_notice
from ..control.controller import Gains, ICLController
from .excavation import Excavation, PayloadSchedule

if TYPE_CHECKING:
    from ..estimation.online import TrackerSettings
from ..control.trajectory import Trajectory
from ..dynamics.regressor import Regressor
from ..exceptions import SimulationDivergedError
from ..model.loading import RobotModel
from ..params import N_THETA
from . import _plant_kernels as _k

__all__ = [
    "ActuatorModel",
    "SensorModel",
    "SimulationResult",
    "simulate",
]

MAX_RATE = 1e3
"""|q̇| [rad/s] beyond which the run is declared diverged."""
MAX_ANGLE = 1e4
"""|q| [rad] beyond which the run is declared diverged."""


PAPER_Q0 = (math.sqrt(2) * math.pi / 2, -(1 + math.sqrt(2)) * math.pi / 2)
"""The paper's initial angles q(0) [rad] (§V)."""


@dataclass(frozen=True)
class SensorModel:
    """What the controller measures (defaults: perfect sensors).

    Attributes:
        q_noise_std: White noise on q [rad].
        dq_noise_std: White noise on q̇ [rad/s] (when q̇ is sensed).
        tau_noise_std: White noise on the measured torque [N·m].
        tau_bias: Constant torque-sensor bias per joint [N·m].
        tau_drift: Linear torque-sensor drift per joint [N·m/s].
        encoder_counts_per_rev: Quantize q to this many counts per revolution.
        rate_sensor: Whether q̇ is sensed (with ``dq_noise_std``). Without a rate sensor —
            and always with an encoder — the controller gets the library's own velocity
            estimate: the backward difference of the (noisy, quantized) readings through a
            first-order low-pass filter at ``velocity_filter_hz``, starting at rest. (The mass
            estimate does not use it: see :mod:`rassor_pin.estimation.smoothing`.)
        velocity_filter_hz: Cut-off of the first-order filter on differentiated q̇ [Hz].
        seed: Seed of the noise generator.
    """

    q_noise_std: float = 0.0
    dq_noise_std: float = 0.0
    tau_noise_std: float = 0.0
    tau_bias: tuple[float, float] = (0.0, 0.0)
    tau_drift: tuple[float, float] = (0.0, 0.0)
    encoder_counts_per_rev: int | None = None
    rate_sensor: bool = True
    velocity_filter_hz: float = 50.0
    seed: int = 0

    @property
    def perfect(self) -> bool:
        """No noise, bias, drift or quantization."""
        return (
            self.q_noise_std == 0
            and self.dq_noise_std == 0
            and self.tau_noise_std == 0
            and not any(self.tau_bias)
            and not any(self.tau_drift)
            and self.encoder_counts_per_rev is None
            and self.rate_sensor
        )


@dataclass(frozen=True)
class ActuatorModel:
    """Torque limits (defaults: ideal actuators).

    Attributes:
        saturate: Clip τ at the URDF's ``<limit effort>`` (times ``effort_scale``).
        effort_scale: Multiplier on the URDF effort limits.
        tau_limit: Explicit limits per joint [N·m]; overrides the URDF's.
    """

    saturate: bool = False
    effort_scale: float = 1.0
    tau_limit: tuple[float, float] | None = None

    def limits(self, robot: RobotModel) -> np.ndarray | None:
        """The limits in force [N·m], or ``None``."""
        if self.tau_limit is not None:
            return np.asarray(self.tau_limit, dtype=float)
        if self.saturate:
            lim = robot.effort_limit * self.effort_scale
            if np.any(lim <= 0):
                raise ValueError(
                    f"URDF effort limits {robot.effort_limit.tolist()} N·m must be > 0 to saturate"
                )
            return lim
        return None


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Every signal of one closed-loop run, one row per control period.

    Attributes:
        t: Sample times [s], shape (n,).
        q, dq: True joint angles [rad] and rates [rad/s], (n, 2).
        q_meas, dq_meas: Measured angles and rates, (n, 2).
        qd, dqd: Desired angles and rates, (n, 2).
        e: Tracking error q_d − q (true) [rad], (n, 2).
        tau_cmd: Commanded torque [N·m], (n, 2).
        tau: Applied (saturated) torque [N·m], (n, 2).
        tau_meas: Measured torque over the previous period [N·m], (n, 2).
        theta_hat: θ̂ used at each sample, (n, 9).
        theta: True θ, (9,).
        t_lambda, lambda_min: λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} sampled every ``lambda_every`` periods.
        excitation_time: When λ_min first reached the threshold [s], or ``None``.
        stack_points: Points in the history stack at the end.
        S, b: Final Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ.
        robot: The plant's model.
        gains: The gains used.
        rate: Control rate [Hz].
        wall_s: Wall-clock time of the run [s].
        m_reg_true: The plant's regolith mass at each sample [kg] (``None``: constant, the
            robot's ``m_reg``).
        excavating: Whether each sample lies in an excavation interval (``None``: none).
        m_reg_hat_online, m_reg_std_online: The online tracker's mass and σ [kg] (held
            between its 10 Hz readings; ``None`` without a tracker).
        tracker: The :class:`~rassor_pin.estimation.online.MassTracker` (its segments,
            change times and trip ledger), or ``None``.
        rate_sensed: Whether ``dq_meas`` came from a rate sensor (``False``: the library's
            velocity estimate from encoder readings; the mass estimate then uses the
            velocity-free windows of :mod:`rassor_pin.estimation.restack`).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_meas: np.ndarray
    dq_meas: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    e: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    tau_meas: np.ndarray
    theta_hat: np.ndarray
    theta: np.ndarray
    t_lambda: np.ndarray
    lambda_min: np.ndarray
    excitation_time: float | None
    stack_points: int
    S: np.ndarray
    b: np.ndarray
    robot: RobotModel
    gains: Gains
    rate: float
    wall_s: float
    rate_sensed: bool = True
    m_reg_true: np.ndarray | None = None
    excavating: np.ndarray | None = None
    m_reg_hat_online: np.ndarray | None = None
    m_reg_std_online: np.ndarray | None = None
    tracker: Any = None

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1])


class _Plant:
    """RK4 on Pinocchio's ABA with viscous + Coulomb friction, exact at friction switches.

    Within a period the Coulomb sign of each joint is held fixed, so every RK4 step
    integrates a smooth right-hand side. When a joint's velocity changes sign inside the
    step, the crossing is located (regula falsi on the step fraction), the state is advanced
    to it and the rest of the step is integrated with the new sign. A joint at rest takes
    the sign of the acceleration it would have without Coulomb friction (no stiction).
    """

    def __init__(self, robot: RobotModel, variable_payload: bool = False) -> None:
        self.robot = robot
        self.model = robot.model.copy() if variable_payload else robot.model
        self.data = self.model.createData()
        self._m_reg = robot.m_reg
        self.offset = robot.q_offset
        self.fv = np.asarray(robot.model.damping, dtype=float).copy()
        self.fs = np.asarray(robot.model.friction, dtype=float).copy()
        self.has_coulomb = bool(np.any(self.fs != 0))
        rows = {name: i for i, name in enumerate(_k.ROWS)}
        self._w = np.zeros((len(_k.ROWS), 2))  # the RK4 workspace (see _plant_kernels)
        self._w[rows["offset"]] = self.offset
        self._w[rows["fv"]] = self.fv
        self._w[rows["fs"]] = self.fs
        self._w[rows["coulomb"], 0] = float(self.has_coulomb)
        w = self._w
        self._views = (w[rows["qp"]], w[rows["tau1"]], w[rows["q_next"]], w[rows["v_next"]])
        self._tn = w[rows["tau_next"]]
        self._sgn = np.zeros(2)

    def set_regolith_mass(self, mass: float) -> None:
        """The drum body with ``mass`` kg of regolith (the instantaneous mass, see
        :mod:`rassor_pin.sim.excavation`); a no-op when unchanged."""
        if mass != self._m_reg:
            pi = self.robot.drum_parameters(mass)
            self.model.inertias[2] = pin.Inertia.FromDynamicParameters(pi)
            self._m_reg = mass

    def accel(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, sgn: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, q - self.offset, v, tau - self.fv * v - self.fs * sgn)

    def _rk4(self, q, v, tau, sgn, dt):  # type: ignore[no-untyped-def]
        """One RK4 step; returns views (q, v) of the workspace, overwritten by the next."""
        # The Coulomb term is constant over the step; ABA takes URDF angles.
        m, d, aba, stage, w = self.model, self.data, pin.aba, _k.rk4_stage, self._w
        qp, t1, qn, vn = self._views
        tn = self._tn
        _k.rk4_begin(q, v, tau, sgn, dt, w)
        stage(1, aba(m, d, qp, v, t1), w)
        stage(2, aba(m, d, qn, vn, tn), w)
        stage(3, aba(m, d, qn, vn, tn), w)
        stage(4, aba(m, d, qn, vn, tn), w)
        return qn, vn

    def _start_sign(self, q, v, tau):  # type: ignore[no-untyped-def]
        v0, v1 = float(v[0]), float(v[1])
        sgn = self._sgn
        sgn[0] = (v0 > 0) - (v0 < 0)
        sgn[1] = (v1 > 0) - (v1 < 0)
        if self.has_coulomb and (v0 == 0.0 or v1 == 0.0):
            a = self.accel(q, v, tau, sgn)
            sgn = np.where(v == 0.0, np.sign(a), sgn)
        return sgn

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int):  # type: ignore[no-untyped-def]
        dt = h / n
        for _ in range(n):
            q, v = self._step_one(q, v, tau, dt)
        return q, v

    def _step_one(self, q, v, tau, dt):  # type: ignore[no-untyped-def]
        """One RK4 step; the common case (no joint at rest or reversing) in five compiled
        calls, else :meth:`_step_switching` from the start (the same arithmetic)."""
        w, stage, aba, m, d = self._w, _k.rk4_stage, pin.aba, self.model, self.data
        qp, t1, qn, vn = self._views
        if _k.rk4_begin_smooth(q, v, tau, dt, w):
            tn = self._tn
            stage(1, aba(m, d, qp, v, t1), w)
            stage(2, aba(m, d, qn, vn, tn), w)
            stage(3, aba(m, d, qn, vn, tn), w)
            if not stage(4, aba(m, d, qn, vn, tn), w):
                return qn.copy(), vn.copy()
        return self._step_switching(q, v, tau, dt)

    def _step_switching(self, q, v, tau, dt):  # type: ignore[no-untyped-def]
        """One step through every Coulomb sign switch inside it."""
        sgn = self._start_sign(q, v, tau)
        remaining = dt
        for _ in range(4):  # at most a few switches per step
            qn, vn = self._rk4(q, v, tau, sgn, remaining)
            if not self.has_coulomb:
                return qn.copy(), vn.copy()
            s0, s1 = sgn[0], sgn[1]
            if not ((s0 != 0 and vn[0] * s0 < 0) or (s1 != 0 and vn[1] * s1 < 0)):
                return qn.copy(), vn.copy()
            qn, vn = qn.copy(), vn.copy()  # the searches below reuse the workspace
            crossed = (sgn != 0) & (vn * sgn < 0)
            # Earliest crossing: regula falsi (Illinois) on the fraction f of the step.
            f_best = 1.0
            j_best = 0
            for j in np.flatnonzero(crossed):
                lo, hi = 0.0, 1.0
                v_lo, v_hi = float(v[j]), float(vn[j])
                f = 1.0
                for _it in range(6):
                    f = lo + (hi - lo) * v_lo / (v_lo - v_hi)
                    _, vf = self._rk4(q, v, tau, sgn, f * remaining)
                    vj = float(vf[j])
                    if abs(vj) <= 1e-12:
                        break
                    if vj * v_lo > 0:
                        lo, v_lo = f, vj
                        v_hi *= 0.5
                    else:
                        hi, v_hi = f, vj
                        v_lo *= 0.5
                if f < f_best:
                    f_best, j_best = f, int(j)
            q, v = self._rk4(q, v, tau, sgn, f_best * remaining)
            q, v = q.copy(), v.copy()
            v[j_best] = 0.0
            remaining *= 1.0 - f_best
            sgn = sgn.copy()
            sgn[j_best] = 0.0
            a = self.accel(q, v, tau, sgn)
            sgn[j_best] = np.sign(a[j_best])
            if remaining <= 0.0:
                return q, v
        qn, vn = self._rk4(q, v, tau, sgn, remaining)
        return qn.copy(), vn.copy()


class _Sensors:
    def __init__(self, model: SensorModel, dt: float) -> None:
        self.m = model
        self.dt = dt
        self.rng = np.random.default_rng(model.seed)
        self.bias = np.asarray(model.tau_bias, dtype=float)
        self.drift = np.asarray(model.tau_drift, dtype=float)
        self.count_rad = (
            None
            if model.encoder_counts_per_rev is None
            else 2 * math.pi / model.encoder_counts_per_rev
        )
        wc = 2 * math.pi * model.velocity_filter_hz
        self.beta = math.exp(-wc * dt)
        self._prev_q: np.ndarray | None = None
        self._dq_f = np.zeros(2)
        self.perfect = model.perfect

    def read(self, t: float, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = self.m
        if self.perfect:
            return q, dq
        qm = q + self.rng.normal(0.0, m.q_noise_std, 2) if m.q_noise_std > 0 else q.copy()
        if self.count_rad is not None or not m.rate_sensor:
            if self.count_rad is not None:
                qm = np.round(qm / self.count_rad) * self.count_rad
            if self._prev_q is None:
                self._dq_f = np.zeros(2)  # no derivative yet: assume at rest
            else:
                raw = (qm - self._prev_q) / self.dt
                self._dq_f = self.beta * self._dq_f + (1 - self.beta) * raw
            self._prev_q = qm
            return qm, self._dq_f.copy()
        dqm = dq + self.rng.normal(0.0, m.dq_noise_std, 2) if m.dq_noise_std > 0 else dq.copy()
        return qm, dqm

    def torque(self, t: float, tau: np.ndarray) -> np.ndarray:
        m = self.m
        if self.perfect:
            return tau
        out = tau + self.bias + self.drift * t
        if m.tau_noise_std > 0:
            out = out + self.rng.normal(0.0, m.tau_noise_std, 2)
        return out


def simulate(
    robot: RobotModel,
    trajectory: Trajectory,
    gains: Gains | None = None,
    *,
    duration: float = 20.0,
    rate: float = 1000.0,
    q0: np.ndarray | None = None,
    dq0: np.ndarray | None = None,
    theta_hat0: np.ndarray | None = None,
    sensors: SensorModel | None = None,
    actuators: ActuatorModel | None = None,
    substeps: int = 1,
    lambda_every: int = 10,
    implicit: bool = True,
    progress: Callable[[int], None] | None = None,
    payload: PayloadSchedule | None = None,
    excavation: Excavation | None = None,
    tracker: TrackerSettings | None = None,
    tracker_flags: bool = True,
) -> SimulationResult:
    """Run the closed loop of the paper's §V (by default with its initial conditions).

    Args:
        robot: The plant (and, through its URDF's structure, the controller's regressors).
        trajectory: Desired trajectory.
        gains: Controller gains and stack policy (paper Table 1 by default).
        duration: Simulated time [s]; must exceed the window Δt.
        rate: Control rate [Hz].
        q0, dq0: Initial angles [rad] and rates [rad/s] (paper §V by default).
        theta_hat0: θ̂(0) (zeros by default).
        sensors: Sensor model (perfect by default).
        actuators: Actuator model (ideal by default).
        substeps: RK4 steps per control period.
        lambda_every: Record λ_min every this many periods.
        implicit: Implicit ICL update (explicit Euler if ``False``, for comparison).
        progress: Called with the number of periods done, every 1 % of the run.
        payload: The regolith mass over time (the plant's drum body follows it; default: the
            robot's own, constant). See :mod:`rassor_pin.sim.excavation`.
        excavation: Digging/dumping intervals with their unmodelled joint torques.
        tracker: Run the online :class:`~rassor_pin.estimation.online.MassTracker` as the
            controller's observer with these settings (its readings go into the result).
        tracker_flags: Tell the tracker when the drum is excavating (as a scenario knows);
            ``False`` leaves it to detect the changes. When given,
            a first run on a machine also shows a bar while numba compiles its kernels
            (:func:`rassor_pin._jit.compile_notice`).

    Raises:
        SimulationDivergedError: the state became non-finite or ran away.
        ValueError: duration <= Δt, bad rate, substeps < 1.
    """
    gains = gains or Gains()
    if not (duration > gains.window):
        raise ValueError(f"duration = {duration!r} s must exceed the window Δt = {gains.window} s")
    if substeps < 1:
        raise ValueError(f"substeps = {substeps!r} must be >= 1")
    if q0 is None:
        q0 = np.array(PAPER_Q0)
    state = (np.array(q0, dtype=float), np.zeros(2) if dq0 is None else np.array(dq0, float))
    limits = (actuators or ActuatorModel()).limits(robot)
    controller = _controller(robot, trajectory, gains, rate, theta_hat0, implicit, limits, tracker)
    observer = controller.observer
    rec = _Record(round(duration * rate) + 1, controller.dt)
    dig = _Dig.make(robot, rec.t, payload, excavation, tracker_flags and tracker is not None)
    sens = _Sensors(sensors or SensorModel(), controller.dt)
    plant = _Plant(robot, variable_payload=dig is not None and dig.mass is not None)
    start = time.perf_counter()
    with compile_notice(progress is not None):
        _loop(controller, plant, sens, rec, state, substeps, lambda_every, progress, dig)
    res = rec.result(robot, controller, gains, float(rate), time.perf_counter() - start)
    res = dataclasses.replace(res, **_dig_fields(dig, rec, observer))
    sm = sens.m
    sensed = sm.rate_sensor and sm.encoder_counts_per_rev is None
    return res if sensed else dataclasses.replace(res, rate_sensed=False)


class _Record:
    """The signals of a run, one row per control period, filled by :func:`_loop`."""

    NAMES = ("q", "dq", "q_meas", "dq_meas", "qd", "dqd", "tau_cmd", "tau", "tau_meas")

    def __init__(self, n: int, h: float) -> None:
        self.n = n
        self.a = {name: np.empty((n, 2)) for name in self.NAMES}
        self.theta = np.empty((n, N_THETA))
        self.t = np.arange(n) * h
        self.lam_t: list[float] = []
        self.lam_v: list[float] = []

    def result(
        self, robot: RobotModel, controller: ICLController, gains: Gains, rate: float, wall: float
    ) -> SimulationResult:
        a, stack = self.a, controller.stack
        return SimulationResult(
            t=self.t,
            q=a["q"],
            dq=a["dq"],
            q_meas=a["q_meas"],
            dq_meas=a["dq_meas"],
            qd=a["qd"],
            dqd=a["dqd"],
            tau_cmd=a["tau_cmd"],
            tau=a["tau"],
            tau_meas=a["tau_meas"],
            e=a["qd"] - a["q"],
            theta_hat=self.theta,
            theta=robot.theta.copy(),
            t_lambda=np.asarray(self.lam_t),
            lambda_min=np.asarray(self.lam_v),
            excitation_time=stack.excitation_time,
            stack_points=stack.points,
            S=stack.S.copy(),
            b=stack.b.copy(),
            robot=robot,
            gains=gains,
            rate=rate,
            wall_s=wall,
        )


def _diverged(t: float, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> None:
    """Raise :class:`SimulationDivergedError` for the state (q, q̇) reached at t."""
    raise SimulationDivergedError(
        f"the closed loop diverged at t = {t:.4f} s (q = {q.tolist()} rad, "
        f"q̇ = {dq.tolist()} rad/s); lower the gains (k, gamma, k_icl) or the "
        "trajectory's speed, or check the torque limits",
        t,
        q,
        dq,
        theta,
    )


def _controller(  # type: ignore[no-untyped-def]
    robot, trajectory, gains, rate, theta_hat0, implicit, limits, tracker
) -> ICLController:
    """The controller of a run, with the online mass tracker as its observer if asked."""
    observer = None
    if tracker is not None:
        from ..estimation.online import MassTracker

        observer = MassTracker(robot, rate, tracker, gains.policy)
    return ICLController(
        Regressor(robot),
        trajectory,
        gains,
        rate,
        theta_hat0,
        implicit=implicit,
        tau_limit=limits,
        observer=observer,
    )


class _Dig:
    """Per-period payload mass, excavation torque and flag of a run (precomputed)."""

    def __init__(
        self,
        mass: np.ndarray | None,
        torque: np.ndarray | None,
        excavating: np.ndarray,
        tell: bool,
    ) -> None:
        self.mass, self.torque, self.excavating, self.tell = mass, torque, excavating, tell
        self.m_hat = np.full(excavating.size, np.nan)
        self.m_std = np.full(excavating.size, np.nan)

    @classmethod
    def make(
        cls,
        robot: RobotModel,
        t: np.ndarray,
        payload: PayloadSchedule | None,
        excavation: Excavation | None,
        tell: bool,
    ) -> _Dig | None:
        if payload is None and excavation is None and not tell:
            return None
        mass = None if payload is None else payload.mass(t)
        if mass is not None and robot.regolith_inertia is None:
            robot.drum_parameters(0.0)  # raises the no-regolith-link error
        torque = None if excavation is None else excavation.torques(t)
        exc = np.zeros(t.size, dtype=bool) if excavation is None else excavation.active(t)
        return cls(mass, torque, exc, tell)

    def flag(self, k: int) -> bool | None:
        return bool(self.excavating[k]) if self.tell else None

    def step(  # type: ignore[no-untyped-def]
        self, k, plant, q, dq, tau_applied, h, substeps, controller
    ):
        """The plant over period k with that period's mass and excavation torque."""
        if self.mass is not None:
            plant.set_regolith_mass(float(self.mass[k]))
        tau = tau_applied if self.torque is None else tau_applied + self.torque[k]
        obs = controller.observer
        if obs is not None and k % max(1, round(0.1 / h)) == 0:  # readings at 10 Hz
            r = obs.mass_estimate()
            self.m_hat[k], self.m_std[k] = r.kg, r.std_kg
        return plant.step(q, dq, tau, h, substeps)


def _dig_fields(dig: _Dig | None, rec: _Record, observer: Any) -> dict[str, Any]:
    """The result's payload fields: true mass, excavation flag, the tracker's readings
    (held between its 10 Hz readings), its change times and trips."""
    if dig is None:
        return {}
    out: dict[str, Any] = {"excavating": dig.excavating}
    if dig.mass is not None:
        out["m_reg_true"] = dig.mass
    if observer is not None:
        observer.flush()
        idx = np.maximum.accumulate(np.where(np.isfinite(dig.m_hat), np.arange(rec.n), 0))
        seen = np.isfinite(dig.m_hat)[idx]
        out["m_reg_hat_online"] = np.where(seen, dig.m_hat[idx], np.nan)
        out["m_reg_std_online"] = np.where(seen, dig.m_std[idx], np.nan)
        out["tracker"] = observer
    return out


def _loop(  # type: ignore[no-untyped-def]
    controller: ICLController,
    plant: _Plant,
    sens: _Sensors,
    rec: _Record,
    state: tuple[np.ndarray, np.ndarray],
    substeps: int,
    lambda_every: int,
    progress: Callable[[int], None] | None,
    dig: _Dig | None = None,
) -> None:
    """Run the closed loop over every period of ``rec`` (with a changing payload and
    excavation torques when ``dig`` is given)."""
    q, dq = state
    n, h, a = rec.n, controller.dt, rec.a
    A_q, A_dq, A_qm, A_dqm = a["q"], a["dq"], a["q_meas"], a["dq_meas"]
    A_qd, A_dqd, A_tc, A_ta, A_tm = a["qd"], a["dqd"], a["tau_cmd"], a["tau"], a["tau_meas"]
    theta_hist, stack, every = rec.theta, controller.stack, max(1, n // 100)
    tau_applied = np.zeros(2)
    for k in range(n):
        t = k * h
        qm, dqm = sens.read(t, q, dq)
        tau_m = sens.torque(t, tau_applied)
        theta_hist[k] = controller.theta_hat
        flag = None if dig is None else dig.flag(k)
        tau_cmd = controller.step(t, qm, dqm, tau_m if k > 0 else None, flag)
        tau_applied = controller.applied.copy()  # the plant's own copy (the view is rewritten)
        A_q[k], A_dq[k], A_qm[k], A_dqm[k] = q, dq, qm, dqm
        A_tc[k], A_ta[k], A_tm[k] = tau_cmd, tau_applied, tau_m
        A_qd[k], A_dqd[k] = controller.qd, controller.dqd
        if k % lambda_every == 0:
            rec.lam_t.append(t)
            rec.lam_v.append(stack.lambda_min())
        if dig is None:
            q, dq = plant.step(q, dq, tau_applied, h, substeps)
        else:
            q, dq = dig.step(k, plant, q, dq, tau_applied, h, substeps, controller)
        s = q[0] + q[1] + dq[0] + dq[1]
        if (
            not math.isfinite(s)
            or abs(dq[0]) > MAX_RATE
            or abs(dq[1]) > MAX_RATE
            or abs(q[0]) + abs(q[1]) > MAX_ANGLE
        ):
            _diverged(t + h, q, dq, controller.theta_hat)
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1)
    if not np.all(np.isfinite(theta_hist[-1])):
        raise SimulationDivergedError(
            "θ̂ became non-finite; lower gamma or k_icl", float(rec.t[-1]), q, dq, theta_hist[-1]
        )
