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
* offsets: :data:`OFFSET_STD_NM`; drifts: :data:`DRIFT_STD_NM_PER_S`.

Its weight in the information form is the precision 1/std² in the units of the data's
information, n σ_T² / std² (:meth:`rassor_pin.estimation.tracker_state.Information.solve`),
so a parameter the data determine better than the prior soon ignores it, and one they cannot
separate stays at the prior within its std.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.robot import RobotModel

__all__ = [
    "DRIFT_STD_NM_PER_S",
    "FRICTION_MIN_STD",
    "FRICTION_REL_STD",
    "OFFSET_STD_NM",
    "SharedPrior",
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


@dataclass(frozen=True, eq=False)
class SharedPrior:
    """Mean and precision (1/std²) of the shared parameters [f_v, f_s, β] in that order."""

    mean: np.ndarray
    precision: np.ndarray


def urdf_prior(robot: RobotModel, offsets: bool, drift: bool) -> SharedPrior:
    """The prior of the module doc for the tracker's shared parameters."""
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
    return SharedPrior(np.concatenate(mean), 1.0 / (s * s))
