"""What the URDF already says, as a prior on the tracker's shared parameters.

The tracker's unknowns are each payload segment's coordinates and the parameters every
segment shares: the joints' viscous and Coulomb friction f and the torque-sensor offsets and
drifts β (:mod:`rassor_pin.estimation.online`). The rigid bodies the URDF describes (the arm,
the empty drum) are not unknowns at all: θ = A z + c takes them as they are
(:mod:`rassor_pin.estimation.payload_model`). Without more, f and β are learnt from scratch,
and on a slow haul motion the first seconds cannot tell a torque offset from the payload's
gravity or a Coulomb term from either; so the URDF's ``<dynamics damping friction>`` is taken
as the prior mean of f and a calibrated torque sensor (no offset, no drift) as that of β, each
with a Gaussian standard deviation:

* friction: :data:`FRICTION_REL_STD` of the URDF's value, at least :data:`FRICTION_MIN_STD`
  (a URDF without ``<dynamics>`` says nothing);
* offsets: :data:`OFFSET_STD_NM`; drifts: :data:`DRIFT_STD_NM_PER_S`;
* each payload segment: its shape is the URDF's at its own mass (the payload link's inertia
  per kg, or a point at its origin), its first moments to :data:`MOMENT_STD_KG_M` and its
  inertias to :data:`INERTIA_STD_KG_M2` (its mass itself has no prior: only data identify it).

Its weight in the information form is the precision 1/std² in the units of the data's
information, n σ_T² / std² (:meth:`rassor_pin.estimation.tracker_state.Information.solve`),
so a parameter the data determine better than the prior soon ignores it, and one they cannot
separate stays at the prior within its std.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.robot import RobotModel
from .payload_model import PayloadBasis, PayloadModel

__all__ = [
    "DRIFT_STD_NM_PER_S",
    "FRICTION_MIN_STD",
    "FRICTION_REL_STD",
    "INERTIA_STD_KG_M2",
    "MOMENT_STD_KG_M",
    "OFFSET_STD_NM",
    "SharedPrior",
    "per_kg",
    "urdf_prior",
]

FRICTION_REL_STD = 0.5
"""Friction is known to ±50 % (1σ) from a URDF (catalogue values; it changes with temperature,
wear and dust)."""
FRICTION_MIN_STD = 0.5
"""Smallest std of a friction coefficient [N·m·s/rad or N·m] (a URDF's 0 means unknown)."""
OFFSET_STD_NM = 0.05
"""Torque-sensor offset std [N·m or N]: 5 times the standard torque noise, 0.2 % of the arm's
gravity torque."""
DRIFT_STD_NM_PER_S = 5e-4
"""Torque-sensor drift std [N·m/s or N/s]: 0.05 N·m over 100 s."""
MOMENT_STD_KG_M = 0.05
"""Std of a payload's first moments off the URDF's shape [kg·m]: its centre of mass within
~2 cm of the URDF's for a 2–3 kg fill (regolith settles against the drum's wall)."""
INERTIA_STD_KG_M2 = 0.02
"""Std of its inertias off the URDF's shape [kg·m²]: half of m R² for a 3 kg fill in a drum of
radius ~0.15 m."""


@dataclass(frozen=True, eq=False)
class SharedPrior:
    """Mean and precision (1/std²) of the shared parameters [f_v, f_s, β] in that order, and
    per payload link the precision (r, r) of a segment's coordinates off the URDF's shape
    (mean 0: a quadratic form in z with the mass direction free)."""

    mean: np.ndarray
    precision: np.ndarray
    payload: tuple[np.ndarray, ...]


def per_kg(basis: PayloadBasis) -> np.ndarray:
    """A payload link's 10 parameters per kg, its URDF shape kept (a massless link: a point
    at its frame's origin)."""
    return basis.nominal / basis.nominal[0] if basis.nominal[0] > 0 else np.eye(10)[0]


def _shape_precision(basis: PayloadBasis) -> np.ndarray:
    """zᵀ Λ z = Σ_i (φ_i(z) − m(z) φ_i per kg)² / std_i² over the acting part of φ."""
    u = basis.coordinates(per_kg(basis))
    L = (basis.D[:, None] * basis.V) @ (np.eye(basis.r) - np.outer(u, basis.mass_row))
    std = np.array([np.inf, *[MOMENT_STD_KG_M] * 3, *[INERTIA_STD_KG_M2] * 6])
    return L.T @ (L / std[:, None] ** 2)


def urdf_prior(model: PayloadModel, offsets: bool, drift: bool) -> SharedPrior:
    """The prior of the module doc for the tracker's unknowns."""
    robot: RobotModel = model.robot
    f = np.concatenate([robot.model.damping, robot.model.friction]).astype(float)
    f_std = np.maximum(FRICTION_REL_STD * np.abs(f), FRICTION_MIN_STD)
    N = robot.nv
    mean = [f, np.zeros(N * (int(offsets) + int(drift)))]
    std = [f_std]
    if offsets:
        std.append(np.full(N, OFFSET_STD_NM))
    if drift:
        std.append(np.full(N, DRIFT_STD_NM_PER_S))
    s = np.concatenate(std)
    shapes = tuple(_shape_precision(b) for b in model.bases)
    return SharedPrior(np.concatenate(mean), 1.0 / (s * s), shapes)
