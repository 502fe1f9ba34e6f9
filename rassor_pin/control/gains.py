"""Gains of the tracking controller (15) and the update law (26) with the stack policy: the
paper's Table 1 by default (k = 50, α = 1, Γ = 50 I, k_icl = 0.05, Δt = 0.2 s); any robot's own
scaled ones come from :func:`rassor_pin.control.gains_scaling.default_gains`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .icl import StackPolicy
from .laws import LAW_NAMES

__all__ = ["PAPER_K", "Gains"]

PAPER_K = 50.0
"""The paper's feedback gain k [N·m·s/rad] (Table 1)."""


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} = {value!r} must be a finite number")
    if value <= 0:
        raise ValueError(f"{name} = {value!r} must be > 0")
    return float(value)


@dataclass(frozen=True)
class Gains:
    """Controller and update-law gains (paper Table 1 defaults).

    Attributes:
        k: Feedback gain k of eq. (15): one number for every joint, or one per joint
            [N·m·s/rad or N·s/m].
        alpha: α of eq. (11) [1/s].
        gamma: Γ of eq. (26): a scalar (Γ = γ I), p diagonal entries, or a p×p matrix.
        k_icl: k_icl of eq. (26).
        window: Δt of eqs (19)–(20) [s].
        policy: History-stack policy.
        law: The update law of θ̂, one of :data:`~rassor_pin.control.laws.LAW_NAMES`
            (``"icl"``: the paper's (26)).
    """

    k: float | tuple[float, ...] = PAPER_K
    alpha: float = 1.0
    gamma: float | tuple[float, ...] | tuple[tuple[float, ...], ...] = 50.0
    k_icl: float = 0.05
    window: float = 0.2
    policy: StackPolicy = field(default_factory=StackPolicy)
    law: str = "icl"

    def __post_init__(self) -> None:
        if self.law not in LAW_NAMES:
            raise ValueError(f"law = {self.law!r} must be one of {LAW_NAMES}")
        for name in ("alpha", "k_icl", "window"):
            _positive(name, getattr(self, name))
        ks = (self.k,) if isinstance(self.k, int | float) else tuple(self.k)
        for i, k in enumerate(ks):
            _positive("k" if len(ks) == 1 else f"k[{i}]", k)
        g = np.asarray(self.gamma, dtype=float)
        if g.ndim == 0:
            _positive("gamma", float(g))
        elif not np.all(np.isfinite(g)):
            raise ValueError("gamma (Γ) must be finite")

    def k_vector(self, n: int) -> np.ndarray:
        """K's diagonal for n joints."""
        if isinstance(self.k, int | float):
            return np.full(n, float(self.k))
        k = np.asarray(self.k, dtype=float)
        if k.shape != (n,):
            raise ValueError(f"k has {k.size} entries; the robot has {n} joints")
        return k

    def gamma_matrix(self, p: int) -> np.ndarray:
        """Γ as a p×p matrix; checks it is symmetric positive definite."""
        g = np.asarray(self.gamma, dtype=float)
        if g.ndim == 0:
            G = float(g) * np.eye(p)
        elif g.shape == (p,):
            G = np.diag(g)
        elif g.shape == (p, p):
            G = g
        else:
            raise ValueError(
                f"gamma must be a scalar, {p} numbers or {p}×{p} (one per parameter), got "
                f"shape {g.shape}"
            )
        if not np.allclose(G, G.T) or np.linalg.eigvalsh(0.5 * (G + G.T))[0] <= 0:
            raise ValueError("gamma (Γ) must be symmetric positive definite")
        return G

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form of ``[gains]``."""
        out: dict[str, Any] = {
            "k": self.k if isinstance(self.k, int | float) else list(self.k),
            "alpha": self.alpha,
            "gamma": self.gamma
            if isinstance(self.gamma, int | float)
            else np.asarray(self.gamma, dtype=float).tolist(),
            "k_icl": self.k_icl,
            "window": self.window,
            "policy": self.policy.name,
            "lambda_stop": self.policy.lambda_stop,
            "data_gain": self.policy.data_gain,
        }
        if self.policy.skip_reversals is not None:
            out["skip_reversals"] = self.policy.skip_reversals
        if self.law != "icl":
            out["law"] = self.law
        return out
