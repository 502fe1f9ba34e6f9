"""Shared pieces of the figures: new figures, time axes, units, joint labels, steady limits.

Every figure is a :class:`matplotlib.figure.Figure` made without pyplot (no screen needed);
matplotlib loads when the first figure is made, not when a figure module is imported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..params import unit_text

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..model.robot import RobotModel

__all__ = [
    "STEADY_FROM",
    "TORQUE_UNITS",
    "annotate_clipped",
    "grid_shape",
    "joint_label",
    "new_figure",
    "pretty_unit",
    "stack_unit",
    "steady_limits",
    "time_axis",
    "torque_unit",
]

TORQUE_UNITS = {"rad": "N·m", "m": "N"}
"""Unit of a joint's torque (force) by the unit of its coordinate."""
STEADY_FROM = 0.05
"""Fraction of a run after which its signals count as steady for the y-limits of a panel
(the start-up transient, e.g. the torque spike of a large e(0), is annotated, not scaled to)."""
STEADY_PERCENTILES = (0.2, 99.8)
"""Percentiles of the steady samples that set a panel's y-limits (a single outlier does not
flatten the rest)."""
CLIP_FACTOR = 3.0
"""A panel is clipped to its steady limits only when the whole signal spans more than this
many times the steady span (a moderate overshoot stays in view)."""


def new_figure(
    nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (7.0, 4.0), **kw: Any
) -> tuple[Figure, np.ndarray]:
    """A constrained-layout figure and its axes as a 2-D array (nrows, ncols)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def grid_shape(n: int, max_cols: int = 4) -> tuple[int, int]:
    """(rows, cols) of small multiples for n panels: at most ``max_cols`` columns, nearly
    square."""
    cols = max(1, min(max_cols, math.ceil(math.sqrt(n))))
    return math.ceil(n / cols), cols


def time_axis(a: Axes, t: np.ndarray, label: str = "time [s]") -> None:
    """x from the first to the last sample, no margin, with a label."""
    t = np.asarray(t, dtype=float)
    lo = float(t[0]) if t.size else 0.0
    hi = float(t[-1]) if t.size and t[-1] > lo else lo + 1.0
    a.set_xlim(lo, hi)
    a.set_xlabel(label)


def pretty_unit(unit: str) -> str:
    """An SI unit for people: ``"kg*m^2"`` → ``"kg·m²"``, ``"N*m*s/rad"`` → ``"N·m·s/rad"``."""
    return unit_text(unit)


def torque_unit(joint_unit: str) -> str:
    """``"N·m"`` for a revolute joint (coordinate in rad), ``"N"`` for a prismatic one."""
    return TORQUE_UNITS.get(joint_unit, "N·m")


def joint_label(robot: RobotModel, j: int, symbol: str = "q", bars: bool = False) -> str:
    """``"$q_{1}$ (arm_joint)"``: the symbol with the joint's number (between bars with
    ``bars``, ``"$|e_{1}|$"``) and, past the paper's two joints, the joint's name."""
    sym = f"{symbol}_{{{j + 1}}}"
    sym = f"$|{sym}|$" if bars else f"${sym}$"
    if robot.paper is not None:
        return sym
    return f"{sym} ({robot.joint_names[j]})"


def stack_unit(theta_units: Sequence[str], joint_units: Sequence[str]) -> str:
    """The unit of λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ}: entry (i, j) of the stack is in (𝒯's unit)² /
    ([θᵢ][θⱼ]) with 𝒯 = ∫τ dt in N·m·s (N·s for prismatic joints); one unit when every θ
    entry has the same unit, else the formula (the eigenvalue mixes SI units)."""
    torque = {torque_unit(u) for u in joint_units}
    impulse = f"{torque.pop()}·s" if len(torque) == 1 else "N·m·s or N·s"
    units = {pretty_unit(u) for u in theta_units}
    if len(units) == 1:
        return f"({impulse} / {units.pop()})²"
    return f"({impulse})² / ([θᵢ][θⱼ]), SI"


def steady_limits(
    t: np.ndarray,
    y: np.ndarray,
    t_from: float | None = None,
) -> tuple[tuple[float, float] | None, tuple[float, float]]:
    """Y-limits that show the steady part of a signal, and the whole signal's range.

    The steady part is t >= ``t_from`` (default :data:`STEADY_FROM` of the run); its
    :data:`STEADY_PERCENTILES` padded by 10 % set the limits. Returns ``(None, range)`` when
    the whole signal spans at most :data:`CLIP_FACTOR` times them (no clipping needed).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    if not ok.any():
        return None, (0.0, 0.0)
    full = (float(y[ok].min()), float(y[ok].max()))
    start = float(t[0]) + STEADY_FROM * float(t[-1] - t[0]) if t_from is None else t_from
    steady = y[ok & (t >= start)]
    if steady.size < 2:
        return None, full
    lo, hi = (float(v) for v in np.percentile(steady, STEADY_PERCENTILES))
    span = max(hi - lo, 1e-12 * max(abs(lo), abs(hi), 1.0))
    lo, hi = lo - 0.1 * span, hi + 0.1 * span
    if full[1] - full[0] <= CLIP_FACTOR * (hi - lo):
        return None, full
    return (lo, hi), full


def annotate_clipped(
    a: Axes, t: np.ndarray, y: np.ndarray, limits: tuple[float, float], unit: str, color: str
) -> None:
    """Mark where a signal leaves the panel: a triangle at the edge at the time of its
    extreme beyond each limit, labelled with that extreme's value and time."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    lo, hi = limits
    for beyond, edge, marker, va in ((y > hi, hi, "^", "top"), (y < lo, lo, "v", "bottom")):
        if not beyond.any():
            continue
        k = int(np.nanargmax(np.where(beyond, np.abs(y), -np.inf)))
        a.plot([t[k]], [edge], marker=marker, color=color, ms=7, clip_on=False, zorder=5)
        a.annotate(
            f"off scale: {y[k]:.3g}{' ' + unit if unit else ''} at t = {t[k]:.2f} s",
            (t[k], edge),
            textcoords="offset points",
            xytext=(10, -4 if va == "top" else 4),
            va=va,
            fontsize=8,
            color=color,
            bbox={"facecolor": "white", "alpha": 0.75, "lw": 0, "pad": 1.0},
        )
