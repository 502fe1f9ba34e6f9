"""The tracking controller (15) with the ICL estimator (26), as one discrete-time object.

A real control loop calls :meth:`ICLController.step` once per period with what the robot
measures (time, joint angles, joint rates and, optionally, the torque actually applied over
the last period) and applies the torque it returns.

The step is near Pinocchio's floor: six ``computeJointTorqueRegressor`` calls (the fewest
from which Y2, M q̇ and Y4 all follow, see :mod:`rassor_pin.dynamics.regressor`), one
compiled call for the trajectory, one for all the arithmetic of eq. (15) and the ICL
regressors, then the ICL update; every array it writes is preallocated (one flat workspace).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..dynamics.regressor import BASIS_INPUTS, Regressor
from ..params import N_THETA
from . import _controller_kernels as _k
from .gains import Gains
from .icl import ICLEstimator
from .trajectory import Trajectory

__all__ = ["Gains", "ICLController", "StepObserver"]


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
    """An object fed every control period with what the controller measured (e.g. the
    online mass tracker); the controller owns it and answers :meth:`ICLController.
    mass_estimate` through it."""

    def push(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau_prev: np.ndarray,
        excavating: bool | None = None,
    ) -> None: ...

    def mass_estimate(self) -> MassReadingLike: ...


class ICLController:
    """τ = Y2 θ̂ + e + k r (eq. 15) with θ̂ from the ICL law (26).

    Args:
        regressor: The robot's Pinocchio regressors.
        trajectory: Desired trajectory q_d(t), any
            :class:`~rassor_pin.control.trajectory.Trajectory`.
        gains: Gains and stack policy.
        rate: Control rate [Hz]; Δt must be a whole number of periods.
        theta_hat0: θ̂(0) (zeros by default).
        implicit: Implicit ICL update (default) or explicit Euler (for comparison).
        tau_limit: Torque limits [N·m] the actuators saturate at, or ``None``. When given and
            no measured torque is passed to :meth:`step`, the ICL integrates the clipped
            command (the torque actually applied).

    Attributes (after each :meth:`step`; arrays are views of the controller's workspace,
    overwritten by the next step: copy them to keep them):
        theta_hat: θ̂ for the next period.
        e, r: Tracking error (10) [rad] and filtered error (11) [rad/s].
        qd, dqd: Desired angles [rad] and rates [rad/s] at the last step.
        tau: The commanded torque [N·m].
        applied: The command clipped to ``tau_limit`` [N·m].
    """

    def __init__(
        self,
        regressor: Regressor,
        trajectory: Trajectory,
        gains: Gains | None = None,
        rate: float = 1000.0,
        theta_hat0: Sequence[float] | np.ndarray | None = None,
        implicit: bool = True,
        tau_limit: np.ndarray | None = None,
        observer: StepObserver | None = None,
    ) -> None:
        gains = gains or Gains()
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate = {rate!r} Hz must be > 0")
        self.regressor = regressor
        self.trajectory = trajectory
        self.gains = gains
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        theta0 = np.zeros(N_THETA) if theta_hat0 is None else np.asarray(theta_hat0, float)
        if theta0.shape != (N_THETA,) or not np.all(np.isfinite(theta0)):
            raise ValueError(f"theta_hat0 must be 9 finite numbers, got {theta0!r}")
        self.estimator = ICLEstimator(
            gains.gamma_matrix(), gains.k_icl, gains.window, self.dt, gains.policy, theta0, implicit
        )
        self.tau_limit = None if tau_limit is None else np.asarray(tau_limit, dtype=float)
        self.theta_hat = theta0.copy()
        self._init_workspace(gains)
        # Pinocchio, as the step calls it (an attribute so a test can count its allocations).
        self._torque_regressor = pin.computeJointTorqueRegressor
        self._pin = (regressor.pin_model, regressor.pin_data)
        self._has_offset = bool(np.any(regressor.q_offset != 0.0))
        self.observer = observer

    def _init_workspace(self, gains: Gains) -> None:
        self._ws = np.zeros(_k.WORKSPACE_SIZE)
        views = {}
        for name, (start, shape) in _k.WORKSPACE.items():
            views[name] = self._ws[start : start + int(np.prod(shape))].reshape(shape)
        self._desired = views["desired"]
        self.qd, self.dqd = views["desired"][0], views["desired"][1]
        self.e, self.r, self.tau = views["e"], views["r"], views["tau"]
        self.applied, self._applied_prev = views["applied"], views["applied_prev"]
        self._Y2, self._mom, self._Y4, self._grad = (
            views["Y2"],
            views["momentum"],
            views["Y4"],
            views["grad"],
        )
        gains_view = views["gains"]
        gains_view[0], gains_view[1] = float(gains.alpha), float(gains.k)
        if self.tau_limit is not None:
            views["limit"][:] = self.tau_limit
            gains_view[2] = 1.0
        self._qp = np.zeros(2)  # URDF angles, when the model has a q offset

    @property
    def Y2(self) -> np.ndarray:
        """Y2 of the last step (eq. 14), shape (2, 9)."""
        return self._Y2.copy()

    @property
    def stack(self):  # type: ignore[no-untyped-def]
        """The history stack (Σ 𝒴ᵢᵀ𝒴ᵢ, λ_min, excitation time)."""
        return self.estimator.stack

    def step(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau_measured: np.ndarray | None = None,
        excavating: bool | None = None,
    ) -> np.ndarray:
        """One control period: measurements at time t in, torque for [t, t + h) out.

        Args:
            t: Time [s].
            q: Measured joint angles (paper convention) [rad], float64 (2,).
            dq: Measured joint rates [rad/s], float64 (2,).
            tau_measured: Torque actually applied over the previous period [N·m] (e.g. from
                motor currents); defaults to the previous command, clipped to ``tau_limit``.
            excavating: Whether the drum is digging or dumping now, if known (passed to the
                :attr:`observer`).

        Returns:
            τ [N·m], shape (2,): the workspace's :attr:`tau`, overwritten by the next step.
        """
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        self.trajectory.evaluate_into(t, self._desired)
        if self._has_offset:
            np.subtract(q, self.regressor.q_offset, out=self._qp)
            qp = self._qp
        else:
            qp = q
        f = self._torque_regressor
        m, d = self._pin
        (v0, a0), (v1, a1), (v2, a2), (v3, a3), (v4, a4), (v5, a5) = BASIS_INPUTS
        _k.control_step(
            f(m, d, qp, v0, a0),
            f(m, d, qp, v1, a1),
            f(m, d, qp, v2, a2),
            f(m, d, qp, v3, a3),
            f(m, d, qp, v4, a4),
            f(m, d, qp, v5, a5),
            self.regressor.projection,
            q,
            dq,
            self.applied if tau_measured is None else np.asarray(tau_measured, dtype=float),
            self.theta_hat,
            self._ws,
        )
        self.theta_hat = self.estimator.update(
            t, self._mom, self._Y4, dq, self._applied_prev, self._grad
        )
        if self.observer is not None:
            self.observer.push(t, q, dq, self._applied_prev, excavating)
        return self.tau

    def mass_estimate(self) -> MassReadingLike:
        """The regolith mass now, from the :attr:`observer` (e.g. a
        :class:`rassor_pin.estimation.online.MassTracker`: mass, σ, identifiable flag and
        time since the last change).

        Raises:
            ValueError: the controller has no observer.
        """
        if self.observer is None:
            raise ValueError(
                "this controller has no mass observer: build it with "
                "observer=MassTracker(robot, rate) (rassor_pin.estimation.online)"
            )
        return self.observer.mass_estimate()
