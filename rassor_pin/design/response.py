"""The payload fit's rows and the URDF's torque along a batch of samples, for the optimiser.

With the payload fit θ = A z + c (:class:`~rassor_pin.estimation.payload_model.PayloadModel`;
z: the payload links' acting coordinates and the friction) the stack's rows for z are U = Y1 A,
and in a parameterization's columns (:mod:`rassor_pin.dynamics.parameterization`)
Y1 = [Y_π(q, q̇, q̈) − Y_π(q, 0, 0)] B_in + Y_π(q, 0, 0) B_g + [diag q̇ | diag sgn q̇]: Pinocchio's
joint-torque regressor once per sample (twice for a gravity-split parameterization such as the
paper's θ), B_in A and B_g A once per batch — a few µs per sample, where
:meth:`~rassor_pin.dynamics.regressor.Regressor.Y1` costs tens (equal to it to rounding).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..dynamics.regressor import Regressor
from ..estimation.payload_model import PayloadModel
from ..exceptions import UrdfError
from ..model.robot import RobotModel
from ..params import coulomb_sign

__all__ = ["PayloadResponse", "urdf_torque"]


def urdf_torque(
    robot: RobotModel, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, data: pin.Data | None = None
) -> np.ndarray:
    """τ = RNEA(q, q̇, q̈) + F_v q̇ + F_s sgn q̇ of the URDF for every sample, (m, N)."""
    q, dq, ddq = (np.asarray(x, dtype=float).reshape(-1, robot.nv) for x in (q, dq, ddq))
    model = robot.model
    data = data or model.createData()
    states = zip(robot.configs(q), dq, ddq, strict=True)
    tau = np.array([pin.rnea(model, data, c, v, a) for c, v, a in states])
    return tau + np.asarray(model.damping) * dq + np.asarray(model.friction) * coulomb_sign(dq)


class PayloadResponse:
    """U = Y1 A and τ of a robot's payload fit, batched over samples (module doc), for the
    ``payload_links`` (default: the robot's; their URDF masses are the ``nominal_masses`` [kg]).
    ``regressor``: the robot's; ``model``: the fit θ = A z + c; ``mass_rows``: J, masses = J z.

    Raises:
        UrdfError: no payload link, or one whose mass never acts on the joint torques.
    """

    def __init__(self, robot: RobotModel, payload_links: Sequence[str] | None = None) -> None:
        links = tuple(robot.payload_links if payload_links is None else payload_links)
        if not links:
            msg = f"{robot.name} has no payload link to identify: name one with --payload-link "
            raise UrdfError(f"{msg}(a fixed link carried by a moving joint)", robot.urdf_path)
        self.robot, self.links = robot, links
        self.regressor = Regressor(robot)
        self.model = PayloadModel(self.regressor, links)
        for basis in self.model.bases:
            if not basis.identifiable:
                msg = f"the mass of payload link {basis.link!r} never acts on the joint torques "
                msg += "(it is carried where gravity and motion cannot feel it): no trajectory "
                raise UrdfError(f"{msg}identifies it; choose another payload link", robot.urdf_path)
        param, A = self.regressor.param, self.model.A
        r, n = param.n_rigid, robot.nv
        self.mass_rows = self.model.mass_rows()
        self.nominal_masses = np.array([robot.payload(link).mass for link in links])
        self._P_in = param.B_inertial @ A[:r]
        P_g = param.B_gravity @ A[:r] - self._P_in
        self._P_g = P_g if np.any(P_g != 0.0) else None
        self._viscous, self._coulomb = A[r : r + n], A[r + n :]
        self._data = robot.model.createData()

    def rows(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """U(q_k, q̇_k, q̈_k) for every sample, inputs (m, N) → (m, N, n_z)."""
        n, model, data = self.robot.nv, self.robot.model, self._data
        f = pin.computeJointTorqueRegressor
        q, dq, ddq = (
            np.ascontiguousarray(np.reshape(x, (-1, n)), dtype=float) for x in (q, dq, ddq)
        )
        configs, z = self.robot.configs(q), np.zeros(n)
        states = zip(configs, dq, ddq, strict=True)
        U = np.array([f(model, data, c, v, a) for c, v, a in states]) @ self._P_in
        if self._P_g is not None:
            U += np.array([f(model, data, c, z, z) for c in configs]) @ self._P_g
        return U + (dq[:, :, None] * self._viscous + coulomb_sign(dq)[:, :, None] * self._coulomb)

    def torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """:func:`urdf_torque` of the robot, (m, N)."""
        return urdf_torque(self.robot, q, dq, ddq, self._data)
