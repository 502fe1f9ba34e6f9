"""The 10 standard inertial parameters of a rigid body, and their algebra: Pinocchio's
π = [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (``Inertia.toDynamicParameters``: the first
moment m·c and the rotational inertia about a frame's origin). Every map here is linear in π
(physical or not), so the estimators can use it on unknowns."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

PARAMETER_NAMES: tuple[str, ...] = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
"""Pinocchio's 10 standard parameters of a body, in its order."""


def parameters_from_inertia(inertia: pin.Inertia) -> np.ndarray:
    """The 10 parameters of a Pinocchio inertia (about its frame's origin), shape (10,)."""
    return np.array(inertia.toDynamicParameters(), dtype=float)


def inertia_from_parameters(params: np.ndarray) -> pin.Inertia:
    """Pinocchio's inertia of 10 parameters (a zero mass gives the zero inertia)."""
    p = np.asarray(params, dtype=float)
    return pin.Inertia.Zero() if p[0] == 0.0 else pin.Inertia.FromDynamicParameters(p)


def rotational_inertia(entries: Sequence[float] | np.ndarray) -> np.ndarray:
    """The symmetric 3×3 matrix of (Ixx, Ixy, Iyy, Ixz, Iyz, Izz) (π[4:], Pinocchio's order)."""
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = entries
    return np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])


def transform_parameters(placement: pin.SE3, params: np.ndarray) -> np.ndarray:
    """The 10 parameters of a body given in frame B, expressed in frame A (placement = ᴬM_B).

    Linear in the parameters: m' = m, h' = R h + m p and, with S(x) = |x|² 1 − x xᵀ,
    I' = R I Rᵀ + 2(p·Rh) 1 − (Rh pᵀ + p (Rh)ᵀ) + m S(p).
    """
    p = np.asarray(params, dtype=float)
    R, t = np.array(placement.rotation), np.array(placement.translation)
    m, Rh = p[0], R @ p[1:4]
    I2 = (
        R @ rotational_inertia(p[4:]) @ R.T
        + 2.0 * float(t @ Rh) * np.eye(3)
        - (np.outer(Rh, t) + np.outer(t, Rh))
        + m * (float(t @ t) * np.eye(3) - np.outer(t, t))
    )
    return np.array([m, *(Rh + m * t), I2[0, 0], I2[0, 1], I2[1, 1], I2[0, 2], I2[1, 2], I2[2, 2]])


def pseudo_inertia(params: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia [[Σ, h], [hᵀ, m]], Σ = ½ tr(I) 1 − I, of 10 parameters; it is
    positive semidefinite exactly for physically consistent bodies (Wensing et al. 2017)."""
    inertia = rotational_inertia(params[4:10])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = params[1:4]
    J[3, 3] = params[0]
    return J
