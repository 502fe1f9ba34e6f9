"""Desired trajectories of N joints: offset + sum of cosines per joint.

Joint i (Pinocchio's joint order, i = 1 … N) follows

    q_i(t) = offset_i + Σ_k A_ik cos(ω_ik t + φ_ik)     [rad or m; A rad or m, ω rad/s, φ rad],

the scenario form of :class:`rassor_pin.control.trajectory.JointCosines`
(``q3 = {offset = 0.2, cos = [[A, ω, φ], ...]}``) for any number of joints. Evaluation of one
instant writes into preallocated arrays (no allocation per control step).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .trajectory import CosineTrajectory, JointCosines

__all__ = ["MultiCosineTrajectory"]


class MultiCosineTrajectory:
    """q_d(t) of N joints, each an offset plus a sum of cosines.

    Args:
        joints: One :class:`JointCosines` per joint, in Pinocchio's joint order.

    Raises:
        ValueError: no joint.
    """

    def __init__(self, joints: Sequence[JointCosines]) -> None:
        self.joints = tuple(joints)
        if not self.joints:
            raise ValueError("a trajectory needs at least one joint")
        n = len(self.joints)
        K = max(1, max(len(j.terms) for j in self.joints))
        self._offset = np.array([j.offset for j in self.joints], dtype=float)
        self._A = np.zeros((n, K))
        self._w = np.zeros((n, K))
        self._phi = np.zeros((n, K))
        for i, j in enumerate(self.joints):
            a, w, p = j.arrays
            self._A[i, : a.size], self._w[i, : w.size], self._phi[i, : p.size] = a, w, p
        self._Aw = self._A * self._w
        self._Aw2 = self._A * self._w**2
        self._arg = np.empty((n, K))
        self._c = np.empty((n, K))
        self._s = np.empty((n, K))
        self.q = np.empty(n)
        """q_d of the last :meth:`__call__` (overwritten by the next)."""
        self.dq = np.empty(n)
        """q̇_d of the last call."""
        self.ddq = np.empty(n)
        """q̈_d of the last call."""

    @property
    def n(self) -> int:
        """Number of joints N."""
        return len(self.joints)

    def __repr__(self) -> str:
        return f"MultiCosineTrajectory({list(self.joints)!r})"

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q̇_d, q̈_d) at time t [s], each shape (N,): the arrays :attr:`q`, :attr:`dq`,
        :attr:`ddq`, overwritten by the next call (copy them to keep them)."""
        np.multiply(self._w, t, out=self._arg)
        self._arg += self._phi
        np.cos(self._arg, out=self._c)
        np.sin(self._arg, out=self._s)
        np.einsum("ik,ik->i", self._A, self._c, out=self.q)
        self.q += self._offset
        np.einsum("ik,ik->i", self._Aw, self._s, out=self.dq)
        self.dq *= -1.0
        np.einsum("ik,ik->i", self._Aw2, self._c, out=self.ddq)
        self.ddq *= -1.0
        return self.q, self.dq, self.ddq

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorized: times t [s] of shape (m,) → q_d, q̇_d, q̈_d of shape (m, N)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        arg = t[:, None, None] * self._w[None] + self._phi[None]
        c, s = np.cos(arg), np.sin(arg)
        q = self._offset + np.einsum("ik,mik->mi", self._A, c)
        return q, -np.einsum("ik,mik->mi", self._Aw, s), -np.einsum("ik,mik->mi", self._Aw2, c)

    @property
    def max_frequency(self) -> float:
        """Largest |ω| of any term [rad/s]."""
        return float(np.abs(self._w[self._A != 0]).max(initial=0.0))

    def to_dict(self) -> dict[str, object]:
        """The scenario-file form ``{"q1": {offset, cos}, …}``."""
        return {f"q{i + 1}": j.to_dict() for i, j in enumerate(self.joints)}

    @classmethod
    def from_two_joint(cls, trajectory: CosineTrajectory) -> MultiCosineTrajectory:
        """The same trajectory as the 2-joint paper route's."""
        return cls(trajectory.joints)
