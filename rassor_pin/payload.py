"""Regolith-mass estimators from θ̂ (paper eq. 17 and physically consistent alternatives).

Every estimator returns a :class:`MassEstimate` with an uncertainty and an ``identifiable``
flag: before θ̂ has converged eq. (17) has a pole at p̂2 = 0, and a mass of ±10⁶ kg is
reported as "not yet identifiable" instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .model import KnownConstants

__all__ = [
    "DEFAULT_ESTIMATOR",
    "ESTIMATORS",
    "MassEstimate",
    "estimate_all",
    "eq17",
    "eq17_series",
]

A2_MIN_FRACTION = 1e-3
"""eq. (17) is flagged not identifiable while the implied a2 = g p̂2 / Ĝ2 is below this
fraction of a1 (p̂2 → 0: the pole of eq. 17)."""
A2_MAX_FRACTION = 10.0
"""... or above this multiple of a1 (a drum centre of mass far outside the robot)."""


@dataclass(frozen=True)
class MassEstimate:
    """A regolith-mass estimate.

    Attributes:
        name: Estimator name.
        kg: Estimated regolith mass [kg] (NaN when not identifiable).
        std_kg: One-sigma uncertainty [kg] (NaN when unknown).
        identifiable: Whether the data determine the estimate.
        reason: Why not identifiable (empty otherwise).
    """

    name: str
    kg: float
    std_kg: float
    identifiable: bool
    reason: str = ""

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly form (NaN → None)."""
        return {
            "kg": self.kg if math.isfinite(self.kg) else None,
            "std_kg": self.std_kg if math.isfinite(self.std_kg) else None,
            "identifiable": self.identifiable,
            "reason": self.reason,
        }


def _eq17_guard(p2: float, G2: float, c: KnownConstants) -> str:
    if not (math.isfinite(p2) and math.isfinite(G2)):
        return "θ̂ is not finite"
    if p2 <= 0 or G2 <= 0:
        return f"p̂2 = {p2:.3g} kg·m² and Ĝ2 = {G2:.3g} N·m must both be > 0 (not yet converged)"
    a2 = c.g * p2 / G2
    if a2 < A2_MIN_FRACTION * c.a1 or a2 > A2_MAX_FRACTION * c.a1:
        return f"implied a2 = g p̂2/Ĝ2 = {a2:.3g} m is not physical (not yet converged)"
    return ""


def eq17(
    theta_hat: np.ndarray, constants: KnownConstants, theta_cov: np.ndarray | None = None
) -> MassEstimate:
    """Paper eq. (17): m̂_reg = Ĝ2² / (p̂2 g²) − m_ex.

    Args:
        theta_hat: θ̂, shape (9,).
        constants: Known g [m/s²] and m_ex [kg].
        theta_cov: Covariance of θ̂ (9×9), for a first-order uncertainty; optional.
    """
    p2, G2 = float(theta_hat[1]), float(theta_hat[4])
    reason = _eq17_guard(p2, G2, constants)
    if reason:
        return MassEstimate("eq17", math.nan, math.nan, False, reason)
    g2 = constants.g**2
    kg = G2 * G2 / (p2 * g2) - constants.m_ex
    std = math.nan
    if theta_cov is not None:
        J = np.zeros(9)
        J[1] = -G2 * G2 / (p2 * p2 * g2)
        J[4] = 2 * G2 / (p2 * g2)
        std = math.sqrt(max(float(J @ theta_cov @ J), 0.0))
    return MassEstimate("eq17", kg, std, True)


def eq17_series(theta_hat: np.ndarray, constants: KnownConstants) -> np.ndarray:
    """eq. (17) along a history θ̂(t) of shape (n, 9) [kg]; NaN where not identifiable."""
    th = np.asarray(theta_hat, dtype=float)
    p2, G2 = th[:, 1], th[:, 4]
    with np.errstate(divide="ignore", invalid="ignore"):
        a2 = constants.g * p2 / G2
        m = G2 * G2 / (p2 * constants.g**2) - constants.m_ex
    ok = (
        (p2 > 0)
        & (G2 > 0)
        & (a2 >= A2_MIN_FRACTION * constants.a1)
        & (a2 <= A2_MAX_FRACTION * constants.a1)
        & np.isfinite(m)
    )
    return np.where(ok, m, np.nan)


Estimator = Callable[..., MassEstimate]

ESTIMATORS: dict[str, Estimator] = {"eq17": eq17}
"""Every mass estimator by name: f(theta_hat, constants, theta_cov=None) -> MassEstimate."""

DEFAULT_ESTIMATOR = "eq17"
"""The estimator whose value is reported as m̂_reg."""


def estimate_all(
    theta_hat: np.ndarray, constants: KnownConstants, theta_cov: np.ndarray | None = None
) -> dict[str, MassEstimate]:
    """Every estimator of :data:`ESTIMATORS` on one θ̂."""
    return {name: f(theta_hat, constants, theta_cov) for name, f in ESTIMATORS.items()}
