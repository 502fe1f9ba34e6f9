"""The coefficient problem at one base frequency: settings, start, constraints, objective.

The trajectory is q_i(t) = o_i + Σ_{k=1..K} a_ik cos(k ω0 t) (:class:`CosineSeries`, the
scenario's cosines with phases 0): even and periodic (T = 2π/ω0), so q̇(0) = 0 (starting on it
is starting at rest), every joint reverses at t = 0 and T/2 whatever the coefficients, and a
constraint sampled on s = ω0 t ∈ [0, π] holds for all t up to what a trigonometric polynomial
of degree K can do between samples (:func:`between_samples`).

Variables y (N (K + 1), each in [−1, 1]): o_i = o0_i + ρ_i y_i0, a_ik = ρ_i y_ik. The centre o0
(:func:`feasible_start`) is the Chebyshev centre of the position polytope {q : G q <= h}
(:meth:`~rassor_pin.design.limits.DesignLimits.position_rows`; an unlimited joint within its
excursion of its zero) or, if holding the robot still there takes more than the effort limits,
the point of it with the least static torque (none: no trajectory fits); the room ρ_i is how far
joint i alone can move from o0 both ways, capped by its excursion. A first guess
(:func:`first_guess`) is a_i1 = −κ_i c ρ_i (so q̇_i has the sign κ_i on (0, π)) with small
seeded higher harmonics, c lowered until every limit holds.

At a fixed ω0 every limit but the effort is linear in y, sampled on s ∈ [0, π] and tightened by
Bernstein's β (:func:`between_samples`): position box, bands, excursion, speed, acceleration,
and κ_i q̇_i(s) >= ε_i sin s (:data:`REVERSAL_MARGIN`: the only reversals are the shared ones at
s = 0, π). The effort, τ(s) on one period, is a nonlinear constraint (finite-difference
Jacobian) lowered by :data:`TORQUE_SAMPLING_MARGIN`.

Objective: the mean over :data:`CHECKPOINTS` of log Σ_l (σ_l / s_l)², σ_l of
:func:`~rassor_pin.design.excitation.mass_sigmas` (unit torque noise) and s_l the URDF mass, on
the stack of 𝒴_k = ∫ U dσ over each window at the settings' ``rate`` (U = Y1 A of
:class:`~rassor_pin.design.response.PayloadResponse`; the ICL identity ∫ Y1 = P(t) − P(t − Δt) +
∫ Y4, by the trapezoidal rule), the windows holding a reversal left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..control.trajectory import CosineTrajectory, JointCosines
from ..exceptions import NonPhysicalParameterError
from .excitation import REFERENCE_RATE, mass_sigmas, stacks
from .limits import DesignLimits
from .response import PayloadResponse

__all__ = ["CoefficientProblem", "CosineSeries", "DesignSettings", "Start", "feasible_start"]

REVERSAL_MARGIN = 0.25
"""ε_i = this × ω0 ρ_i: each joint leaves a reversal promptly, so tracking errors and rate
noise neither flip its q̇ (a reversing row leaves the stack) nor hide its motion."""
TORQUE_SAMPLING_MARGIN = 0.02
"""Fraction of each effort limit kept free on the sampled τ (not a trigonometric polynomial;
the fine check after the search has the last word)."""
INFEASIBLE = 1e-6
"""Largest violation of a linear row (in its unit) accepted from SLSQP."""
CHECKPOINTS = (0.25, 0.5, 0.75, 1.0)
"""Fractions of the horizon at which σ is scored (identifying early beats catching up)."""
NOT_IDENTIFIABLE = 1e3
"""Objective of a trajectory that leaves a mass unidentifiable at a checkpoint."""
MASS_SCALE_FLOOR = 1.0
"""Scale s_l [kg] of a payload whose URDF mass is 0."""
FIRST_AMPLITUDES = (0.8, 0.6, 0.45, 0.35, 0.3, 0.27)
"""First harmonic of a guess, fractions of the room tried in turn (> :data:`REVERSAL_MARGIN`)."""
HARMONIC_SPREAD = 0.1
"""σ of a guess's harmonic k >= 2, times k², as a fraction of its first (q̇ keeps its sign)."""
CENTER_TOL = 1e-6
"""The centre's ball may be this fraction smaller than the largest, to sit mid-range."""
AMPLITUDE_FLOOR = 1e-12
"""Cosine terms with |a| below this [rad or m] are left out of the scenario form."""


