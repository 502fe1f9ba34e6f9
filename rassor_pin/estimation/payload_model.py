"""Payload masses of any robot: θ as an affine function of the payload links' parameters.

Some fixed links (regolith in a drum, soil in a bucket, a tool at a flange) have unknown
inertial parameters; everything else in the URDF is trusted. With φ_l the 10 standard
parameters of payload link l in its own frame and f the friction coefficients,

    θ = K (π₀ + Σ_l P_l X_l φ_l) + [f_v; f_s],

with K the parameterization's map (:mod:`rassor_pin.dynamics.parameterization`), X_l the
link-to-body-frame map of the parameters, P_l the body's slot in π and π₀ the URDF's π without
the payloads. Not every direction of φ_l acts on the torques: a planar arm never sees a
payload's inertia about the other axes. The torque response of φ_l, Y(q, q̇, q̈) K P_l X_l D_l
(D_l the columns' scales), is stacked over random states and its SVD gives the directions that
act, V_l (relative singular-value cut :data:`OBSERVABLE_RTOL`); the unknowns are their
coordinates z_l = V_lᵀ D_l⁻¹ φ_l (3 for the paper's drum: mass, first moment along the arm,
inertia about the axis), and θ = A z + c with z = [z_1, …, z_P, f_v, f_s] (:class:`PayloadModel`).

The mass of link l is m_l = D_l[0] V_l[0, :] z_l, exact when the mass direction lies in the
acting directions (:attr:`PayloadBasis.identifiable`); otherwise the data cannot give it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..dynamics.parameterization import ZERO_COLUMN_RTOL, Parameterization, random_states
from ..dynamics.regressor import Regressor
from ..model.inertia import transform_parameters
from ..model.robot import RobotModel

__all__ = ["OBSERVABLE_RTOL", "PayloadBasis", "PayloadModel"]

OBSERVABLE_RTOL = 1e-8
"""Singular values of the (column-normalised) torque response of a payload's parameters below
this fraction of the largest count as not acting: rounding leaves ~1e-15, a genuine direction
of a payload at least a lever of 1e-3 of the arm (~1e-3), so the cut sits between."""
IDENTIFIABLE_TOL = 1e-6
"""The mass is structurally identifiable when its unit direction has less than this outside
the acting directions (0 when it acts; 1 when it does not)."""
N_STATES = 40
"""Random states of the torque-response stack."""


@dataclass(frozen=True, eq=False)
class PayloadBasis:
    """The acting directions of one payload link's parameters.

    Attributes:
        link: The link's name.
        body: Pinocchio id of the joint whose body carries it.
        V: Acting directions in the scaled parameters, shape (10, r).
        D: Column scales of the 10 parameters (φ = D w).
        nominal: The URDF's 10 parameters of the link (its own frame).
        mass_row: m = mass_row · z, shape (r,).
        identifiable: Whether the mass acts on the torques (see the module doc).
    """

    link: str
    body: int
    V: np.ndarray
    D: np.ndarray
    nominal: np.ndarray
    mass_row: np.ndarray
    identifiable: bool

    @property
    def r(self) -> int:
        return int(self.V.shape[1])

    def coordinates(self, phi: np.ndarray) -> np.ndarray:
        """z of 10 parameters φ (their acting part)."""
        return self.V.T @ (np.asarray(phi, dtype=float) / self.D)

    def parameters(self, z: np.ndarray) -> np.ndarray:
        """φ of coordinates z, the URDF's values in the directions that do not act."""
        w0 = self.nominal / self.D
        w = self.V @ np.asarray(z, dtype=float) + (w0 - self.V @ (self.V.T @ w0))
        return self.D * w


