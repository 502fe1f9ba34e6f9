"""Desired joint trajectories q_d(t), q̇_d(t), q̈_d(t) of N joints.

The scenario form is "offset + sum of cosines" per joint (Pinocchio's joint order),

    q_i(t) = offset_i + Σ_k A_ik cos(ω_ik t + φ_ik)    [rad or m; A rad or m, ω rad/s, φ rad],

which includes the paper's trajectory (§V):
q_d(t) = [1 + 0.1 cos t, −π/2 − (1 + 0.1 cos t) + 0.1 cos 0.3 t].

The controller needs only :class:`Trajectory`: q_d, q̇_d, q̈_d at one instant written into an
array it owns (no allocation in the control loop). A :class:`CosineTrajectory` also hands its
coefficients to the controller's compiled step (:attr:`CosineTrajectory.coefficients`), which
evaluates it in the same call.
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
        """Write q_d(t), q̇_d(t), q̈_d(t) into the rows of ``out`` (shape (3, N), float64,
        C-contiguous), allocating nothing."""


@dataclass(frozen=True)
class JointCosines:
    """One joint's q(t) = offset [rad or m] + Σ A cos(ω t + φ), ``terms`` (A [rad or m],
    ω [rad/s], φ [rad]) per cosine."""

    offset: float
    terms: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        if not math.isfinite(self.offset):
            raise ValueError(f"offset = {self.offset!r} must be finite")
        for term in self.terms:
            if len(term) != 3 or not all(math.isfinite(x) for x in term):
                raise ValueError(
                    f"each cosine is [amplitude, angular_frequency rad/s, phase rad] of "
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
    """q_d(t) of N joints, one :class:`JointCosines` each (Pinocchio's joint order; at least
    one, else ValueError)."""

    def __init__(self, *joints: JointCosines) -> None:
        if len(joints) == 1 and not isinstance(joints[0], JointCosines):
            joints = tuple(joints[0])  # type: ignore[arg-type]
        self.joints: tuple[JointCosines, ...] = tuple(joints)
        if not self.joints:
            raise ValueError("a trajectory needs at least one joint")
        n = len(self.joints)
        K = max(1, max(len(j.terms) for j in self.joints))
        self._offset = np.array([j.offset for j in self.joints], dtype=float)
        self._A, self._w, self._phi = (np.zeros((n, K)) for _ in range(3))
        for i, j in enumerate(self.joints):
            a, w, p = j.arrays
            self._A[i, : a.size], self._w[i, : w.size], self._phi[i, : p.size] = a, w, p
        self.coefficients = np.zeros((n, 2 + 3 * K))
        """Per joint [offset, number of terms, A₁, ω₁, φ₁, …] (the compiled evaluation's)."""
        for i, j in enumerate(self.joints):
            self.coefficients[i, 0] = j.offset
            self.coefficients[i, 1] = len(j.terms)
            if j.terms:
                self.coefficients[i, 2 : 2 + 3 * len(j.terms)] = np.asarray(j.terms).ravel()

    @property
    def n(self) -> int:
        """Number of joints N."""
        return len(self.joints)

    def __repr__(self) -> str:
        return f"CosineTrajectory{tuple(self.joints)!r}"

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q̇_d, q̈_d) at time t [s], each shape (N,) (new arrays)."""
        out = np.empty((3, self.n))
        _k.cosines(float(t), self.coefficients, out)
        return out[0], out[1], out[2]

    def evaluate_into(self, t: float, out: np.ndarray) -> None:
        """q_d, q̇_d, q̈_d at time t [s] into the rows of ``out`` (3, N) (see :class:`Trajectory`)."""
        _k.cosines(t, self.coefficients, out)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorized: times t [s] of shape (m,) → q_d, q̇_d, q̈_d, each of shape (m, N)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        arg = t[:, None, None] * self._w[None] + self._phi[None]
        c, s = np.cos(arg), np.sin(arg)
        Aw, Aw2 = self._A * self._w, self._A * self._w**2
        q = self._offset + np.einsum("ik,mik->mi", self._A, c)
        return q, -np.einsum("ik,mik->mi", Aw, s), -np.einsum("ik,mik->mi", Aw2, c)

    @property
    def max_frequency(self) -> float:
        """Largest |ω| of any term [rad/s]."""
        return float(np.abs(self._w[self._A != 0]).max(initial=0.0))

    def to_dict(self) -> dict[str, object]:
        """The scenario-file form ``{"q1": {offset, cos}, …}``."""
        return {f"q{i + 1}": j.to_dict() for i, j in enumerate(self.joints)}

    @classmethod
    def from_terms(
        cls, offsets: Sequence[float], *terms: Sequence[Sequence[float]]
    ) -> CosineTrajectory:
        """Build from offsets [rad or m] and per-joint lists of [A, ω, φ] (missing: none)."""

        def pack(ts: Sequence[Sequence[float]]) -> tuple[tuple[float, float, float], ...]:
            return tuple((float(t[0]), float(t[1]), float(t[2])) for t in ts)

        per = list(terms) + [()] * (len(offsets) - len(terms))
        return cls(*(JointCosines(float(o), pack(ts)) for o, ts in zip(offsets, per, strict=True)))


def paper_trajectory() -> CosineTrajectory:
    """The paper's §V trajectory: q_d = [1 + 0.1 cos t, −π/2 − (1 + 0.1 cos t) + 0.1 cos 0.3t]."""
    return CosineTrajectory.from_terms(
        (1.0, -math.pi / 2 - 1.0),
        [(0.1, 1.0, 0.0)],
        [(-0.1, 1.0, 0.0), (0.1, 0.3, 0.0)],
    )
