"""The 10 standard inertial parameters of a rigid body, and their algebra.

Pinocchio's order (``Inertia.toDynamicParameters``), about a frame's origin:

    π = [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]

(first moment m·c, rotational inertia about the frame's origin). Every map here is linear in
π (physical or not), so the estimators can use it on unknowns.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = [
    "PARAMETER_NAMES",
    "inertia_from_parameters",
    "parameters_from_inertia",
    "parameters_of_pseudo",
    "pseudo_inertia",
    "transform_parameters",
]

PARAMETER_NAMES: tuple[str, ...] = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
"""Pinocchio's 10 standard parameters of a body, in its order."""


def parameters_from_inertia(inertia: pin.Inertia) -> np.ndarray:
    """The 10 parameters of a Pinocchio inertia (about its frame's origin), shape (10,)."""
    return np.array(inertia.toDynamicParameters(), dtype=float)


def inertia_from_parameters(params: np.ndarray) -> pin.Inertia:
    """Pinocchio's inertia of 10 parameters (a zero mass gives the zero inertia)."""
    p = np.asarray(params, dtype=float)
    if p[0] == 0.0:
        return pin.Inertia.Zero()
    return pin.Inertia.FromDynamicParameters(p)


def transform_parameters(placement: pin.SE3, params: np.ndarray) -> np.ndarray:
    """The 10 parameters of a body given in frame B, expressed in frame A (placement = ᴬM_B).

    Linear in the parameters: m' = m, h' = R h + m p and, with S(x) = |x|² 1 − x xᵀ,
    I' = R I Rᵀ + 2(p·Rh) 1 − (Rh pᵀ + p (Rh)ᵀ) + m S(p).
    """
    p = np.asarray(params, dtype=float)
    R = np.array(placement.rotation)
    t = np.array(placement.translation)
    m, h = p[0], p[1:4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = p[4:]
    inertia = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    Rh = R @ h
    I2 = (
        R @ inertia @ R.T
        + 2.0 * float(t @ Rh) * np.eye(3)
        - (np.outer(Rh, t) + np.outer(t, Rh))
        + m * (float(t @ t) * np.eye(3) - np.outer(t, t))
    )
    out = np.empty(10)
    out[0] = m
    out[1:4] = Rh + m * t
    out[4:] = (I2[0, 0], I2[0, 1], I2[1, 1], I2[0, 2], I2[1, 2], I2[2, 2])
    return out


def pseudo_inertia(params: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia [[Σ, h], [hᵀ, m]], Σ = ½ tr(I) 1 − I, of 10 parameters; it is
    positive semidefinite exactly for physically consistent bodies (Wensing et al. 2017)."""
    m, h = params[0], params[1:4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = params[4:10]
    inertia = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def parameters_of_pseudo(J: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pseudo_inertia`: I = tr(Σ) 1 − Σ."""
    Sig = J[:3, :3]
    inertia = np.trace(Sig) * np.eye(3) - Sig
    return np.array(
        [
            J[3, 3],
            J[0, 3],
            J[1, 3],
            J[2, 3],
            inertia[0, 0],
            inertia[0, 1],
            inertia[1, 1],
            inertia[0, 2],
            inertia[1, 2],
            inertia[2, 2],
        ]
    )
