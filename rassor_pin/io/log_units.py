"""Units and scale of a log's numbers: what looks like the wrong unit, and what cannot be.

* :func:`check_effort_magnitude`: torques beyond :data:`MAX_TORQUE_NM` (forces beyond
  :data:`MAX_FORCE_N`) are refused: no excavator joint produces them (a scale or unit error);
* :func:`unit_warnings`: angles beyond 1.5 turns or rates beyond :data:`RATE_LIMIT_RAD_S`
  (degrees?), displacements beyond :data:`POSITION_LIMIT_M` or rates beyond
  :data:`RATE_LIMIT_M_S` (millimetres?) are warned about, with the factor;
* :func:`check_rates`: logged rates that are not the derivative of the logged coordinates
  (a unit factor such as 57.3, a flipped sign, a wrong column) are warned about;
(The torques against a robot's effort limits and gravity torque are checked by
:func:`rassor_pin.estimation.plausibility.check_torque_scale`, which needs the model.)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..exceptions import LogError
from .log_format import DEG, LogColumns, ReadReport

ANGLE_LIMIT_RAD = 1.5 * 2 * math.pi
"""|q| beyond which a log's angles are suspected to be in degrees [rad] (1.5 turns; not
tested for continuous joints, whose angle is unbounded)."""
RATE_LIMIT_RAD_S = 100.0
"""|q̇| beyond which a log's rates are suspected to be in degrees (or counts) per second."""
POSITION_LIMIT_M = 20.0
"""|q| of a prismatic joint beyond which it is suspected to be in millimetres [m] (a long
excavator's telescopic boom extends a few metres)."""
RATE_LIMIT_M_S = 10.0
"""|q̇| of a prismatic joint beyond which it is suspected to be in mm/s [m/s]."""
RATE_RATIO_TOL = 0.2
"""Logged rates whose least-squares ratio to the derivative of q differs from 1 by more than
this are warned about."""
RATE_MIN_RMS = 1e-3
"""Joints whose derivative of q has a smaller rms [rad/s or m/s] are not compared (too little
motion)."""
MAX_TORQUE_NM = 1e7
"""Largest plausible |τ| [N·m] of any excavator joint (a 100 t excavator's boom is ~1e6)."""
MAX_FORCE_N = 1e8
"""Largest plausible |f| [N] of any prismatic excavator joint (the boom cylinders of a 100 t
excavator push ~2e6 N)."""
_MAX_EFFORT = {"rad": MAX_TORQUE_NM, "m": MAX_FORCE_N}
_RATE_SUSPECT = {  # joint unit: rate limit, the likely unit, its factor to SI (text, value)
    "rad": (RATE_LIMIT_RAD_S, "degrees/s", "π/180", DEG),
    "m": (RATE_LIMIT_M_S, "mm/s", "0.001", 1e-3),
}


def check_effort_magnitude(t: np.ndarray, tau: np.ndarray, cols: LogColumns, path: Path) -> None:
    """Refuse torques (forces) no excavator joint produces: a unit or scale error."""
    for j in range(cols.n_joints):
        k = int(np.argmax(np.abs(tau[:, j])))
        peak = float(np.abs(tau[k, j]))
        unit, limit = cols.effort_unit(j), _MAX_EFFORT[cols.joint_units[j]]
        if peak > limit:
            what = "torques" if unit == "N·m" else "forces"
            msg = (
                f"column {cols.tau[j]!r} reaches |τ{j + 1}| = {peak:.4g} {unit} (at t = "
                f"{float(t[k]):g} s), more than any excavator joint produces ({limit:g} "
                f"{unit}); the {what} must be in {unit}: is the column scaled (m{unit}: divide "
                "by 1000) or corrupt?"
            )
            raise LogError(msg, path, column=cols.tau[j], value=peak)


def unit_warnings(
    q: np.ndarray, dq: np.ndarray, rates_from_log: bool, cols: LogColumns, rep: ReadReport
) -> None:
    """Coordinates or rates beyond their limits: degrees, or millimetres?"""
    for j in range(cols.n_joints):
        qmax = float(np.max(np.abs(q[:, j])))
        rmax = float(np.max(np.abs(dq[:, j])))
        src = f"column {cols.dq[j]!r}" if rates_from_log else f"the derivative of q{j + 1}"
        linear, ru = cols.joint_units[j] == "m", cols.rate_unit(j)
        limit, what, text, factor = _RATE_SUSPECT[cols.joint_units[j]]
        if linear and qmax > POSITION_LIMIT_M:
            rep.warns.append(
                f"column {cols.q[j]!r} reaches |q{j + 1}| = {qmax:.4g} m, more than "
                f"{POSITION_LIMIT_M:g} m: is it in millimetres? × 0.001 gives "
                f"{qmax / 1000:.4g} m"
            )
        elif not linear and qmax > ANGLE_LIMIT_RAD and cols.joint_types[j] != "continuous":
            rep.warns.append(
                f"column {cols.q[j]!r} reaches |q{j + 1}| = {qmax:.4g}, more than 1.5 turns "
                f"({ANGLE_LIMIT_RAD:.4g} rad): is it in degrees? Multiply by π/180 = 0.0174533 "
                f"(→ {qmax * DEG:.4g} rad), or read with angles='deg' (--angles deg)"
            )
        if rmax > limit:
            rep.warns.append(
                f"{src} reaches {rmax:.4g} {ru} (> {limit:g} {ru}): {what}? × {text} gives "
                f"{rmax * factor:.4g} {ru}; or a time column in ms (× 1000)?"
            )


_KNOWN_FACTORS = {
    "rad": (
        ("degrees/s (× π/180)", 1 / DEG),
        ("rpm (× 2π/60)", 60 / (2 * math.pi)),
        ("a flipped sign (× −1)", -1.0),
    ),
    "m": (("mm/s (× 0.001)", 1000.0), ("a flipped sign (× −1)", -1.0)),
}
"""Unit mistakes of a logged rate, by the joint's unit: (name, factor to the true rate)."""


def check_rates(a: np.ndarray, b: np.ndarray, cols: LogColumns, warns: list[str]) -> None:
    """Warn when the logged rates ``a`` are not the derivative ``b`` of the logged
    coordinates (both (n, N), at the samples where the derivative is reliable)."""
    if a.shape[0] < 10:
        return
    for j in range(cols.n_joints):
        x, y = b[:, j], a[:, j]
        sx = float(np.sqrt(np.mean(x * x)))
        if sx < RATE_MIN_RMS:  # too little motion to compare
            continue
        ratio = float((x @ y) / (x @ x))
        sy = float(np.sqrt(np.mean(y * y)))
        corr = float(np.mean((x - x.mean()) * (y - y.mean())) / (x.std() * y.std() + 1e-300))
        name, of = cols.dq[j], cols.q[j]
        if corr < 0.5 and ratio > -0.5:
            warns.append(
                f"column {name!r} does not follow the derivative of {of} (correlation "
                f"{corr:.2f}, rms {sy:.3g} vs {sx:.3g} {cols.rate_unit(j)}): a wrong column? "
                "Read with velocity='savgol' (--velocity savgol) to estimate q̇ from q"
            )
        elif abs(ratio - 1.0) > RATE_RATIO_TOL:
            likely = next(
                (
                    f"; {what}?"
                    for what, k in _KNOWN_FACTORS[cols.joint_units[j]]
                    if abs(ratio / k - 1.0) < RATE_RATIO_TOL
                ),
                ".",
            )
            warns.append(
                f"column {name!r} is {ratio:.4g} × the derivative of {of}{likely} Fix its unit, "
                "or read with velocity='savgol' (--velocity savgol)"
            )
