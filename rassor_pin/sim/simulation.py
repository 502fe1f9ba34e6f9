"""The fixed-rate closed loop of any robot: Pinocchio plant, sensors, actuators, controller.

Each control period h = 1/rate:

1. the sensors read the plant (q, q̇) and the torque applied over the last period;
2. the controller (eq. 15 + ICL eq. 26) returns τ for [t, t + h), held constant (ZOH);
3. the actuators saturate τ at their limits;
4. the plant (:class:`~rassor_pin.sim.plant.Plant`) is integrated over h by RK4 in
   ``substeps`` steps, with each payload link's mass at that period's value and the
   excavation torques of the links being dug or dumped.

Divergence (a non-finite or runaway state) raises :class:`SimulationDivergedError` at once.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._jit import compile_notice
from ..control.controller import ICLController
from ..control.gains import Gains
from ..control.trajectory import Trajectory
from ..dynamics.parameterization import Parameterization
from ..exceptions import SimulationDivergedError
from ..model.robot import RobotModel
from ..params import PAPER_Q0
from .excavation import Excavation, PayloadSchedule
from .plant import Plant
from .sensors import ActuatorModel, SensorModel, Sensors

if TYPE_CHECKING:
    from ..estimation.online import TrackerSettings

__all__ = ["MAX_POSITION", "MAX_RATE", "SimulationResult", "simulate"]

MAX_RATE = 1e3
"""‖q̇‖ [rad/s or m/s] beyond which the run is declared diverged."""
MAX_POSITION = 1e4
"""‖q‖ [rad or m] beyond which the run is declared diverged."""
STACK_PERIOD_S = 0.1
"""Period of the stack snapshots of a result [s]."""


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Every signal of one closed-loop run, one row per control period (n samples, N joints,
    P payload links, p parameters; arrays (n, N) unless said).

    Attributes:
        t: Sample times [s], (n,). q, dq: True state. q_meas, dq_meas: Measured.
        qd, dqd: Desired. e: Tracking error q_d − q (true).
        tau_cmd, tau, tau_meas: Commanded, applied (saturated) and measured torque (over the
            previous period).
        theta_hat: θ̂ used at each sample, (n, p). theta: The true θ at t = 0, (p,)
            (:attr:`theta_true` when the payload changes).
        t_lambda, lambda_min: λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} sampled every ``lambda_every`` periods.
        t_stack, S_hist: Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ at 10 Hz, (m,) and (m, p, p): the metric of the data seen
            so far, in which the mass history projects θ̂(t) (causally).
        excitation_time: When λ_min first reached the threshold [s], or ``None``.
        stack_points, S, b: The history stack's points, Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ at the end.
        robot, param, gains, rate: The plant's model, the controller's parameterization and
            gains, the control rate [Hz].
        wall_s: Wall-clock time of the loop [s], compilation (``compile_s``) excluded.
        rate_sensed: Whether ``dq_meas`` came from a rate sensor.
        m_true: Each payload link's true mass [kg], (n, P), or ``None`` (the robot's).
        excavating: Whether each payload link is dug or dumped, (n, P), or ``None``.
        m_hat_online, m_std_online: The online tracker's mass and σ per link [kg], (n, P),
            held between its 10 Hz readings (``None`` without a tracker).
        tracker: The :class:`~rassor_pin.estimation.online.MassTracker`, or ``None``.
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
    t_stack: np.ndarray
    S_hist: np.ndarray
    excitation_time: float | None
    stack_points: int
    S: np.ndarray
    b: np.ndarray
    robot: RobotModel
    param: Parameterization
    gains: Gains
    rate: float
    wall_s: float
    rate_sensed: bool = True
    m_true: np.ndarray | None = None
    excavating: np.ndarray | None = None
    m_hat_online: np.ndarray | None = None
    m_std_online: np.ndarray | None = None
    tracker: Any = None
    compile_s: float = 0.0

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1])

    @property
    def payload_links(self) -> tuple[str, ...]:
        return self.robot.payload_links

    def masses_true(self) -> np.ndarray:
        """Each payload link's true mass at each sample [kg], (n, P)."""
        if self.m_true is not None:
            return self.m_true
        m = np.array([p.mass for p in self.robot.payloads], dtype=float)
        return np.broadcast_to(m, (self.t.size, m.size))

    @property
    def theta_true(self) -> np.ndarray:
        """The true θ at each sample, (n, p) (θ is affine in the payload masses)."""
        if self.m_true is None:
            return np.broadcast_to(self.theta, (self.t.size, self.theta.size))
        dtheta = _theta_per_kg(self.robot, self.param)
        m0 = np.array([p.mass for p in self.robot.payloads], dtype=float)
        return self.theta + (self.m_true - m0) @ dtheta


