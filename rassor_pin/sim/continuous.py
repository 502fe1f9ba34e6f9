"""The paper's own simulation: a continuous-time controller and ICL integrals.

:func:`rassor_pin.sim.simulation.simulate` runs what a robot runs, a digital controller at a
fixed rate whose torque is held over each period and whose integrals ∫Y4 dσ are trapezoid
sums of samples. The paper's §V simulation is a continuous-time system instead: the
controller (15), the update law (26) and the integrals of eqs (19)–(25) are evaluated inside
the plant's integrator. :func:`simulate_continuous` is that reading:

* one state x = [q, q̇, θ̂, I_Y4, I_τ] with İ_Y4 = Y4(q, q̇) (2 × 9) and İ_τ = τ, integrated by
  RK4 with the controller τ(t) = Y2(q, q̇, t) θ̂ + e + k r evaluated at every stage;
* the Coulomb sign sgn(q̇) of each stage is used by the plant's friction, the controller's
  feed-forward and Y4 alike, so the integrals and the plant agree (to the integrator's
  accuracy) also across velocity reversals;
* ``rate`` is the stack's data rate (and the integrator's step): at each sample t_i > Δt the
  point 𝒴_i = Y3(q_i, q̇_i, q_{i−n}, q̇_{i−n}) + I_Y4(t_i) − I_Y4(t_{i−n}),
  𝒯_i = I_τ(t_i) − I_τ(t_{i−n}) is offered to the :class:`~rassor_pin.control.icl.HistoryStack`
  (its policy decides: the paper's takes every point with weight 1 until λ_min reaches 20),
  and θ̂̇ = Γ Y2ᵀ r + k_icl Γ (b − S θ̂) uses the stack as it stands (all in the RK4 stages for
  the paper's freezing policy; a stack that never freezes makes the ICL term stiff, and it is
  then applied implicitly after each step).

Perfect sensors, ideal actuators. The result is a :class:`SimulationResult` like
:func:`simulate`'s (``tau_meas`` holds the mean torque of each period, so the offline rebuild
of the stack integrates τ exactly).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..control.gains import Gains
from ..control.icl import HistoryStack, sign_changes, window_samples
from ..control.trajectory import CosineTrajectory
from ..dynamics.regressor import Regressor, RegressorBasis
from ..exceptions import SimulationDivergedError
from ..model.loading import RobotModel
from ..params import N_THETA
from .simulation import SimulationResult, _Plant

__all__ = ["simulate_continuous"]

N_STATE = 2 + 2 + N_THETA + 2 * N_THETA + 2
"""q, q̇, θ̂, I_Y4 (2 × 9), I_τ."""
_Q, _V, _TH, _IY, _IT = (
    slice(0, 2),
    slice(2, 4),
    slice(4, 4 + N_THETA),
    slice(4 + N_THETA, 4 + 3 * N_THETA),
    slice(4 + 3 * N_THETA, N_STATE),
)
MAX_RATE = 1e3
"""|q̇| beyond which the run is declared diverged [rad/s]."""


class _ContinuousLoop:
    """The right-hand side f(t, x) of the closed loop and its RK4 step."""

    def __init__(
        self, robot: RobotModel, trajectory: CosineTrajectory, gains: Gains, stack: HistoryStack
    ) -> None:
        self.reg = Regressor(robot)
        self.plant = _Plant(robot)
        self.traj = trajectory
        self.G = gains.gamma_matrix()
        self.k, self.alpha, self.k_icl = float(gains.k), float(gains.alpha), float(gains.k_icl)
        self.stack = stack
        self.S = np.zeros((N_THETA, N_THETA))
        self.b = np.zeros(N_THETA)
        # A stack that never freezes grows without bound: its ICL term is too stiff for
        # explicit RK4, so it is taken out of the RK4 stages and applied implicitly after
        # each step (Lie splitting, as the sampled estimator's backward Euler).
        self.split_icl = not gains.policy.freezes
        self._Ginv = np.linalg.inv(self.G)

    def control(
        self, t: float, x: np.ndarray, basis: RegressorBasis
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(τ, Y2, r) at (t, x), with the regressor basis at x's q."""
        q, v, th = x[_Q], x[_V], x[_TH]
        qd, dqd, ddqd = self.traj(t)
        Y2 = basis.Y2(v, qd, dqd, ddqd, self.alpha)
        e = qd - q
        r = (dqd - v) + self.alpha * e
        return Y2 @ th + e + self.k * r, Y2, r

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        q, v, th = x[_Q], x[_V], x[_TH]
        basis = self.reg.basis(q)
        tau, Y2, r = self.control(t, x, basis)
        sgn = np.sign(v)
        dx = np.empty(N_STATE)
        dx[_Q] = v
        dx[_V] = self.plant.accel(q, v, tau, sgn)
        icl = 0.0 if self.split_icl else self.k_icl * (self.b - self.S @ th)
        dx[_TH] = self.G @ (Y2.T @ r + icl)
        dx[_IY] = basis.Y4(v).reshape(-1)
        dx[_IT] = tau
        return dx

    def step(self, t: float, x: np.ndarray, h: float) -> np.ndarray:
        k1 = self.rhs(t, x)
        k2 = self.rhs(t + 0.5 * h, x + 0.5 * h * k1)
        k3 = self.rhs(t + 0.5 * h, x + 0.5 * h * k2)
        k4 = self.rhs(t + h, x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if self.split_icl:  # (Γ⁻¹ + h k_icl S) θ̂⁺ = Γ⁻¹ θ̂ + h k_icl b
            A = self._Ginv + h * self.k_icl * self.S
            x[_TH] = np.linalg.solve(A, self._Ginv @ x[_TH] + h * self.k_icl * self.b)
        return x

    def refresh_stack(self) -> None:
        self.S = self.stack.S
        self.b = self.stack.b


def simulate_continuous(
    robot: RobotModel,
    trajectory: CosineTrajectory,
    gains: Gains | None = None,
    *,
    duration: float = 20.0,
    rate: float = 1000.0,
    q0: np.ndarray,
    dq0: np.ndarray,
    theta_hat0: np.ndarray | None = None,
    lambda_every: int = 10,
    progress: Callable[[int], None] | None = None,
) -> SimulationResult:
    """Run the continuous-time closed loop of the paper's §V (see the module docstring).

    Args:
        robot: The plant (and the controller's regressors).
        trajectory: Desired trajectory.
        gains: Gains and stack policy (paper Table 1 by default).
        duration: Simulated time [s].
        rate: The stack's data rate and the integrator's step 1/rate [Hz].
        q0, dq0: Initial angles [rad] and rates [rad/s].
        theta_hat0: θ̂(0) (zeros by default).
        lambda_every: Record λ_min every this many samples.
        progress: Called with the number of samples done, every 1 % of the run.
    """
    gains = gains or Gains()
    h = 1.0 / float(rate)
    n_win = window_samples(gains.window, h)
    n = round(duration * rate) + 1
    if n <= n_win + 1:
        raise ValueError(f"duration = {duration!r} s must exceed the window Δt = {gains.window} s")
    stack = HistoryStack(gains.policy, h)
    loop = _ContinuousLoop(robot, trajectory, gains, stack)
    x = np.zeros(N_STATE)
    x[_Q], x[_V] = q0, dq0
    if theta_hat0 is not None:
        x[_TH] = theta_hat0
    rec = _Recorder(n, n_win, h)
    start = time.perf_counter()
    every = max(1, n // 100)
    for k in range(n):
        t = k * h
        rec.sample(k, t, x, loop)
        _offer(k, t, rec, loop, n_win, gains)
        if k % lambda_every == 0:
            rec.lam.append((t, stack.lambda_min()))
        if k == n - 1:
            break
        x = loop.step(t, x, h)
        if not (np.all(np.isfinite(x)) and np.abs(x[_V]).max() < MAX_RATE):
            raise SimulationDivergedError(
                f"the continuous closed loop diverged at t = {t + h:.4f} s (q = "
                f"{x[_Q].tolist()} rad, q̇ = {x[_V].tolist()} rad/s); lower the gains",
                t + h,
                x[_Q],
                x[_V],
                x[_TH],
            )
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1)
    return rec.result(robot, gains, float(rate), stack, time.perf_counter() - start)


class _Recorder:
    """The samples of a continuous run, and the ring of window starts."""

    def __init__(self, n: int, n_win: int, h: float) -> None:
        self.h = h
        self.t = np.arange(n) * h
        self.arr = {k: np.zeros((n, 2)) for k in ("q", "dq", "qd", "dqd", "tau", "tau_meas")}
        self.theta = np.zeros((n, N_THETA))
        self.P = np.zeros((n_win + 1, 2, N_THETA))  # momentum regressors at the last samples
        self.IY = np.zeros((n_win + 1, 2 * N_THETA))
        self.IT = np.zeros((n_win + 1, 2))
        self.lam: list[tuple[float, float]] = []
        self._it_prev = np.zeros(2)

    def sample(self, k: int, t: float, x: np.ndarray, loop: _ContinuousLoop) -> None:
        q, v = x[_Q], x[_V]
        qd, dqd, _ = loop.traj(t)
        basis = loop.reg.basis(q)
        tau, _, _ = loop.control(t, x, basis)
        a = self.arr
        a["q"][k], a["dq"][k], a["qd"][k], a["dqd"][k], a["tau"][k] = q, v, qd, dqd, tau
        a["tau_meas"][k] = (x[_IT] - self._it_prev) / self.h if k else 0.0
        self._it_prev = x[_IT].copy()
        self.theta[k] = x[_TH]
        j = k % self.P.shape[0]
        self.P[j] = basis.momentum(v)
        self.IY[j], self.IT[j] = x[_IY], x[_IT]

    def result(
        self, robot: RobotModel, gains: Gains, rate: float, stack: HistoryStack, wall: float
    ) -> SimulationResult:
        a = self.arr
        lam = np.array(self.lam) if self.lam else np.zeros((0, 2))
        return SimulationResult(
            t=self.t,
            q=a["q"],
            dq=a["dq"],
            q_meas=a["q"].copy(),
            dq_meas=a["dq"].copy(),
            qd=a["qd"],
            dqd=a["dqd"],
            e=a["qd"] - a["q"],
            tau_cmd=a["tau"],
            tau=a["tau"].copy(),
            tau_meas=a["tau_meas"],
            theta_hat=self.theta,
            theta=np.asarray(robot.theta, dtype=float),
            t_lambda=lam[:, 0],
            lambda_min=lam[:, 1],
            excitation_time=stack.excitation_time,
            stack_points=stack.points,
            S=stack.S,
            b=stack.b,
            robot=robot,
            gains=gains,
            rate=rate,
            wall_s=wall,
        )


def _offer(
    k: int, t: float, rec: _Recorder, loop: _ContinuousLoop, n_win: int, gains: Gains
) -> None:
    """At sample k > n (t > Δt, eq. 19): offer (𝒴_k, 𝒯_k) to the stack."""
    if k <= n_win:
        return
    m = rec.P.shape[0]
    j, j0 = k % m, (k - n_win) % m
    calY = rec.P[j] - rec.P[j0] + (rec.IY[j] - rec.IY[j0]).reshape(2, N_THETA)
    calT = rec.IT[j] - rec.IT[j0]
    rows: np.ndarray | None = None
    if gains.policy.skips_reversals:
        dq = rec.arr["dq"][k - n_win : k + 1]
        rows = np.asarray(~sign_changes(dq[:-1], dq[1:]).any(axis=0))
        if not rows.any():
            return
    if loop.stack.add(calY, calT, t, rows):
        loop.refresh_stack()
