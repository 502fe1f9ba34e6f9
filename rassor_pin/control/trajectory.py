"""Desired joint trajectories q_d(t), q̇_d(t), q̈_d(t).

The scenario form is "offset + sum of cosines" per joint,
q_i(t) = offset_i + Σ_k A_k cos(ω_k t + φ_k)  [rad; A rad, ω rad/s, φ rad],
which includes the paper's trajectory (§V):
q_d(t) = [1 + 0.1 cos t, −π/2 − (1 + 0.1 cos t) + 0.1 cos 0.3 t].

The controller needs only :class:`Trajectory`: q_d, q̇_d, q̈_d at one instant written into an
array it owns (no allocation in the control loop).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from . import _trajectory_kernels as _k

__all__ = ["CosineTrajectory", "JointCosines", "Trajectory", "paper_trajectory"]


@runtime_checkable
class Trajectory(Protocol):
    """A desired joint trajectory, as the controller uses it."""

    def evaluate_into(self, t: float, out: np.ndarray) -> None:
        """Write q_d(t) [rad], q̇_d(t) [rad/s], q̈_d(t) [rad/s²] into the rows of ``out``
        (shape (3, 2), float64, C-contiguous), allocating nothing."""


@dataclass(frozen=True)
class JointCosines:
    """One joint's q(t) = offset + Σ A cos(ω t + φ).

    Attributes:
        offset: Constant part [rad].
        terms: (A [rad], ω [rad/s], φ [rad]) per cosine.
    """

    offset: float
    terms: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        if not math.isfinite(self.offset):
            raise ValueError(f"offset = {self.offset!r} rad must be finite")
        for term in self.terms:
            if len(term) != 3 or not all(math.isfinite(x) for x in term):
                raise ValueError(
                    f"each cosine is [amplitude rad, angular_frequency rad/s, phase rad] of "
                    f"finite numbers, got {term!r}"
                )

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, ω, φ) as arrays."""
        if not self.terms:
            z = np.zeros(0)
            return z, z, z
        a = np.asarray(self.terms, dtype=float)
        return a[:, 0], a[:, 1], a[:, 2]

    def to_dict(self) -> dict[str, object]:
        """The scenario-file form ``{offset = ..., cos = [[A, ω, φ], ...]}``."""
        return {"offset": self.offset, "cos": [list(t) for t in self.terms]}


class CosineTrajectory:
    """q_d(t) for both joints as offset + sum of cosines.

    Args:
        q1: Arm joint (q1).
        q2: Drum joint (q2, relative to the arm).
    """

    def __init__(self, q1: JointCosines, q2: JointCosines) -> None:
        self.joints = (q1, q2)
        arrays = [j.arrays for j in self.joints]
        self._offset = np.array([q1.offset, q2.offset])
        self._A = [a[0] for a in arrays]
        self._w = [a[1] for a in arrays]
        self._phi = [a[2] for a in arrays]
        # Per joint [offset, number of terms, A₁, ω₁, φ₁, …] for the compiled evaluation.
        K = max(len(j.terms) for j in self.joints)
        self._coef = np.zeros((2, 2 + 3 * K))
        for i, j in enumerate(self.joints):
            self._coef[i, 0] = j.offset
            self._coef[i, 1] = len(j.terms)
            self._coef[i, 2 : 2 + 3 * len(j.terms)] = np.asarray(j.terms, dtype=float).ravel()

    def __repr__(self) -> str:
        return f"CosineTrajectory(q1={self.joints[0]!r}, q2={self.joints[1]!r})"

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d [rad], q̇_d [rad/s], q̈_d [rad/s²]) at time t [s], each shape (2,)."""
        out = np.empty((3, 2))
        _k.cosines(float(t), self._coef, out)
        return out[0], out[1], out[2]

    def evaluate_into(self, t: float, out: np.ndarray) -> None:
        """q_d, q̇_d, q̈_d at time t [s] into the rows of ``out`` (3, 2) (see :class:`Trajectory`)."""
        _k.cosines(t, self._coef, out)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorized: times t [s] of shape (n,) → three arrays of shape (n, 2)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        q = np.tile(self._offset, (t.size, 1))
        dq = np.zeros_like(q)
        ddq = np.zeros_like(q)
        for i in range(2):
            if self._A[i].size == 0:
                continue
            arg = np.outer(t, self._w[i]) + self._phi[i]
            c, s = np.cos(arg), np.sin(arg)
            q[:, i] += c @ self._A[i]
            dq[:, i] -= s @ (self._A[i] * self._w[i])
            ddq[:, i] -= c @ (self._A[i] * self._w[i] ** 2)
        return q, dq, ddq

    @classmethod
    def from_terms(
        cls,
        offsets: Sequence[float],
        terms1: Sequence[Sequence[float]] = (),
        terms2: Sequence[Sequence[float]] = (),
    ) -> CosineTrajectory:
        """Build from offsets [rad] and per-joint lists of [A, ω, φ]."""

        def terms(ts: Sequence[Sequence[float]]) -> tuple[tuple[float, float, float], ...]:
            return tuple((float(t[0]), float(t[1]), float(t[2])) for t in ts)

        return cls(
            JointCosines(float(offsets[0]), terms(terms1)),
            JointCosines(float(offsets[1]), terms(terms2)),
        )


def paper_trajectory() -> CosineTrajectory:
    """The paper's §V trajectory: q_d = [1 + 0.1 cos t, −π/2 − (1 + 0.1 cos t) + 0.1 cos 0.3t]."""
    return CosineTrajectory.from_terms(
        (1.0, -math.pi / 2 - 1.0),
        [(0.1, 1.0, 0.0)],
        [(-0.1, 1.0, 0.0), (0.1, 0.3, 0.0)],
    )
