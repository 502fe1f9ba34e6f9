"""The paper's parameter vector θ (Property 1) and its physical meaning.

θ = [p1, p2, p3, G1, G2, f_v1, f_v2, f_s1, f_s2] in that order everywhere, with (paper §II)

* p1 = (m1 + m2) a1² + m2 a2²  [kg·m²]
* p2 = m2 a2²                  [kg·m²]
* p3 = m2 a1 a2                [kg·m²]
* G1 = (m1 + m2) g a1          [N·m]
* G2 = m2 g a2                 [N·m]
* f_v1, f_v2 viscous friction  [N·m·s/rad]
* f_s1, f_s2 Coulomb friction  [N·m]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .exceptions import NonPhysicalParameterError

THETA_NAMES: tuple[str, ...] = ("p1", "p2", "p3", "G1", "G2", "fv1", "fv2", "fs1", "fs2")
"""Names of θ's entries, in order."""

THETA_UNITS: tuple[str, ...] = (
    "kg*m^2",
    "kg*m^2",
    "kg*m^2",
    "N*m",
    "N*m",
    "N*m*s/rad",
    "N*m*s/rad",
    "N*m",
    "N*m",
)
"""SI units of θ's entries, in order (ASCII; :func:`unit_text` spells them for people)."""


def unit_text(unit: str) -> str:
    """A unit of :data:`THETA_UNITS` (ASCII) for people: ``"kg*m^2"`` → ``"kg·m²"``."""
    return unit.replace("*", "·").replace("^2", "²").replace("^3", "³")


def column_unit(unit: str) -> str:
    """A unit of :data:`THETA_UNITS` spelled for a CSV column name: ``"kg*m^2"`` →
    ``"kg_m2"``, ``"N*m*s/rad"`` → ``"Nm_s_rad"``."""
    return unit.replace("N*m", "Nm").replace("^", "").replace("*", "_").replace("/", "_")


JOINT_UNITS = {"revolute": "rad", "continuous": "rad", "prismatic": "m"}
"""Unit of a joint's coordinate, by joint type (a URDF's ``revolute``/``continuous`` joints
turn, its ``prismatic`` joints slide)."""
RATE_UNITS = {"rad": "rad/s", "m": "m/s"}
"""Unit of a joint's rate, by the unit of its coordinate."""
EFFORT_UNITS = {"rad": "N·m", "m": "N"}
"""Unit of a joint's effort (torque or force), by the unit of its coordinate."""
EFFORT_COLUMN_SUFFIX = {"rad": "Nm", "m": "N"}
"""Suffix of a joint's effort column in logs and results (``tau1_Nm``, ``tau3_N``)."""


def effort_column(j: int, unit: str) -> str:
    """The effort column of joint index j (0-based) with coordinate unit ``unit``:
    ``tau{j+1}_Nm`` or ``tau{j+1}_N``."""
    return f"tau{j + 1}_{EFFORT_COLUMN_SUFFIX[unit]}"


N_THETA = len(THETA_NAMES)
"""Entries of θ."""

N_JOINTS = 2
"""Joints of the paper's arm: q1 (arm), q2 (drum relative to the arm)."""

I_P1, I_P2, I_P3, I_G1, I_G2 = range(5)
"""Indices of p1, p2, p3, G1, G2 in θ."""

P = slice(0, 3)
"""θ[P] = (p1, p2, p3), the inertia parameters [kg·m²]."""
G = slice(3, 5)
"""θ[G] = (G1, G2), the gravity parameters [N·m]."""
FV = slice(5, 7)
"""θ[FV] = (f_v1, f_v2), viscous friction per joint [N·m·s/rad]."""
FS = slice(7, 9)
"""θ[FS] = (f_s1, f_s2), Coulomb friction per joint [N·m]."""

COULOMB_COLUMNS: tuple[int, ...] = tuple(range(FS.start, FS.stop))
"""θ column of joint i's Coulomb term f_si sgn(q̇_i) (joint order)."""

