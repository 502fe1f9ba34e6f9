"""Gains of the tracking controller (15) and the ICL update law (26), with the stack policy.

A leaf of :mod:`rassor_pin.control` (no controller object): the offline replays of
:mod:`rassor_pin.estimation` take their Γ, k_icl, Δt and stack policy from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..params import N_THETA
from .icl import StackPolicy

__all__ = ["Gains"]


@dataclass(frozen=True)
class Gains:
    """Controller and update-law gains (paper Table 1 defaults).

    Attributes:
        k: Feedback gain k of eq. (15) [N·m·s/rad].
        alpha: α of eq. (11) [1/s].
        gamma: Γ of eq. (26): a scalar (Γ = γ I), 9 diagonal entries, or a 9×9 matrix.
        k_icl: k_icl of eq. (26).
        window: Δt of eqs (19)–(20) [s].
        policy: History-stack policy.
    """

    k: float = 50.0
    alpha: float = 1.0
    gamma: float | tuple[float, ...] | tuple[tuple[float, ...], ...] = 50.0
    k_icl: float = 0.05
    window: float = 0.2
    policy: StackPolicy = field(default_factory=StackPolicy)

    def gamma_matrix(self) -> np.ndarray:
        """Γ as a 9×9 matrix; checks it is symmetric positive definite."""
        g = np.asarray(self.gamma, dtype=float)
        if g.ndim == 0:
            G = float(g) * np.eye(N_THETA)
        elif g.shape == (N_THETA,):
            G = np.diag(g)
        elif g.shape == (N_THETA, N_THETA):
            G = g
        else:
            raise ValueError(f"gamma must be a scalar, 9 numbers or 9×9, got shape {g.shape}")
        if not np.allclose(G, G.T) or np.linalg.eigvalsh(0.5 * (G + G.T))[0] <= 0:
            raise ValueError("gamma (Γ) must be symmetric positive definite")
        return G

    def __post_init__(self) -> None:
        for name in ("k", "alpha", "k_icl", "window"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} must be a positive number")
        self.gamma_matrix()
