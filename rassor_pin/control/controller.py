"""The tracking controller (15) with the ICL estimator (26) for any robot: a control loop calls
:meth:`ICLController.step` once per period with what the robot measures and applies the torque
it returns. The step is the fewest ``computeJointTorqueRegressor`` calls from which Y2, M q̇ and
Y4 follow (:mod:`rassor_pin.dynamics.regressor`), then one compiled call for the trajectory,
eq. (15), the ICL regressors and update, into one preallocated workspace.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from ..dynamics.parameterization import Parameterization
from ..dynamics.regressor import Regressor
from ..model.robot import RobotModel
from . import _controller_kernels as _k
from .gains import Gains
from .gains_scaling import default_gains
from .icl import HistoryStack, ICLEstimator
from .laws import UpdateLaw, make_law
from .trajectory import CosineTrajectory, Trajectory

__all__ = ["Gains", "ICLController", "StepObserver"]

_F64 = np.dtype(np.float64)


class MassReadingLike(Protocol):
    """What a mass observer answers (see :class:`rassor_pin.estimation.online.MassReading`)."""

    @property
    def kg(self) -> float: ...
    @property
    def std_kg(self) -> float: ...
    @property
    def identifiable(self) -> bool: ...
    @property
    def since_change_s(self) -> float: ...


class StepObserver(Protocol):
    """An object fed every control period with what the controller measured (e.g. the online
    mass tracker); the controller owns it and answers :meth:`ICLController.mass_estimate`
    through it."""

    def push(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau_prev: np.ndarray,
        excavating: object = None,
        regressors: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None: ...

    def mass_estimate(self, link: str | None = None) -> MassReadingLike: ...


class ICLController:
    """τ = Y2 θ̂ + e + K r (eq. 15) with θ̂ from the ICL law (26), or another update law
    (``gains.law``, :mod:`rassor_pin.control.laws`), for any robot.

    Args:
        robot: The robot (its URDF's structure gives the regressors).
        trajectory: Desired q_d(t), any :class:`~rassor_pin.control.trajectory.Trajectory`
            of the robot's N joints.
        gains: Gains and stack policy (default: the paper's Table 1 in the paper's θ, else
            scaled from the robot, :func:`~rassor_pin.control.gains_scaling.default_gains`).
        rate: Control rate [Hz]; Δt must be a whole number of periods.
        parameterization: θ's columns (default: the paper's θ for a robot of its structure,
            else base parameters).
        regressor: Share a :class:`~rassor_pin.dynamics.regressor.Regressor` (its
            parameterization is then used).
        theta_hat0: θ̂(0) (zeros by default).
        implicit: Implicit ICL update (default) or explicit Euler (for comparison).
        tau_limit: Torque limits per joint the actuators saturate at, or ``None``. Without a
            measured torque the ICL integrates the clipped command (the torque applied).
        observer: Fed every period (e.g. :class:`rassor_pin.estimation.online.MassTracker`).

    Attributes (views of the workspace, overwritten by each :meth:`step`): ``theta_hat`` (θ̂
    for the next period), ``e``, ``r`` (errors 10, 11), ``qd``, ``dqd``, ``tau`` (command),
    ``applied`` (clipped to ``tau_limit``); ``law``: the update law (``None``: the paper's).

    Raises:
        ValueError: a trajectory of another joint count, bad θ̂(0), limits or rate.
    """

    def __init__(
        self,
        robot: RobotModel,
        trajectory: Trajectory,
        gains: Gains | None = None,
        rate: float = 1000.0,
        *,
        parameterization: Parameterization | None = None,
        regressor: Regressor | None = None,
        theta_hat0: Sequence[float] | np.ndarray | None = None,
        implicit: bool = True,
        tau_limit: np.ndarray | Sequence[float] | None = None,
        observer: StepObserver | None = None,
    ) -> None:
        if isinstance(rate, bool) or not (
            isinstance(rate, int | float) and math.isfinite(rate) and rate > 0
        ):
            raise ValueError(f"rate = {rate!r} Hz must be a positive number")
        self.robot = robot
        self.regressor = regressor or Regressor(robot, parameterization)
        self.param = self.regressor.param
        n, p = self.regressor.n, self.regressor.p
        self.n, self.p = n, p
        self.rate, self.dt = float(rate), 1.0 / float(rate)
        self.gains = gains or default_gains(self.regressor, rate)
        self.trajectory = trajectory
        theta0 = _vector("theta_hat0", theta_hat0, p, np.zeros(p))
        self.estimator = ICLEstimator(
            self.gains.gamma_matrix(p),
            self.gains.k_icl,
            self.gains.window,
            self.dt,
            self.gains.policy,
            theta0,
            implicit,
            n_joints=n,
            coulomb_columns=self.param.coulomb_columns,
        )
        self.law: UpdateLaw | None = make_law(
            self.gains.law, self.estimator, self.gains.gamma_matrix(p)
        )
        self.tau_limit = None if tau_limit is None else _vector("tau_limit", tau_limit, n, None)
        if self.tau_limit is not None and np.any(self.tau_limit <= 0):
            raise ValueError(f"tau_limit {self.tau_limit.tolist()} must be > 0 per joint")
        self._init_workspace(trajectory)
        self.observer = observer
        # the observer reuses this step's momentum and Y4 rows when it works in these columns
        same = observer is not None and getattr(observer, "param", None) is self.param
        self._observer_rows = self._rows if same else None
        self._t_last = -math.inf
        self._shape = (n,)

    def _init_workspace(self, trajectory: Trajectory) -> None:
        reg, n = self.regressor, self.n
        coef = trajectory.coefficients if isinstance(trajectory, CosineTrajectory) else None
        if coef is not None and coef.shape[0] != n:
            raise ValueError(f"the trajectory has {coef.shape[0]} joints, the robot {n}")
        terms = 0 if coef is None else (coef.shape[1] - 2) // 3
        self._lay, regions = _k.layout(
            n, reg.r, reg.p, reg.P_in.shape[1], reg.P_g.shape[1], terms, reg.model.nq
        )
        self._ws = np.zeros(int(self._lay[-1]))
        v = {
            name: self._ws[s : s + int(np.prod(sh))].reshape(sh)
            for name, (s, sh) in regions.items()
        }
        self._desired, self.qd, self.dqd = v["desired"], v["desired"][0], v["desired"][1]
        self.e, self.r, self.tau, self.applied = v["e"], v["r"], v["tau"], v["applied"]
        self._Y2, self._mom, self._Y4 = v["Y2"], v["momentum"], v["Y4"]
        self._rows = (self._mom, self._Y4)
        self._grad = v["grad"]
        v["kvec"][:] = self.gains.k_vector(n)
        v["scalars"][_k.S_ALPHA] = float(self.gains.alpha)
        v["offset"][:] = self.robot.q_offset
        if self.tau_limit is not None:
            v["limit"][:] = self.tau_limit
            self._lay[_k.L_CLIP] = 1
        if coef is not None:
            v["coef"][...] = coef
            self._lay[_k.L_TRAJ] = 1
        v["P_in"][...] = reg.P_in
        v["P_g"][...] = reg.P_g
        self._ptrs = reg.polar_evals.ptrs
        self._cmap = self.robot.config_map
        self._config = v["config"]
        self._needs_config = bool(self.robot.has_continuous or np.any(self.robot.q_offset != 0.0))
        self._f, self._fi = self.estimator.ws.f, self.estimator.ws.i
        self._prev = v["applied_prev"]
        self.theta_hat = self.estimator.theta_hat
        self._polar = reg.plan == "polar"
        self._evaluate_trajectory = coef is None
        self._offset = self.robot.q_offset
        self._items = reg.polar_evals._items
        self._pin_call = reg.polar_evals.f
        self._model = reg.model

    @property
    def Y2(self) -> np.ndarray:
        """Y2 of the last step (eq. 14), shape (N, p) (a copy)."""
        return self._Y2.copy()

    @property
    def stack(self) -> HistoryStack:
        """The history stack (Σ 𝒴ᵢᵀ𝒴ᵢ, λ_min, excitation time)."""
        return self.estimator.stack

    def step(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau_measured: np.ndarray | None = None,
        excavating: object = None,
    ) -> np.ndarray:
        """One control period: measurements at time t in, torque for [t, t + h) out.

        Args:
            t: Time [s], increasing from step to step.
            q: Measured joint coordinates [rad or m], float64 (N,).
            dq: Measured joint rates [rad/s or m/s], float64 (N,).
            tau_measured: Torque actually applied over the previous period (e.g. from motor
                currents); defaults to the previous command, clipped to ``tau_limit``.
            excavating: Whether the payloads are being dug or dumped now, if known (passed
                to the :attr:`observer`).

        Returns:
            τ, shape (N,): the workspace's :attr:`tau`, overwritten by the next step.

        Raises:
            ValueError: t not finite or earlier than the last step's; q, q̇ or the measured
                torque of the wrong shape, or not finite. Nothing has changed then.
        """
        if not (type(t) is float and t >= self._t_last and t - t == 0.0):
            self._check_time(t)
        if not (type(q) is np.ndarray and q.shape == self._shape and q.dtype == _F64):
            q = self._array("q", q)
        if not (type(dq) is np.ndarray and dq.shape == self._shape and dq.dtype == _F64):
            dq = self._array("dq", dq)
        measured = (
            self.applied if tau_measured is None else self._array("tau_measured", tau_measured)
        )
        if self._evaluate_trajectory:  # a trajectory in Python: refuse before it writes
            if not (np.isfinite(q).all() and np.isfinite(dq).all() and np.isfinite(measured).all()):
                self._fail(_k.NOT_FINITE, q, dq, measured)
            self.trajectory.evaluate_into(t, self._desired)
        if self._polar:
            config = q
            if self._needs_config:
                _k.config_into(self._cmap, self._offset, q, self._config)
                config = self._config
            f, m = self._pin_call, self._model
            for d, v, a in self._items:
                f(m, d, config, v, a)
            status = _k.polar_step(
                self._ptrs, self._lay, self._ws, t, q, dq, measured, self._f, self._fi
            )
        else:
            status = self._direct_step(t, q, dq, measured)
        if status != _k.OK:
            if status != _k.REACHED:
                self._fail(status, q, dq, measured)
            self.estimator.stack.excitation_time = t
        if self.law is not None:
            self.law.step(self._grad)
        self._t_last = t
        if self.observer is not None:
            self.observer.push(t, q, dq, self._prev, excavating, self._observer_rows)
        return self.tau

    def _direct_step(self, t: float, q: np.ndarray, dq: np.ndarray, measured: np.ndarray) -> int:
        ev = self.regressor.direct_evals
        status = _k.direct_pre(self._lay, self._ws, t, q, dq, measured, ev.V, ev.A, self._cmap)
        if status != _k.OK:
            return int(status)
        ev.run(self._config)
        return int(_k.direct_main(ev.ptrs, self._lay, self._ws, dq, self._f, self._fi))

    def _check_time(self, t: object) -> None:
        if isinstance(t, bool) or not (isinstance(t, int | float) and math.isfinite(t)):
            raise ValueError(f"step(t={t!r}): the time must be a finite number of seconds")
        if t < self._t_last:
            raise ValueError(
                f"step(t={t!r}): time went backwards (the last step was at t = {self._t_last!r} s);"
                " give increasing times, or make a new controller"
            )

    def _array(self, name: str, x: object) -> np.ndarray:
        """x itself when a C-contiguous float64 (N,) array (the hot path), else a converted
        copy; refuses other shapes naming the argument."""
        if type(x) is np.ndarray and x.shape == self._shape and x.dtype == _F64:
            return x
        try:
            a = np.ascontiguousarray(x, dtype=float)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (self.n,):
            raise ValueError(
                f"step({name}=...): must be {self.n} numbers (one per joint "
                f"{list(self.robot.joint_names)}), got {getattr(x, 'shape', x)!r}"
            )
        return a

    def _fail(self, status: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> None:
        if status == _k.NOT_FINITE:
            bad = [
                f"{name}={x.tolist()}"
                for name, x in (("q", q), ("dq", dq), ("tau_measured", tau))
                if not np.isfinite(x).all()
            ]
            raise ValueError(
                f"step({', '.join(bad)}): the measurements must be finite (a sensor fault?); "
                "nothing was changed"
            )
        raise np.linalg.LinAlgError("Γ⁻¹ + h k_icl S is not positive definite")

    def mass_estimate(self, link: str | None = None) -> MassReadingLike:
        """A payload's mass now, from the :attr:`observer` (e.g. a
        :class:`rassor_pin.estimation.online.MassTracker`: mass, σ, identifiable flag and time
        since the last change); ``link`` names the payload link (default: the first).

        Raises:
            ValueError: the controller has no observer.
        """
        if self.observer is None:
            raise ValueError(
                "this controller has no mass observer: build it with "
                "observer=MassTracker(robot, rate) (rassor_pin.estimation.online)"
            )
        return self.observer.mass_estimate(link)


def _vector(name: str, x: object, n: int, default: np.ndarray | None) -> np.ndarray:
    if x is None:
        assert default is not None
        return default
    v = np.asarray(x, dtype=float).reshape(-1)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {n} finite numbers, got {np.asarray(x).tolist()!r}")
    return v.copy()
