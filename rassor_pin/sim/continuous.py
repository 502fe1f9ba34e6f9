"""The paper's own simulation: a continuous-time controller and ICL integrals.

:func:`rassor_pin.sim.simulation.simulate` runs what a robot runs: a digital controller at a
fixed rate, its torque held over each period, its integrals ∫Y4 dσ trapezoid sums of samples.
The paper's §V simulation is a continuous-time system instead, which :func:`simulate_continuous`
reads as:

* one state x = [q, q̇, θ̂, I_Y4, I_τ] with İ_Y4 = Y4(q, q̇) (N × p) and İ_τ = τ, integrated by
  RK4 with the controller τ(t) = Y2(q, q̇, t) θ̂ + e + K r of eq. (15) evaluated at every stage
  (the regressors from the polar plan's blocks at each stage's q, any robot);
* the Coulomb sign sgn(q̇) of each stage is used by the plant's friction, the controller's
  feed-forward and Y4 alike, so the integrals and the plant agree (to the integrator's
  accuracy) also across velocity reversals;
* ``rate`` is the stack's data rate (and the integrator's step): at each sample t_i > Δt the
  point 𝒴_i = Y3(q_i, q̇_i, q_{i−n}, q̇_{i−n}) + I_Y4(t_i) − I_Y4(t_{i−n}),
  𝒯_i = I_τ(t_i) − I_τ(t_{i−n}) is offered to the :class:`~rassor_pin.control.icl.HistoryStack`,
  and θ̂̇ = Γ Y2ᵀ r + k_icl Γ (b − S θ̂) (eq. 26) uses the stack as it stands — in the RK4 stages
  for a policy that freezes (the paper's); a stack that never freezes makes the ICL term stiff,
  and it is then applied implicitly after each step.

Perfect sensors, ideal actuators; ``tau_meas`` holds the mean torque of each period, so the
offline rebuild of the stack integrates τ exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..control.gains import Gains
from ..control.gains_scaling import default_gains
from ..control.icl import HistoryStack, sign_changes, window_samples
from ..control.trajectory import CosineTrajectory
from ..dynamics.parameterization import Parameterization
from ..dynamics.regressor import Regressor
from ..exceptions import SimulationDivergedError
from ..model.robot import RobotModel
from .plant import Plant
from .simulation import MAX_RATE, STACK_PERIOD_S, SimulationResult

__all__ = ["simulate_continuous"]


class _Layout:
    """Slices of the state x = [q, q̇, θ̂, I_Y4 (N × p), I_τ]."""

    def __init__(self, n: int, p: int) -> None:
        self.n, self.p = n, p
        self.q, self.v = slice(0, n), slice(n, 2 * n)
        self.th = slice(2 * n, 2 * n + p)
        self.iy = slice(2 * n + p, 2 * n + p + n * p)
        self.it = slice(2 * n + p + n * p, 3 * n + p + n * p)
        self.size = 3 * n + p + n * p


class _ContinuousLoop:
    """The right-hand side f(t, x) of the closed loop and its RK4 step."""

    def __init__(
        self, reg: Regressor, trajectory: CosineTrajectory, gains: Gains, stack: HistoryStack
    ) -> None:
        self.reg, self.L, self.plant, self.traj = (
            reg,
            _Layout(reg.n, reg.p),
            Plant(reg.robot),
            trajectory,
        )
        self.G, self.k = gains.gamma_matrix(reg.p), gains.k_vector(reg.n)
        self.alpha, self.k_icl = float(gains.alpha), float(gains.k_icl)
        self.stack, self.S, self.b = stack, np.zeros((reg.p, reg.p)), np.zeros(reg.p)
        # A stack that never freezes grows without bound: its ICL term is too stiff for
        # explicit RK4, so it is taken out of the RK4 stages and applied implicitly after
        # each step (Lie splitting, as the sampled estimator's backward Euler).
        self.split_icl = not gains.policy.freezes
        self._Ginv = np.linalg.inv(self.G)

    def control(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(τ, Y2, r) at (t, x), with the regressor blocks at x's q (call ``reg.polar`` first)."""
        L = self.L
        q, v, th = x[L.q], x[L.v], x[L.th]
        qd, dqd, ddqd = self.traj(t)
        e = qd - q
        r = (dqd - v) + self.alpha * e
        Y2 = self.reg.blocks_rows(ddqd + self.alpha * (dqd - v), v, dqd + self.alpha * e, v)
        return Y2 @ th + e + self.k * r, Y2, r

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        L = self.L
        q, v, th = x[L.q], x[L.v], x[L.th]
        self.reg.polar(q)
        tau, Y2, r = self.control(t, x)
        dx = np.empty(L.size)
        dx[L.q] = v
        dx[L.v] = self.plant.accel(q, v, tau, np.sign(v))
        icl = 0.0 if self.split_icl else self.k_icl * (self.b - self.S @ th)
        dx[L.th] = self.G @ (Y2.T @ r + icl)
        dx[L.iy] = self.reg.blocks_y4(v).reshape(-1)
        dx[L.it] = tau
        return dx

    def step(self, t: float, x: np.ndarray, h: float) -> np.ndarray:
        k1 = self.rhs(t, x)
        k2 = self.rhs(t + 0.5 * h, x + 0.5 * h * k1)
        k3 = self.rhs(t + 0.5 * h, x + 0.5 * h * k2)
        k4 = self.rhs(t + h, x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if self.split_icl:  # (Γ⁻¹ + h k_icl S) θ̂⁺ = Γ⁻¹ θ̂ + h k_icl b
            A = self._Ginv + h * self.k_icl * self.S
            th = self.L.th
            x[th] = np.linalg.solve(A, self._Ginv @ x[th] + h * self.k_icl * self.b)
        return x

    def refresh_stack(self) -> None:
        self.S = self.stack.S
        self.b = self.stack.b


def simulate_continuous(
    robot: RobotModel,
    trajectory: CosineTrajectory,
    gains: Gains | None = None,
    *,
    parameterization: Parameterization | None = None,
    duration: float = 20.0,
    rate: float = 1000.0,
    q0: np.ndarray | None = None,
    dq0: np.ndarray | None = None,
    theta_hat0: np.ndarray | None = None,
    lambda_every: int = 10,
    progress: Callable[[int], None] | None = None,
) -> SimulationResult:
    """Run the continuous-time closed loop of the paper's §V (see the module docstring); the
    arguments are :func:`~rassor_pin.sim.simulation.simulate`'s, ``rate`` being the stack's
    data rate and the integrator's step 1/rate [Hz]."""
    from .simulation import _initial_state

    reg = Regressor(robot, parameterization)
    gains = gains or default_gains(reg, rate)
    h = 1.0 / float(rate)
    n_win = window_samples(gains.window, h)
    n = round(duration * rate) + 1
    if n <= n_win + 1:
        raise ValueError(f"duration = {duration!r} s must exceed the window Δt = {gains.window} s")
    stack = HistoryStack(gains.policy, h, reg.n, reg.p)
    loop = _ContinuousLoop(reg, trajectory, gains, stack)
    L = loop.L
    x = np.zeros(L.size)
    x[L.q], x[L.v] = _initial_state(robot, trajectory, q0, dq0)
    if theta_hat0 is not None:
        x[L.th] = theta_hat0
    rec = _Recorder(n, n_win, h, L)
    start = time.perf_counter()
    every = max(1, n // 100)
    for k in range(n):
        t = k * h
        rec.sample(k, t, x, loop)
        _offer(k, t, rec, loop, n_win, gains)
        if k % lambda_every == 0:
            rec.lam.append((t, stack.lambda_min()))
        if k % max(1, round(STACK_PERIOD_S / h)) == 0:
            rec.tS.append(t)
            rec.SS.append(stack.S)
        if k == n - 1:
            break
        x = loop.step(t, x, h)
        if not (np.all(np.isfinite(x)) and np.abs(x[L.v]).max() < MAX_RATE):
            msg = (f"the continuous closed loop diverged at t = {t + h:.4f} s (q = "
                   f"{x[L.q].tolist()}, q̇ = {x[L.v].tolist()}); lower the gains")  # fmt: skip
            raise SimulationDivergedError(msg, t + h, x[L.q], x[L.v], x[L.th])
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1)
    return rec.result(reg, gains, float(rate), stack, time.perf_counter() - start)


class _Recorder:
    """The samples of a continuous run, and the ring of window starts."""

    def __init__(self, n: int, n_win: int, h: float, L: _Layout) -> None:
        self.h, self.L = h, L
        self.t = np.arange(n) * h
        self.arr = {k: np.zeros((n, L.n)) for k in ("q", "dq", "qd", "dqd", "tau", "tau_meas")}
        self.theta = np.zeros((n, L.p))
        self.P = np.zeros((n_win + 1, L.n, L.p))  # momentum regressors at the last samples
        self.IY = np.zeros((n_win + 1, L.n * L.p))
        self.IT = np.zeros((n_win + 1, L.n))
        self.lam: list[tuple[float, float]] = []
        self.tS: list[float] = []
        self.SS: list[np.ndarray] = []
        self._it_prev = np.zeros(L.n)

    def sample(self, k: int, t: float, x: np.ndarray, loop: _ContinuousLoop) -> None:
        L = self.L
        q, v = x[L.q], x[L.v]
        qd, dqd, _ = loop.traj(t)
        loop.reg.polar(q)
        tau, _, _ = loop.control(t, x)
        a = self.arr
        a["q"][k], a["dq"][k], a["qd"][k], a["dqd"][k], a["tau"][k] = q, v, qd, dqd, tau
        a["tau_meas"][k] = (x[L.it] - self._it_prev) / self.h if k else 0.0
        self._it_prev = x[L.it].copy()
        self.theta[k] = x[L.th]
        j = k % self.P.shape[0]
        self.P[j] = loop.reg.blocks_rows(v, np.zeros(L.n), np.zeros(L.n), v, full=False)
        self.IY[j], self.IT[j] = x[L.iy], x[L.it]

    def result(
        self, reg: Regressor, gains: Gains, rate: float, stack: HistoryStack, wall: float
    ) -> SimulationResult:
        a = self.arr
        lam = np.array(self.lam) if self.lam else np.zeros((0, 2))
        return SimulationResult(
            t=self.t,
            **a,  # type: ignore[arg-type]
            q_meas=a["q"].copy(),
            dq_meas=a["dq"].copy(),
            e=a["qd"] - a["q"],
            tau_cmd=a["tau"].copy(),
            theta_hat=self.theta,
            theta=reg.param.theta_of(reg.robot),
            t_lambda=lam[:, 0],
            lambda_min=lam[:, 1],
            t_stack=np.array(self.tS),
            S_hist=np.array(self.SS).reshape(-1, self.L.p, self.L.p),
            excitation_time=stack.excitation_time,
            stack_points=stack.points,
            S=stack.S,
            b=stack.b,
            robot=reg.robot,
            param=reg.param,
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
    calY = rec.P[j] - rec.P[j0] + (rec.IY[j] - rec.IY[j0]).reshape(rec.L.n, rec.L.p)
    calT = rec.IT[j] - rec.IT[j0]
    rows: np.ndarray | None = None
    if gains.policy.skips_reversals:
        dq = rec.arr["dq"][k - n_win : k + 1]
        rows = np.asarray(~sign_changes(dq[:-1], dq[1:]).any(axis=0))
        if not rows.any():
            return
    if loop.stack.add(calY, calT, t, rows):
        loop.refresh_stack()
