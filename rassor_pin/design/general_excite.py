"""An exciting trajectory for any URDF's N joints, inside its position, velocity and effort
limits, for estimating named payload links.

Each joint follows q_i(t) = o_i + Σ_k a_ik cos(ω_ik t) (phases 0, so q̇_d(0) = 0 and the robot
can start at rest on q_d(0)). A candidate draws the offsets near mid-range, joint-specific
frequencies in [:data:`OMEGA_MIN`, :data:`OMEGA_MAX`] rad/s and random amplitudes, then is
scaled to the limits (:func:`fit_limits`):

* position: |q_i(t) − o_i| ≤ :data:`MARGIN` × the distance from o_i to the nearer limit (and
  at most :data:`MAX_AMPLITUDE` rad or m, so an unlimited drum does not spin for ever);
* velocity: max_t |q̇_i(t)| ≤ :data:`MARGIN` × ``<limit velocity>``;
* effort: max_t |τ_i(t)| ≤ :data:`MARGIN` × ``<limit effort>``, τ the inverse dynamics with
  friction along q_d (the URDF's payloads), by shrinking the amplitudes (a joint whose static
  load at its offset already breaks the limit is an error).

The score of a candidate is the worst payload's relative standard deviation from the payload
fit of the instantaneous regressor rows Y1 along q_d at :data:`DESIGN_RATE` (unit torque
noise; :class:`~rassor_pin.estimation.payloads.PayloadModel`): the trajectory that best
determines the payload masses. The best of ``candidates`` seeded draws wins (``fast``: a few).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control.general_trajectory import MultiCosineTrajectory
from ..control.trajectory import JointCosines
from ..dynamics.base_params import BaseParameters, UrdfRobot, base_parameters
from ..dynamics.general import GeneralRegressor
from ..estimation.payloads import BaseStack, PayloadModel, fit_payloads
from ..exceptions import NonPhysicalParameterError

__all__ = ["ExcitingDesign", "design_general", "fit_limits", "trajectory_limits"]

MARGIN = 0.8
"""Fraction of each position, velocity and effort limit the trajectory may use."""
MAX_AMPLITUDE = 1.2
"""Largest excursion from the offset [rad or m]."""
OMEGA_MIN, OMEGA_MAX = 0.5, 3.0
"""Range of the cosines' angular frequencies [rad/s]."""
N_TERMS = 2
"""Cosines per joint."""
DESIGN_RATE = 50.0
"""Sample rate of the design's regressor rows and limit checks [Hz]."""
DURATION = 10.0
"""Length of the designed excitation [s]."""


@dataclass(frozen=True, eq=False)
class ExcitingDesign:
    """The chosen trajectory and its figures.

    Attributes:
        trajectory: q_d(t).
        score: Worst payload's relative σ per unit torque noise (smaller is better).
        payload_std: Link → relative σ per unit torque noise.
        peak_velocity, peak_effort: max |q̇_d|, max |τ_d| per joint along it.
        candidates: Candidates tried.
    """

    trajectory: MultiCosineTrajectory
    score: float
    payload_std: dict[str, float]
    peak_velocity: np.ndarray
    peak_effort: np.ndarray
    candidates: int


