"""Plausibility of a log and of what the estimate made of it, against the robot's URDF.

Four kinds of check, each with a named tolerance:

* **torque scale** (:func:`check_torque_scale`, before any work): a log whose torques are not
  in N·m for this robot (mN·m, kN·m, a wrong URDF) is refused with the factor and the unit it
  suggests: the 99th-percentile |τ| against the URDF's effort limits, and the typical |τ1|
  against the model's gravity torque at the logged angles (:func:`gravity_torque`), on the
  joint with the largest gravity torque.
* **θ̂ a physical arm** (:func:`theta_problem`, the paper's θ): M(q) = [[p1 + 2 p3 c2, p2 + p3 c2],
  [p2 + p3 c2, p2]] (eq. 2) is positive definite for every q2 iff p2 > 0 and
  det M = (p1 − p2) p2 − p3² c2² > 0 for all c2 ∈ [−1, 1], i.e. (p1 − p2) p2 > p3² (which
  with p2 > 0 also gives p1 > p2). Every rigid arm satisfies it: p1 − p2 = I1 + m2 a1²,
  p2 = I2 and p3 = a1 h2, and h2² ≤ m2 I2 (Cauchy–Schwarz on the drum's mass distribution), so
  p3² = a1² h2² ≤ (m2 a1²) I2 ≤ (p1 − p2) p2, with equality only for a massless arm and a
  point-mass drum. p1 ≥ m2 a1² > 0 always.
  Any other parameterization: M(q; θ̂) positive definite at the logged configurations
  (:func:`mass_matrix_problem`).
* **g** (:func:`gravity_problem`): p3 = a1 h2 and G2 = g h2 for any drum, so the paper's fit
  implies g = a1 Ĝ2 / p̂3 independently of the g given; a gravity-split parameterization has the
  same information in each first moment's inertial and gravity columns. A contradiction beyond
  its uncertainty and :data:`GRAVITY_REL_TOL` means the log was recorded under another gravity
  (or the URDF's lengths are wrong).
* **masses** (:func:`mass_problem`): within the URDF's plausible payload range
  [0, :func:`payload_limit`] (beyond its uncertainty), and determined to better than
  :data:`MASS_STD_FRACTION` of that range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..dynamics.regressor import Regressor
from ..exceptions import LogError
from ..model.robot import RobotModel
from ..model.validation import MAX_LINK_MASS_KG
from ..params import EFFORT_UNITS, I_G2, I_P1, I_P2, I_P3, effort_column

__all__ = [
    "EFFORT_FACTOR",
    "GRAVITY_FREE_ESTIMATORS",
    "GRAVITY_REL_TOL",
    "GRAVITY_SIGMAS",
    "MASS_SIGMAS",
    "MASS_STD_FRACTION",
    "PD_REL_TOL",
    "PD_SIGMAS",
    "TORQUE_SCALE_FACTOR",
    "check_torque_scale",
    "gravity_problem",
    "gravity_torque",
    "implied_gravity",
    "mass_matrix_problem",
    "mass_problem",
    "payload_limit",
    "theta_problem",
]

EFFORT_FACTOR = 10.0
"""A joint's 99th-percentile |τ| above this multiple of its URDF effort limit is refused."""
TORQUE_SCALE_FACTOR = 30.0
"""Largest accepted factor between a log's typical |τ1| and the model's typical |G1(q)|
(a robot that holds its arm up applies about its gravity torque)."""
MAX_GRAVITY_SAMPLES = 20000
"""Rows (evenly spaced) at which the gravity torque is evaluated for the scale check."""
PD_SIGMAS = 3.0
"""A violation of M(q) > 0 by θ̂ is forgiven only within this many σ (from θ's covariance) ..."""
PD_REL_TOL = 1e-3
"""... and within this fraction of p̂1 (for p2) or p̂1² (for det M): the noise of a massless
arm with a point-mass drum, whose det M is 0 (measured on the shipped robot: det M / p1² =
0.02 with σ 6e-7 on a clean 10 s log)."""
GRAVITY_SIGMAS = 5.0
"""The fit's g = a1 Ĝ2 / p̂3 contradicts the given g when further than this many σ ..."""
GRAVITY_REL_TOL = 0.05
"""... and further than this fraction of g (lunar 1.62 vs 1.65 passes; Earth vs Moon is a
factor 6; measured on clean logs: 1e-6 relative, σ 4e-6)."""
MASS_SIGMAS = 3.0
"""A mass outside [0, payload_limit] by more than this many of its σ is implausible."""
MASS_STD_FRACTION = 0.1
"""A mass whose σ exceeds this fraction of [0, payload_limit] is not determined by the data."""
GRAVITY_FREE_ESTIMATORS = ("eq17_p3", "inertia")
"""Estimators of :mod:`rassor_pin.estimation.paper_estimators` that do not use g."""