def _theta_per_kg(robot: RobotModel, param: Parameterization) -> np.ndarray:
    """dθ/dm of each payload link, (P, p)."""
    out = np.zeros((len(robot.payloads), param.n))
    for k, p in enumerate(robot.payloads):
        d = np.zeros(10 * robot.nv)
        d[10 * (p.body - 1) : 10 * p.body] = p.per_kg()
        out[k, : param.n_rigid] = param.K @ d
    return out


def simulate(
    robot: RobotModel,
    trajectory: Trajectory,
    gains: Gains | None = None,
    *,
    parameterization: Parameterization | None = None,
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
    payloads: Mapping[str, PayloadSchedule] | None = None,
    excavation: Mapping[str, Excavation] | None = None,
    tracker: TrackerSettings | None = None,
    tracker_flags: bool = True,
) -> SimulationResult:
    """Run the closed loop (by default from the paper's §V initial state on its robot, from
    q_d(0) at rest on any other).

    Args:
        robot: The plant (and, through its URDF's structure, the controller's regressors).
        gains, parameterization: The controller's (the robot's defaults).
        duration, rate: Simulated time [s] (more than the window Δt), control rate [Hz].
        q0, dq0, theta_hat0: Initial state (θ̂(0) zeros by default).
        sensors, actuators: Sensor and actuator models (perfect and ideal by default).
        substeps: RK4 steps per control period. lambda_every: Record λ_min every this many.
        implicit: Implicit ICL update (explicit Euler if ``False``, for comparison).
        progress: Called with the number of periods done, every 1 % of the run.
        payloads, excavation: Each named payload link's mass over time (default: the robot's,
            constant), digging/dumping intervals and torques.
        tracker: Run the online mass tracker as the controller's observer; ``tracker_flags``:
            tell it when each link is dug or dumped (``False``: it detects the changes).

    Raises:
        SimulationDivergedError: the state became non-finite or ran away.
        ValueError: duration <= Δt, bad rate, substeps < 1, a q0 of another size.
        UrdfError: a schedule or excavation for a link that is not a payload link.
    """
    controller = _controller(
        robot, trajectory, gains, parameterization, rate, theta_hat0, implicit, actuators, tracker
    )
    _check_run(controller, duration, substeps)
    state = _initial_state(robot, trajectory, q0, dq0)
    rec = _Record(round(duration * rate) + 1, controller.dt, robot.nv, controller.p)
    dig = _Dig.make(robot, rec.t, payloads, excavation, tracker_flags and tracker is not None)
    sens = Sensors(sensors or SensorModel(), robot, controller.dt)
    plant = Plant(robot, variable_payload=dig is not None and dig.mass is not None)
    start = time.perf_counter()
    with compile_notice(progress is not None) as compiling:
        _loop(controller, plant, sens, rec, state, substeps, lambda_every, progress, dig)
    wall = time.perf_counter() - start
    res = rec.result(robot, controller, float(rate), wall - compiling.seconds)
    res = dataclasses.replace(
        res, compile_s=compiling.seconds, rate_sensed=(sensors or SensorModel()).senses_rates
    )
    return dataclasses.replace(res, **_dig_fields(dig, rec, controller.observer))


def _check_run(controller: ICLController, duration: float, substeps: int) -> None:
    if not (isinstance(duration, int | float) and duration > controller.gains.window):
        raise ValueError(
            f"duration = {duration!r} s must exceed the window Δt = {controller.gains.window} s"
        )
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps = {substeps!r} must be a whole number >= 1")