def _offsets(robot: UrdfRobot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Offsets near mid-range and the room to the nearer limit (capped)."""
    lo, hi = robot.position_limits
    wide = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 1e6)
    mid = np.where(wide, 0.5 * (lo + hi), 0.0)
    half = np.where(wide, 0.5 * (hi - lo), MAX_AMPLITUDE / MARGIN)
    o = mid + rng.uniform(-0.2, 0.2, robot.nv) * half
    room = np.where(wide, np.minimum(o - lo, hi - o), MAX_AMPLITUDE / MARGIN)
    return o, np.minimum(MARGIN * room, MAX_AMPLITUDE)


def trajectory_limits(
    robot: UrdfRobot, traj: MultiCosineTrajectory, reg: GeneralRegressor, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, Y1 rows (m, N, p), peak |q̇_d|, peak |τ_d|) along q_d at :data:`DESIGN_RATE`."""
    t = np.arange(0.0, DURATION, 1.0 / DESIGN_RATE)
    q, dq, ddq = traj.evaluate(t)
    Y = reg.Y1_batch(q, dq, ddq)
    tau = Y @ theta
    return t, Y, np.abs(dq).max(axis=0), np.abs(tau).max(axis=0)


def fit_limits(
    robot: UrdfRobot,
    offsets: np.ndarray,
    amplitudes: np.ndarray,
    omegas: np.ndarray,
    room: np.ndarray,
    reg: GeneralRegressor,
    theta: np.ndarray,
) -> MultiCosineTrajectory:
    """Scale the amplitudes (N, K) into the position, velocity and effort limits.

    Raises:
        NonPhysicalParameterError: a joint's static effort at its offset is over the limit.
    """
    a = amplitudes * (room / np.maximum(np.abs(amplitudes).sum(axis=1), 1e-12))[:, None]
    vmax = np.abs(a * omegas).sum(axis=1)
    vlim = MARGIN * np.asarray(robot.velocity_limit, dtype=float)
    a *= np.where((vlim > 0) & (vmax > vlim), vlim / np.maximum(vmax, 1e-12), 1.0)[:, None]
    elim = MARGIN * np.asarray(robot.effort_limit, dtype=float)
    for _ in range(30):
        traj = _build(offsets, a, omegas)
        _, _, _, peak = trajectory_limits(robot, traj, reg, theta)
        over = (elim > 0) & (peak > elim)
        if not over.any():
            return traj
        a *= 0.85
    static = _build(offsets, 0.0 * a, omegas)
    _, _, _, peak = trajectory_limits(robot, static, reg, theta)
    bad = np.flatnonzero((elim > 0) & (peak > elim))
    raise NonPhysicalParameterError(
        f"joints {[robot.joint_names[j] for j in bad]} need {peak[bad].tolist()} N·m at rest, "
        f"over {MARGIN:g} × their effort limits {robot.effort_limit[bad].tolist()}: raise "
        "<limit effort> or check the URDF's masses",
        "effort",
        peak[bad].tolist(),
    )


def _build(offsets: np.ndarray, a: np.ndarray, omegas: np.ndarray) -> MultiCosineTrajectory:
    return MultiCosineTrajectory(
        [
            JointCosines(
                float(offsets[i]),
                tuple((float(a[i, k]), float(omegas[i, k]), 0.0) for k in range(a.shape[1])),
            )
            for i in range(a.shape[0])
        ]
    )


def _score(model: PayloadModel, Y: np.ndarray) -> tuple[float, dict[str, float]]:
    """Worst relative σ of the payload masses for unit torque noise on rows Y."""
    stack = BaseStack.from_samples(Y, Y @ model.theta(model.nominal))
    fit = fit_payloads(model, BaseStack(stack.S, stack.b, stack.points))
    H = model.A.T @ stack.S @ model.A
    Hinv = np.linalg.pinv(0.5 * (H + H.T), rcond=1e-12)
    rel = {}
    for k, link in enumerate(model.links):
        m = max(abs(model.nominal[10 * k]), 1e-9)
        ok = fit.payloads[link].identifiable
        rel[link] = math.sqrt(max(Hinv[10 * k, 10 * k], 0.0)) / m if ok else math.inf
    return max(rel.values()), rel


def design_general(
    robot: UrdfRobot,
    payload_links: Sequence[str],
    *,
    fast: bool = False,
    candidates: int | None = None,
    seed: int = 0,
    base: BaseParameters | None = None,
) -> ExcitingDesign:
    """The best of seeded random candidates (module doc); ``fast`` tries 4, else 64."""
    base = base or base_parameters(robot)
    reg = GeneralRegressor(base)
    model = PayloadModel(base, payload_links)
    theta = base.theta
    n_cand = candidates or (4 if fast else 64)
    rng = np.random.default_rng(seed)
    best: ExcitingDesign | None = None
    for _ in range(n_cand):
        o, room = _offsets(robot, rng)
        omegas = np.sort(rng.uniform(OMEGA_MIN, OMEGA_MAX, (robot.nv, N_TERMS)), axis=1)
        amps = rng.uniform(0.3, 1.0, (robot.nv, N_TERMS)) * rng.choice(
            [-1.0, 1.0], (robot.nv, N_TERMS)
        )
        traj = fit_limits(robot, o, amps, omegas, room, reg, theta)
        _, Y, vpk, tpk = trajectory_limits(robot, traj, reg, theta)
        score, rel = _score(model, Y)
        if best is None or score < best.score:
            best = ExcitingDesign(traj, score, rel, vpk, tpk, n_cand)
    assert best is not None
    return best