# --- torque scale ---------------------------------------------------------------------------


def gravity_torque(q: np.ndarray, robot: RobotModel) -> np.ndarray:
    """The URDF's gravity torque G(q) at (at most MAX_GRAVITY_SAMPLES of) the logged
    coordinates q (n, N) [N·m or N], shape (m, N)."""
    q = np.asarray(q, dtype=float)
    stride = max(1, -(-q.shape[0] // MAX_GRAVITY_SAMPLES))
    data = robot.model.createData()
    configs = robot.configs(q[::stride])
    return np.array([pin.computeGeneralizedGravity(robot.model, data, c) for c in configs])


def check_torque_scale(
    tau: np.ndarray,
    effort_limit: Sequence[float] | np.ndarray,
    gravity_torque: np.ndarray | None = None,
    *,
    joint_units: Sequence[str] | None = None,
    path: str | Path | None = None,
) -> None:
    """Refuse a log whose torques are not in N·m (forces not in N) for a robot.

    Args:
        tau: The log's torques [N·m or N], shape (n, N).
        effort_limit: The URDF's effort limits [N·m or N], shape (N,) (a limit that is not
            finite and > 0 is not checked).
        gravity_torque: Optional: the model's gravity torque at (some of) the logged
            coordinates, shape (m, N); the log's typical |τ| is compared with its typical
            |G(q)| on the joint where that is largest.
        joint_units: ``"rad"`` or ``"m"`` per joint (for the column names; default rad).
        path: The log, for the error.

    Raises:
        LogError: a joint's 99th-percentile |τ| above EFFORT_FACTOR × its effort limit, or
            the typical |τ| more than TORQUE_SCALE_FACTOR times off the typical |G(q)|, with
            the factor and the unit it suggests.
    """
    limits = np.asarray(effort_limit, dtype=float).reshape(-1)
    n = limits.size
    units = ("rad",) * n if joint_units is None else tuple(joint_units)
    tau = np.asarray(tau, dtype=float).reshape(-1, n)
    for j in range(n):
        typical = float(np.percentile(np.abs(tau[:, j]), 99.0))
        lim, unit, col = float(limits[j]), EFFORT_UNITS[units[j]], effort_column(j, units[j])
        if math.isfinite(lim) and lim > 0 and typical > EFFORT_FACTOR * lim:
            raise LogError(
                f"column {col!r}: 99 % of |τ{j + 1}| reach {typical:.4g} {unit}, "
                f"{typical / lim:.3g} × the URDF's effort limit {lim:g} {unit}"
                f"{_milli_hint(typical, lim, unit)}; the {_what(unit)} must be in {unit} (or "
                "is it the wrong URDF?)",
                path,
                col,
                None,
                typical,
            )
    if gravity_torque is not None:
        G = np.asarray(gravity_torque, dtype=float).reshape(-1, n)
        _check_gravity_scale(tau, G, units, path)


def _check_gravity_scale(
    tau: np.ndarray, G: np.ndarray, units: Sequence[str], path: str | Path | None
) -> None:
    """The typical |τ| against the typical |G(q)| on the joint where |G| is largest."""
    g_typ_all = np.median(np.abs(G), axis=0)
    j = int(np.argmax(g_typ_all))
    tau_typ, g_typ = float(np.median(np.abs(tau[:, j]))), float(g_typ_all[j])
    if not (g_typ > 0 and tau_typ > 0):
        return
    ratio = tau_typ / g_typ
    if 1 / TORQUE_SCALE_FACTOR <= ratio <= TORQUE_SCALE_FACTOR:
        return
    unit, col = EFFORT_UNITS[units[j]], effort_column(j, units[j])
    what = "torque" if unit == "N·m" else "force"
    raise LogError(
        f"column {col!r}: the typical |τ{j + 1}| {tau_typ:.4g} {unit} is {ratio:.3g} × "
        f"the URDF's gravity {what} at the logged coordinates ({g_typ:.4g} {unit})"
        f"{_scale_hint(ratio, unit)}; the {_what(unit)} must be in {unit} (or is it the wrong "
        "URDF, gravity or q_offset?)",
        path,
        col,
        None,
        tau_typ,
    )


def _what(unit: str) -> str:
    return "torques" if unit == "N·m" else "forces"


def _milli_hint(typical: float, limit: float, unit: str) -> str:
    if typical / 1000.0 <= limit:
        return f" (in m{unit}? ÷ 1000 gives {typical / 1000:.4g} {unit}, within the limit)"
    return " (scaled, or corrupt?)"


def _scale_hint(ratio: float, unit: str) -> str:
    for factor, prefix in ((1000.0, "m"), (1e-3, "k"), (1e6, "µ")):
        if 0.3 * factor <= ratio <= 3 * factor:
            return f" (in {prefix}{unit}? × {1 / factor:g} gives {unit})"
    return ""


# --- θ̂ and g --------------------------------------------------------------------------------


def _std(grad: np.ndarray, cov: np.ndarray) -> float:
    """First-order σ of a function of θ with gradient ``grad`` (0 if the covariance is NaN)."""
    var = float(grad @ cov @ grad)
    return math.sqrt(var) if math.isfinite(var) and var > 0 else 0.0


def theta_problem(theta: np.ndarray, cov: np.ndarray, label: str = "θ̂") -> str:
    """Why θ̂ is not a physical arm (M(q) not positive definite for some q2), or ``""``."""
    p1, p2, p3 = (float(theta[i]) for i in (I_P1, I_P2, I_P3))
    shown = f"{label} has p1 = {p1:.4g}, p2 = {p2:.4g}, p3 = {p3:.4g} kg·m²"
    if not p1 > 0:
        return f"{shown}: p1 ≤ 0 (no arm has it: p1 ≥ m2 a1²), so M(q) is not positive definite"
    g_p2 = np.zeros(theta.size)
    g_p2[I_P2] = 1.0
    if p2 <= 0 and not _forgiven(p2, _std(g_p2, cov), p1):
        return f"{shown}: p2 = I2 ≤ 0, so M(q) is not positive definite"
    det = (p1 - p2) * p2 - p3**2
    g_det = np.zeros(theta.size)
    g_det[[I_P1, I_P2, I_P3]] = (p2, p1 - 2 * p2, -2 * p3)
    if det <= 0 and not _forgiven(det, _std(g_det, cov), p1**2):
        return (
            f"{shown}: (p1 − p2) p2 − p3² = {det:.3g} ≤ 0, so M(q) is not positive definite "
            "for every drum angle"
        )
    return ""


def _forgiven(margin: float, std: float, scale: float) -> bool:
    """A small violation within the noise (a degenerate but physical arm)."""
    return -margin <= PD_SIGMAS * std and -margin <= PD_REL_TOL * scale


def implied_gravity(theta: np.ndarray, cov: np.ndarray, a1: float) -> tuple[float, float]:
    """(g, σ) implied by the fit: a1 Ĝ2 / p̂3 [m/s²] (NaN if p̂3 = 0)."""
    p3, G2 = float(theta[I_P3]), float(theta[I_G2])
    if p3 == 0 or not math.isfinite(p3):
        return math.nan, math.nan
    grad = np.zeros(theta.size)
    grad[I_G2], grad[I_P3] = a1 / p3, -a1 * G2 / p3**2
    return a1 * G2 / p3, _std(grad, cov)


def mass_matrix_problem(reg: Regressor, theta: np.ndarray, q: np.ndarray) -> str:
    """Why M(q; θ̂) is not positive definite at some of the configurations q (m, N), or ``""``
    (the inertial columns of θ̂ through the regressor's mass-matrix columns)."""
    r = reg.r
    for qk in q:
        reg.polar(qk)
        M = np.einsum("jic,c->ij", reg.Mc, theta[:r])
        M = 0.5 * (M + M.T)
        w = np.linalg.eigvalsh(M)
        if not w[0] > 1e-12 * max(float(np.abs(w).max()), 1e-300):
            return (
                f"M(q; θ̂) is not positive definite at q = {np.round(qk, 4).tolist()} "
                f"(eigenvalue {w[0]:.3g}): no rigid robot has this θ̂"
            )
    return ""


def _split_gravity(theta: np.ndarray, names: Sequence[str], g: float) -> tuple[float, float]:
    """g implied by a gravity-split θ̂: each first moment's gravity column over its inertial
    one, weighted by size; (NaN, NaN) without matched pairs."""
    idx = {n: i for i, n in enumerate(names)}
    ratios, weights = [], []
    for n, i in idx.items():
        j = idx.get(f"{n}@g")
        if j is not None and n.split(".")[-1] in ("mx", "my", "mz") and abs(theta[i]) > 0:
            ratios.append(g * theta[j] / theta[i])
            weights.append(abs(theta[i]))
    if not ratios:
        return math.nan, math.nan
    w = np.asarray(weights)
    r = np.asarray(ratios)
    mean = float(np.sum(w * r) / np.sum(w))
    return mean, float(np.sqrt(np.sum(w * (r - mean) ** 2) / np.sum(w)))


def gravity_problem(
    theta: np.ndarray,
    cov: np.ndarray,
    robot: RobotModel,
    names: Sequence[str] | None = None,
) -> str:
    """Why the given g contradicts the fit's own (a1 Ĝ2 / p̂3 of the paper's θ, or the
    gravity-split first moments' ratio), or ``""``."""
    g = robot.gravity
    if names is not None and any(n.endswith("@g") for n in names):
        g_fit, std = _split_gravity(theta, names, g)
    elif robot.paper is not None and theta.size == 9:
        g_fit, std = implied_gravity(theta, cov, robot.paper.constants.a1)
    else:
        return ""
    if not math.isfinite(g_fit):
        return ""
    off = abs(g_fit - g)
    if off <= GRAVITY_SIGMAS * std or off <= GRAVITY_REL_TOL * g:
        return ""
    return (
        f"the fit implies g = a1·Ĝ2/p̂3 = {g_fit:.4g} ± {std:.2g} m/s², but g = {g:g} m/s² was "
        f"given: pass --gravity {g_fit:.3g} (the gravity the log was recorded under), or check "
        "the URDF's arm length a1"
    )


# --- masses ---------------------------------------------------------------------------------


def payload_limit(robot: RobotModel, link: str | None = None) -> float:
    """The heaviest payload [kg] of ``link`` (default: the first) the joints' effort limits
    can hold at rest: min over the joints that carry it of effort_j / max_q |∂G_j/∂m(q)|,
    over random configurations within the limits (the rest of the robot's own load left out,
    so this is an upper bound); :data:`MAX_LINK_MASS_KG` if the URDF gives no usable limit."""
    from ..dynamics.parameterization import random_states

    if not robot.payloads:
        return MAX_LINK_MASS_KG
    name = link or robot.payload_links[0]
    p = robot.payload(name)
    one = robot.with_payload_masses({name: p.mass + 1.0})
    q = random_states(robot, 64, np.random.default_rng(3))[0]
    dG = np.abs(gravity_torque(q, one) - gravity_torque(q, robot)).max(axis=0)
    effort = robot.effort_limit
    ok = np.isfinite(effort) & (effort > 0) & (dG > 1e-12)
    if not ok.any():
        return MAX_LINK_MASS_KG
    return float(np.min(effort[ok] / dG[ok]))


def mass_problem(kg: float, std_kg: float, limit: float) -> str:
    """Why a regolith mass is not plausible (outside [0, limit] or too uncertain), or ``""``."""
    std = std_kg if math.isfinite(std_kg) else 0.0
    shown = f"{kg:.4g} ± {std:.2g} kg"
    if kg < -MASS_SIGMAS * std:
        return f"{shown} is negative beyond its uncertainty"
    if kg > limit + MASS_SIGMAS * std:
        return f"{shown} is more than the {limit:.4g} kg the URDF's effort limits can hold at rest"
    if std > MASS_STD_FRACTION * limit:
        return (
            f"{shown}: σ is more than {MASS_STD_FRACTION:g} of the plausible range 0–{limit:.4g} kg"
        )
    return ""