@dataclass(frozen=True)
class CosineSeries:
    """ω0 [rad/s], offsets o (N,) and amplitudes a (N, K) [rad or m] (module doc)."""

    omega: float
    offsets: np.ndarray
    amplitudes: np.ndarray

    @property
    def harmonics(self) -> int:
        return int(self.amplitudes.shape[1])

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega

    def scaled(self, factor: float) -> CosineSeries:
        """The same offsets with the amplitudes times ``factor``."""
        return CosineSeries(self.omega, self.offsets.copy(), factor * self.amplitudes)

    def trajectory(self) -> CosineTrajectory:
        """As a :class:`~rassor_pin.control.trajectory.CosineTrajectory` (phases 0)."""
        joints = []
        for o, row in zip(self.offsets, self.amplitudes, strict=True):
            terms = [(float(a), (k + 1) * self.omega, 0.0) for k, a in enumerate(row)]
            joints.append(
                JointCosines(float(o), tuple(t for t in terms if abs(t[0]) > AMPLITUDE_FLOOR))
            )
        return CosineTrajectory(*joints)


def basis(s: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """cos(ks) and its first and second derivatives in s, each (n, K), k = 1..K."""
    k = np.arange(1, K + 1)
    ks = np.outer(np.asarray(s, dtype=float), k)
    c = np.cos(ks)
    return c, -k * np.sin(ks), -(k**2) * c


def between_samples(samples: int, K: int) -> float:
    """β = K² δ² / 8 on a grid of ``samples`` points over π (δ = π / (samples − 1)).

    At an extremum s* of a trigonometric polynomial f of degree K, f'(s*) = 0 and a sample lies
    within δ/2, so |f(s*) − f(s_j)| <= (δ/2)²/2 · max|f''| <= β ‖f‖∞ (Bernstein: ‖f''‖ <= K²‖f‖).
    A bound L held at the samples holds everywhere once tightened to L (1 − β) for a zero-mean
    f, or L (1 − 2β) for f about an offset within the band.
    """
    return K**2 * (math.pi / (samples - 1)) ** 2 / 8.0


@dataclass(frozen=True)
class DesignSettings:
    """What the search optimises and how hard it works.

    ``horizon`` [s]: the score is the σ after this much data; ``harmonics``: K; ``omegas``
    log-spaced base frequencies in ``omega_range`` [rad/s], ``starts`` reversal-sign patterns
    (SLSQP starts of ``maxiter`` iterations) each; ``rate`` [Hz] of the score's stack; ``grid``
    samples of the linear limits on half a period, ``torque_grid`` of τ on a period; ``window``:
    Δt [s]; ``seed`` of the guesses; ``offsets``: count a torque offset per joint among the
    unknowns, as the default estimator does (a payload whose gravity torque hardly changes is
    then not identifiable).
    """

    horizon: float = 5.0
    harmonics: int = 3
    omega_range: tuple[float, float] = (0.8, 4.0)
    omegas: int = 4
    starts: int = 2
    maxiter: int = 60
    rate: float = 50.0
    grid: int = 96
    window: float = 0.2
    seed: int = 0
    torque_grid: int = 64
    offsets: bool = True

    def __post_init__(self) -> None:
        lo, hi = self.omega_range
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(f"omega_range = {self.omega_range!r} rad/s must be 0 < lo <= hi")
        for name in ("harmonics", "omegas", "starts", "maxiter"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be >= 1")
        if not (math.isfinite(self.horizon) and self.horizon > 2 * self.window):
            raise ValueError(f"horizon = {self.horizon!r} s must exceed 2 Δt = {2 * self.window} s")

    @classmethod
    def fast(cls, **overrides: object) -> DesignSettings:
        """A quick search (tests, CI, notebooks): two base frequencies, one start each, two
        harmonics, a coarser score and constraint grid."""
        quick = {"omegas": 2, "starts": 1, "maxiter": 25, "harmonics": 2, "rate": 25.0, "grid": 48}
        return cls(**{**quick, **overrides})  # type: ignore[arg-type]

    @property
    def solves(self) -> int:
        """Local optimisations of the search."""
        return self.omegas * self.starts

    def frequencies(self) -> np.ndarray:
        lo, hi = self.omega_range
        return np.geomspace(lo, hi, self.omegas) if self.omegas > 1 else np.array([lo])


@dataclass(frozen=True, eq=False)
class Start:
    """The centre o0 [rad or m], the rooms ρ (N,) and the static torque at o0 [N·m or N]."""

    center: np.ndarray
    room: np.ndarray
    static_torque: np.ndarray


class CoefficientProblem:
    """The problem at one ω0 and reversal signs κ (module doc)."""

    def __init__(
        self,
        response: PayloadResponse,
        limits: DesignLimits,
        center: np.ndarray,
        room: np.ndarray,
        omega: float,
        kappa: np.ndarray,
        settings: DesignSettings,
    ) -> None:
        self.response, self.limits, self.settings = response, limits, settings
        self.center, self.room, self.omega = center, room, float(omega)
        self.kappa = np.asarray(kappa, dtype=float)
        self.N, self.K = center.size, settings.harmonics
        self.size = self.N * (self.K + 1)
        self.G, self.g = self._linear_rows()
        n_tau = settings.torque_grid
        self._tau_basis = basis(2 * math.pi * np.arange(n_tau) / n_tau, self.K)
        self.tau_limit = limits.effort * (1.0 - TORQUE_SAMPLING_MARGIN)
        m = response.nominal_masses
        self.mass_scale = np.where(m > 0, m, MASS_SCALE_FLOOR)
        self.evaluations = 0
        self._h = h = 1.0 / settings.rate  # the objective's samples and windows
        n = int(math.floor(settings.horizon * settings.rate + 1e-9)) + 1
        t = np.arange(n) * h
        self._t_basis = basis(self.omega * t, self.K)
        self.m = round(settings.window / h)
        ends = np.arange(self.m + 1, n)
        t_rev = np.arange(0.0, t[-1] + settings.window, math.pi / self.omega)
        starts = t[ends] - settings.window
        holds = (starts[:, None] <= t_rev[None] + 1e-12) & (t_rev[None] <= t[ends][:, None] + 1e-12)
        self._ends = ends[~holds.any(axis=1)]
        t_end = t[self._ends]
        self._checkpoints = np.array(
            [max(int(np.searchsorted(t_end, c * t[-1], side="right")) - 1, 0) for c in CHECKPOINTS]
        )
        J = response.mass_rows
        self._mass_rows = np.hstack([J, np.zeros((J.shape[0], self.N))]) if settings.offsets else J

    def series(self, y: np.ndarray) -> CosineSeries:
        Y = np.asarray(y, dtype=float).reshape(self.N, self.K + 1)
        return CosineSeries(
            self.omega, self.center + self.room * Y[:, 0], self.room[:, None] * Y[:, 1:]
        )

    def _states(
        self, y: np.ndarray, B: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, (C, dC, ddC), w = self.series(y), B, self.omega
        q = s.offsets + C @ s.amplitudes.T
        return q, w * (dC @ s.amplitudes.T), w * w * (ddC @ s.amplitudes.T)

    def _linear_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows G y + g >= 0 of every linear limit (module doc), unit normals."""
        N, K, lim, w = self.N, self.K, self.limits, self.omega
        s = np.linspace(0.0, math.pi, self.settings.grid)
        C, dC, ddC = basis(s, K)
        beta = between_samples(self.settings.grid, K)
        rows: list[np.ndarray] = []
        rhs: list[np.ndarray] = []

        def band(M: np.ndarray, half: float, offset: float = 0.0) -> None:
            """|offset + M y| <= half (skipped when half is inf)."""
            if math.isfinite(half):
                rows.extend([-M, M])
                rhs.extend([np.full(M.shape[0], half - offset), np.full(M.shape[0], half + offset)])

        def joint(i: int, Mk: np.ndarray, M0: np.ndarray | None = None) -> np.ndarray:
            out = np.zeros((Mk.shape[0], self.size))
            if M0 is not None:
                out[:, i * (K + 1)] = M0
            out[:, i * (K + 1) + 1 : (i + 1) * (K + 1)] = self.room[i] * Mk
            return out

        Q = [joint(i, C, self.room[i] * np.ones(s.size)) for i in range(N)]  # q_i − center_i
        for i in range(N):
            mid, half = 0.5 * (lim.lower[i] + lim.upper[i]), 0.5 * (lim.upper[i] - lim.lower[i])
            band(Q[i], half * (1 - 2 * beta), float(self.center[i] - mid))
            band(joint(i, C), lim.excursion[i] * (1 - beta))
            band(joint(i, w * dC), lim.speed[i] * (1 - beta))
            band(joint(i, w**2 * ddC), lim.accel[i] * (1 - beta))
            rows.append(self.kappa[i] * joint(i, w * dC)[1:-1])
            rhs.append(-REVERSAL_MARGIN * w * self.room[i] * np.sin(s[1:-1]))
        for b in lim.bands:
            M = np.asarray(sum(c * Q[i] for i, c in enumerate(b.coefficients) if c))
            band(M, b.half_width * (1 - 2 * beta), float(b.values(self.center)) - b.center)
        G, g = np.vstack(rows), np.concatenate(rhs)
        norm = np.linalg.norm(G, axis=1)
        used = norm > 0
        return G[used] / norm[used, None], g[used] / norm[used]

    def linear(self, y: np.ndarray) -> np.ndarray:
        return self.G @ y + self.g

    def torque(self, y: np.ndarray) -> np.ndarray:
        """limit ∓ τ_i on the torque grid (>= 0: within), joints with a finite limit."""
        tau = self.response.torque(*self._states(y, self._tau_basis))
        fin = np.isfinite(self.tau_limit)
        if not fin.any():
            return np.ones(1)
        lim = self.tau_limit[fin]
        return np.concatenate([(lim - tau[:, fin]).ravel(), (lim + tau[:, fin]).ravel()])

    def torque_jac(self, y: np.ndarray, h: float = 1e-6) -> np.ndarray:
        f0 = self.torque(y)
        return np.column_stack([(self.torque(y + h * e) - f0) / h for e in np.eye(y.size)])

    def sigmas(self, y: np.ndarray) -> np.ndarray:
        """Predicted σ of each payload mass [kg] at the horizon, unit torque noise."""
        return self.checkpoint_sigmas(y)[-1]

    def checkpoint_sigmas(self, y: np.ndarray) -> np.ndarray:
        """σ of each payload mass at each of :data:`CHECKPOINTS` × horizon, shape (c, P)."""
        U = self.response.rows(*self._states(y, self._t_basis))
        if self.settings.offsets:
            eye = np.broadcast_to(np.eye(self.N), (U.shape[0], self.N, self.N))
            U = np.concatenate([U, eye], axis=2)
        C = np.zeros_like(U)
        np.cumsum(0.5 * self._h * (U[1:] + U[:-1]), axis=0, out=C[1:])
        Yw = C[self._ends] - C[self._ends - self.m]
        S_t = stacks(Yw, self._checkpoints, REFERENCE_RATE / self.settings.rate)
        return mass_sigmas(S_t, self._mass_rows, self.settings.window)

    def objective(self, y: np.ndarray) -> float:
        """The mean over the checkpoints of log Σ_l (σ_l / s_l)² (module doc);
        :data:`NOT_IDENTIFIABLE` while a mass is not identifiable."""
        self.evaluations += 1
        sig = self.checkpoint_sigmas(y)
        if not np.all(np.isfinite(sig)):
            return NOT_IDENTIFIABLE
        return float(np.mean(np.log(np.sum((sig / self.mass_scale) ** 2, axis=1) + 1e-300)))

    def feasible(self, y: np.ndarray) -> bool:
        return bool(np.all(self.linear(y) >= -INFEASIBLE) and np.all(self.torque(y) >= 0))

    def solve(self, y0: np.ndarray) -> tuple[np.ndarray, float] | None:
        """SLSQP from y0; (y, objective) of a feasible result, else ``None``."""
        res = optimize.minimize(
            self.objective,
            y0,
            method="SLSQP",
            bounds=[(-1.0, 1.0)] * self.size,
            constraints=[
                {"type": "ineq", "fun": self.linear, "jac": lambda y: self.G},
                {"type": "ineq", "fun": self.torque, "jac": self.torque_jac},
            ],
            options={"maxiter": self.settings.maxiter, "ftol": 1e-6},
        )
        y = np.asarray(res.x, dtype=float)
        return (y, self.objective(y)) if self.feasible(y) else None


def _chebyshev_center(limits: DesignLimits, zero: np.ndarray) -> np.ndarray:
    """The centre of the largest ball in the position polytope; of those, the one nearest the
    middle of the joints' ranges (``zero`` for an unlimited joint), in units of each range."""
    G, h = limits.position_rows()
    n, lo, hi, exc = limits.n, limits.lower, limits.upper, limits.excursion
    finite = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(finite, 0.5 * (lo + hi), zero)
    scale = np.minimum(np.where(finite, 0.5 * (hi - lo), np.inf), exc)
    bounds = [(None, None) if finite[i] else (mid[i] - exc[i], mid[i] + exc[i]) for i in range(n)]
    norms = np.linalg.norm(G, axis=1)
    A_ball, r_max = np.hstack([G, norms[:, None]]), float(exc.max())  # G o + r ‖G_j‖ <= h
    ball = optimize.linprog(
        np.r_[np.zeros(n), -1.0], A_ub=A_ball, b_ub=h, bounds=[*bounds, (0, r_max)]
    )
    if ball.status != 0 or ball.x[-1] <= 0:
        names = [b.name for b in limits.bands]
        msg = f"the position limits and bands leave no room to move: {names} and the joints' "
        raise NonPhysicalParameterError(f"{msg}ranges do not overlap; widen them", "bands", names)
    r = float(ball.x[-1]) * (1.0 - CENTER_TOL)
    # variables (o, t): minimise Σ t_i / scale_i, t_i >= |o_i − mid_i|, ball of radius r inside
    eye = np.eye(n)
    A = np.vstack(
        [np.hstack([G, np.zeros((len(h), n))]), np.hstack([eye, -eye]), np.hstack([-eye, -eye])]
    )
    b = np.concatenate([h - r * norms, mid, -mid])
    near = optimize.linprog(
        np.r_[np.zeros(n), 1.0 / scale], A_ub=A, b_ub=b, bounds=[*bounds, *[(0, None)] * n]
    )
    return np.asarray(near.x[:n] if near.status == 0 else ball.x[:n])


def _room(limits: DesignLimits, o: np.ndarray) -> np.ndarray:
    G, h = limits.position_rows()
    room = limits.excursion.copy()
    for i in range(limits.n if G.size else 0):
        used = np.abs(G[:, i]) > 0
        if used.any():
            room[i] = min(room[i], float(np.min((h - G @ o)[used] / np.abs(G[used, i]))))
    return room


def _static(response: PayloadResponse, o: np.ndarray) -> np.ndarray:
    z = np.zeros((1, o.size))
    return response.torque(o[None], z, z)[0]


def _held_center(response: PayloadResponse, limits: DesignLimits, o: np.ndarray) -> np.ndarray:
    """A point of the position polytope where the static torque is lowest (relative)."""
    lim = limits.effort * (1 - TORQUE_SAMPLING_MARGIN)
    scale = np.where(np.isfinite(lim), lim, 1.0)
    G, h = limits.position_rows()
    res = optimize.minimize(
        lambda x: float(np.sum((_static(response, x) / scale) ** 2)),
        o,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G}]
        if G.size
        else [],
    )
    best = np.asarray(res.x) if np.all(h - G @ res.x >= -1e-9) else o
    tau = np.abs(_static(response, best))
    bad = np.flatnonzero(tau > lim)
    if bad.size:
        names = [response.robot.joint_names[j] for j in bad]
        msg = (
            "no trajectory fits: holding the robot still inside its position limits and bands "
            f"takes at least {tau[bad].round(3).tolist()} at {names}, above "
            f"{lim[bad].round(3).tolist()} ({limits.usage:g} × <limit effort>, less "
            f"{TORQUE_SAMPLING_MARGIN:.0%}): raise the effort limits or check the masses"
        )
        raise NonPhysicalParameterError(msg, "effort", tau[bad].tolist())
    return best


def feasible_start(response: PayloadResponse, limits: DesignLimits) -> Start:
    """Step 3: the centre, rooms and static torque (module doc).

    Raises:
        NonPhysicalParameterError: no room to move, or no point that can be held.
    """
    o = _chebyshev_center(limits, response.robot.neutral())
    if np.any(np.abs(_static(response, o)) > limits.effort * (1 - TORQUE_SAMPLING_MARGIN)):
        o = _held_center(response, limits, o)
    room = _room(limits, o)
    if np.any(room <= 0) or not np.all(np.isfinite(room)):
        stuck = [response.robot.joint_names[i] for i in np.flatnonzero(~(room > 0))]
        msg = f"no room to move joint(s) {stuck} inside the position limits and bands: widen them"
        raise NonPhysicalParameterError(msg, "position", room.tolist())
    return Start(o, room, _static(response, o))


def first_guess(problem: CoefficientProblem, rng: np.random.Generator) -> np.ndarray | None:
    """A feasible guess for ``problem`` (module doc), or ``None`` at a base frequency too fast
    for the limits."""
    N, K = problem.N, problem.K
    higher = rng.normal(0.0, HARMONIC_SPREAD, (N, K - 1)) / np.arange(2, K + 1) ** 2
    for c in FIRST_AMPLITUDES:
        for extra in (higher, 0.0 * higher):
            Y = np.zeros((N, K + 1))
            Y[:, 1] = -problem.kappa * c
            Y[:, 2:] = c * extra
            if problem.feasible(Y.ravel()):
                return Y.ravel()
    return None