class PayloadModel:
    """θ = A z + c in the payload links' acting coordinates and the friction (module doc).

    Args:
        regressor: The robot's regressor (its parameterization's columns).
        links: Payload links (default: the robot's).

    Attributes:
        bases: One :class:`PayloadBasis` per link.
        A: Shape (p, Σ r_l + 2N). c: Shape (p,).
        n_unknowns: Σ r_l + 2N.
    """

    def __init__(self, regressor: Regressor, links: Sequence[str] | None = None) -> None:
        robot, param = regressor.robot, regressor.param
        names = robot.payload_links if links is None else tuple(links)
        self.robot, self.param, self.links = robot, param, tuple(names)
        self.bases = tuple(_basis(regressor, robot, param, name) for name in names)
        N, r = robot.nv, param.n_rigid
        cols = [b.r for b in self.bases]
        self.n_payload = int(sum(cols))
        self.n_unknowns = self.n_payload + 2 * N
        self.A = np.zeros((param.n, self.n_unknowns))
        at = 0
        for b in self.bases:
            self.A[:r, at : at + b.r] = _rigid_response(robot, param, b.link) @ (b.D[:, None] * b.V)
            at += b.r
        self.A[r:, self.n_payload :] = np.eye(2 * N)
        empty = robot.with_payload_masses({n: 0.0 for n in names}) if names else robot
        self.c = np.concatenate([param.K @ empty.pi, np.zeros(2 * N)])
        self.offsets = np.cumsum([0, *cols])

    def theta(self, z: np.ndarray) -> np.ndarray:
        """θ = A z + c."""
        return self.A @ z + self.c

    def payload_slice(self, k: int) -> slice:
        """The columns of link k's coordinates in z."""
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]))

    def mass_rows(self) -> np.ndarray:
        """J with masses = J z, shape (P, n_unknowns)."""
        J = np.zeros((len(self.bases), self.n_unknowns))
        for k, b in enumerate(self.bases):
            J[k, self.payload_slice(k)] = b.mass_row
        return J

    def coordinates_of(self, robot: RobotModel) -> np.ndarray:
        """z of a robot of this structure (its payloads' and friction's own values)."""
        z = np.zeros(self.n_unknowns)
        for k, b in enumerate(self.bases):
            z[self.payload_slice(k)] = b.coordinates(robot.payload(b.link).nominal)
        N = robot.nv
        z[self.n_payload : self.n_payload + N] = robot.model.damping
        z[self.n_payload + N :] = robot.model.friction
        return z


def _rigid_response(robot: RobotModel, param: Parameterization, link: str) -> np.ndarray:
    """∂θ_r/∂φ_l: the rigid columns' response to the link's 10 parameters, (r, 10)."""
    p = robot.payload(link)
    X = np.stack([transform_parameters(p.placement, e) for e in np.eye(10)], axis=1)
    s = 10 * (p.body - 1)
    return param.K[:, s : s + 10] @ X


def _basis(
    regressor: Regressor, robot: RobotModel, param: Parameterization, link: str
) -> PayloadBasis:
    """The acting directions of a link's parameters (module doc)."""
    R = _rigid_response(robot, param, link)
    q, dq, ddq = random_states(robot, N_STATES, np.random.default_rng(7))
    W = np.concatenate(
        [regressor.Y1(q[k], dq[k], ddq[k])[:, : param.n_rigid] @ R for k in range(N_STATES)]
    )
    norms = np.linalg.norm(W, axis=0)
    acts = norms > ZERO_COLUMN_RTOL * norms.max(initial=0.0)  # else rounding: left unscaled
    D = np.where(acts, 1.0 / np.where(acts, norms, 1.0), 1.0)
    _, s, Vt = np.linalg.svd(W * D, full_matrices=True)
    rank = int(np.count_nonzero(s > OBSERVABLE_RTOL * s[0])) if s.size and s[0] > 0 else 0
    V = Vt[:rank].T
    outside = np.eye(10)[0] - V @ V[0]
    return PayloadBasis(
        link=link,
        body=robot.payload(link).body,
        V=V,
        D=D,
        nominal=robot.payload(link).nominal.copy(),
        mass_row=D[0] * V[0],
        identifiable=bool(np.linalg.norm(outside) < IDENTIFIABLE_TOL),
    )