PAPER_Q0 = (math.sqrt(2) * math.pi / 2, -(1 + math.sqrt(2)) * math.pi / 2)
"""The paper's initial angles q(0) [rad] (§V)."""


@dataclass(frozen=True)
class KnownConstants:
    """What the paper treats as known, read from the URDF (§II).

    Attributes:
        m1: Mass of the lifting arm's body (with every link fixed to it) [kg].
        a1: Arm length: distance between the two joint axes [m].
        m_ex: Mass of the empty bucket drum (the drum body without the regolith link) [kg].
        g: Magnitude of gravity [m/s²].
        m1_lc1: The arm's first moment along the arm's line, m1·l_c1 [kg·m]; equals m1·a1
            for the paper's point-mass arm.
        I1: The arm's moment of inertia about joint 1's axis [kg·m²].
        drum_first_moment: The empty drum's first moment along the q2 = 0 line [kg·m].
        drum_inertia: The empty drum's moment of inertia about the drum axis [kg·m²].
    """

    m1: float
    a1: float
    m_ex: float
    g: float
    m1_lc1: float
    I1: float
    drum_first_moment: float
    drum_inertia: float


def theta_to_dict(theta: Sequence[float] | np.ndarray) -> dict[str, float]:
    """θ as a plain dict keyed by :data:`THETA_NAMES` (for JSON)."""
    values = np.asarray(theta, dtype=float).reshape(-1)
    if values.size != N_THETA:
        raise ValueError(f"θ has {N_THETA} entries {THETA_NAMES}, got {values.size}")
    return {name: float(v) for name, v in zip(THETA_NAMES, values, strict=True)}


def theta_from_physical(
    m1: float,
    m2: float,
    a1: float,
    a2: float,
    g: float,
    fv: Sequence[float] = (0.0, 0.0),
    fs: Sequence[float] = (0.0, 0.0),
) -> np.ndarray:
    """θ of the paper's point-mass model from physical constants (definitions after eqs 2 and 4).

    Args:
        m1: Lifting-arm mass, a point mass at the arm's tip [kg].
        m2: Drum + regolith mass, a point mass at a2 from the drum axis [kg].
        a1: Arm length, pivot to drum axis [m].
        a2: Drum axis to the combined centre of mass [m].
        g: Magnitude of gravity [m/s²].
        fv: Viscous friction coefficients (f_v1, f_v2) [N·m·s/rad].
        fs: Coulomb friction levels (f_s1, f_s2) [N·m].

    Returns:
        θ, shape (9,).
    """
    for name, value in (("m1", m1), ("m2", m2), ("a1", a1), ("g", g)):
        if not np.isfinite(value) or value < 0:
            raise NonPhysicalParameterError(
                f"{name} = {value!r} must be a finite, non-negative number", name, value
            )
    return np.array(
        [
            (m1 + m2) * a1**2 + m2 * a2**2,
            m2 * a2**2,
            m2 * a1 * a2,
            (m1 + m2) * g * a1,
            m2 * g * a2,
            fv[0],
            fv[1],
            fs[0],
            fs[1],
        ],
        dtype=float,
    )


def coulomb_sign(dq: np.ndarray) -> np.ndarray:
    """The sign function of the Coulomb friction F_s(q̇) = f_s sgn(q̇) (eq. 6).

    One function for the plant, the regressors and the hand-written model, so that they agree
    to the last bit. At q̇ = 0 exactly it is 0: there is no stiction model, a joint at rest
    feels no Coulomb torque (the paper's sgn with sgn(0) = 0).
    """
    return np.sign(dq)


def format_with_std(value: float, std: float, unit: str) -> str:
    """``value ± std unit`` in one unit, σ to two significant digits and the value to the
    same decimal place (e.g. ``3.0000120 ± 0.0000052 kg``); the value alone when σ is not
    finite or zero."""
    if not (math.isfinite(std) and std > 0):
        return f"{value:.6g} {unit}"
    decimals = max(0, 1 - math.floor(math.log10(std)))
    return f"{value:.{decimals}f} ± {std:.{decimals}f} {unit}"