def _initial_state(
    robot: RobotModel, trajectory: Trajectory, q0: np.ndarray | None, dq0: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    n = robot.nv
    if q0 is None and robot.paper is not None:
        q0 = np.array(PAPER_Q0)
    elif q0 is None:
        des = np.empty((3, n))
        trajectory.evaluate_into(0.0, des)
        q0 = des[0]
    q = np.array(q0, dtype=float).reshape(-1)
    dq = np.zeros(n) if dq0 is None else np.array(dq0, dtype=float).reshape(-1)
    if q.shape != (n,) or dq.shape != (n,) or not np.all(np.isfinite(np.r_[q, dq])):
        raise ValueError(f"q0 and dq0 must be {n} finite numbers each (one per joint)")
    return q, dq


def _controller(  # type: ignore[no-untyped-def]
    robot, trajectory, gains, parameterization, rate, theta_hat0, implicit, actuators, tracker
) -> ICLController:
    """The controller of a run, with the online mass tracker as its observer if asked."""
    from ..dynamics.regressor import Regressor
    from ..estimation.online import MassTracker

    reg = Regressor(robot, parameterization)
    obs = None if tracker is None else MassTracker(robot, rate, tracker, parameterization=reg.param)
    limits = (actuators or ActuatorModel()).limits(robot)
    return ICLController(robot, trajectory, gains, rate, regressor=reg, theta_hat0=theta_hat0,
                         implicit=implicit, tau_limit=limits, observer=obs)  # fmt: skip


class _Record:
    """The signals of a run, one row per control period, filled by :func:`_loop`."""

    NAMES = ("q", "dq", "q_meas", "dq_meas", "qd", "dqd", "tau_cmd", "tau", "tau_meas")

    def __init__(self, n: int, h: float, n_joints: int, p: int) -> None:
        self.n = n
        self.a = {name: np.empty((n, n_joints)) for name in self.NAMES}
        self.theta = np.empty((n, p))
        self.t = np.arange(n) * h
        self.lam_t: list[float] = []
        self.lam_v: list[float] = []
        self.every_S = max(1, round(STACK_PERIOD_S / h))
        m = (n - 1) // self.every_S + 1
        self.t_S = self.t[:: self.every_S][:m].copy()
        self.S = np.empty((m, p, p))

    def result(
        self, robot: RobotModel, controller: ICLController, rate: float, wall: float
    ) -> SimulationResult:
        stack = controller.stack
        return SimulationResult(
            t=self.t,
            **self.a,  # type: ignore[arg-type]
            e=self.a["qd"] - self.a["q"],
            theta_hat=self.theta,
            theta=controller.param.theta_of(robot),
            t_lambda=np.asarray(self.lam_t),
            lambda_min=np.asarray(self.lam_v),
            t_stack=self.t_S,
            S_hist=self.S,
            excitation_time=stack.excitation_time,
            stack_points=stack.points,
            S=stack.S.copy(),
            b=stack.b.copy(),
            robot=robot,
            param=controller.param,
            gains=controller.gains,
            rate=rate,
            wall_s=wall,
        )


class _Dig:
    """Per-period payload masses, excavation torques and flags of a run (precomputed)."""

    def __init__(self, mass: np.ndarray | None, torque: np.ndarray | None, flags: np.ndarray,
                 tell: bool) -> None:  # fmt: skip
        self.mass, self.torque, self.flags, self.tell = mass, torque, flags, tell
        self.m_hat: np.ndarray = np.full(flags.shape, np.nan)
        self.m_std: np.ndarray = np.full(flags.shape, np.nan)

    @classmethod
    def make(
        cls,
        robot: RobotModel,
        t: np.ndarray,
        payloads: Mapping[str, PayloadSchedule] | None,
        excavation: Mapping[str, Excavation] | None,
        tell: bool,
    ) -> _Dig | None:
        if not payloads and not excavation and not tell:
            return None
        links = robot.payload_links
        for name in [*(payloads or {}), *(excavation or {})]:
            robot.payload(name)  # names an unknown link
        mass = None
        if payloads:
            mass = np.tile([p.mass for p in robot.payloads], (t.size, 1)).astype(float)
            for name, sched in payloads.items():
                mass[:, links.index(name)] = sched.mass(t)
        flags = np.zeros((t.size, len(links)), dtype=bool)
        torque = np.zeros((t.size, robot.nv)) if excavation else None
        for name, exc in (excavation or {}).items():
            k = links.index(name)
            flags[:, k] = exc.active(t)
            arm, drum = _roles(robot, name)
            tq = exc.torques(t)
            torque[:, drum] += tq[:, 1]  # type: ignore[index]
            if arm is not None:
                torque[:, arm] += tq[:, 0]  # type: ignore[index]
        return cls(mass, torque, flags, tell)

    def flag(self, k: int) -> np.ndarray | None:
        return self.flags[k] if self.tell else None

    def step(  # type: ignore[no-untyped-def]
        self, k, plant, q, dq, tau_applied, h, substeps, controller
    ):
        """The plant over period k with that period's masses and excavation torques."""
        if self.mass is not None:
            plant.set_payload_masses(self.mass[k])
        tau = tau_applied if self.torque is None else tau_applied + self.torque[k]
        obs = controller.observer
        if obs is not None and k % max(1, round(0.1 / h)) == 0:  # readings at 10 Hz
            for j, link in enumerate(plant.robot.payload_links):
                r = obs.mass_estimate(link)
                self.m_hat[k, j], self.m_std[k, j] = r.kg, r.std_kg
        return plant.step(q, dq, tau, h, substeps)


def _roles(robot: RobotModel, link: str) -> tuple[int | None, int]:
    """(arm, drum) joint indices of a payload link: the joint whose body carries it, and that
    joint's parent joint (``None`` at the root)."""
    p = robot.payload(link)
    drum = p.body - 1
    parent = int(robot.model.parents[p.body])
    return (parent - 1 if parent > 0 else None), drum


def _dig_fields(dig: _Dig | None, rec: _Record, observer: Any) -> dict[str, Any]:
    """The result's payload fields: true masses, excavation flags, the tracker's readings
    (held between its 10 Hz readings) and the tracker."""
    if dig is None:
        return {}
    out: dict[str, Any] = {"excavating": dig.flags if dig.flags.any() else None}
    if dig.mass is not None:
        out["m_true"] = dig.mass
    if observer is not None:
        observer.flush()
        seen_any = np.isfinite(dig.m_hat)
        idx = np.maximum.accumulate(np.where(seen_any, np.arange(rec.n)[:, None], 0), axis=0)
        cols = np.arange(dig.m_hat.shape[-1])[None, :]
        seen = seen_any[idx, cols]
        out["m_hat_online"] = np.where(seen, dig.m_hat[idx, cols], np.nan)
        out["m_std_online"] = np.where(seen, dig.m_std[idx, cols], np.nan)
        out["tracker"] = observer
    return out


def _diverged(t: float, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> None:
    """Raise :class:`SimulationDivergedError` for the state (q, q̇) reached at t."""
    msg = (f"the closed loop diverged at t = {t:.4f} s (q = {np.round(q, 6).tolist()}, q̇ = "
           f"{np.round(dq, 6).tolist()}); lower the gains (k, gamma, k_icl) or the trajectory's "
           "speed, or check the torque limits")  # fmt: skip
    raise SimulationDivergedError(msg, t, q, dq, theta)


def _loop(  # type: ignore[no-untyped-def]
    controller: ICLController, plant: Plant, sens: Sensors, rec: _Record,
    state: tuple[np.ndarray, np.ndarray], substeps: int, lambda_every: int,
    progress: Callable[[int], None] | None, dig: _Dig | None = None,
) -> None:  # fmt: skip
    """Run the closed loop over every period of ``rec``."""
    q, dq = state
    n, h, a = rec.n, controller.dt, rec.a
    A_q, A_dq, A_qm, A_dqm = a["q"], a["dq"], a["q_meas"], a["dq_meas"]
    A_qd, A_dqd, A_tc, A_ta, A_tm = a["qd"], a["dqd"], a["tau_cmd"], a["tau"], a["tau_meas"]
    theta_hist, stack, every = rec.theta, controller.stack, max(1, n // 100)
    tau_applied = np.zeros(controller.n)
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
        if k % rec.every_S == 0:
            np.multiply(stack.S_raw, stack.weight, out=rec.S[k // rec.every_S])
        if dig is None:
            q, dq = plant.step(q, dq, tau_applied, h, substeps)
        else:
            q, dq = dig.step(k, plant, q, dq, tau_applied, h, substeps, controller)
        if not (dq @ dq <= MAX_RATE**2 and q @ q <= MAX_POSITION**2):  # NaN fails too
            _diverged(t + h, q, dq, controller.theta_hat)
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1)
    if not np.all(np.isfinite(theta_hist[-1])):
        raise SimulationDivergedError(
            "θ̂ became non-finite; lower gamma or k_icl", float(rec.t[-1]), q, dq, theta_hist[-1]
        )
