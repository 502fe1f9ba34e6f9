"""Shared pieces of the figures: new figures, axes, units, joint labels, steady limits, λ_min.

Figures are :class:`matplotlib.figure.Figure` objects made without pyplot (no screen needed);
matplotlib loads with the first figure. A panel is scaled to the steady part of its signal
(:func:`steady_limits`); what lies beyond is marked at the edge (:func:`annotate_clipped`).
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

__all__ = ["LAMBDA_ZERO_REL", "STEADY_FROM", "annotate_clipped", "bottom_time_axes", "finish",
           "grid_shape", "joint_label", "lambda_panel", "new_figure", "stack_unit", "steady_limits",
           "time_axis", "torque_unit"]  # fmt: skip

TORQUE_UNITS = {"rad": "N·m", "m": "N"}
"""Unit of a joint's torque (force) by the unit of its coordinate."""
STEADY_FROM = 0.05
"""Fraction of a run after which its signals count as steady for a panel's y-limits."""
STEADY_PERCENTILES = (0.2, 99.8)
"""Percentiles of the steady samples that set the y-limits (one outlier does not flatten all)."""
CLIP_FACTOR = 3.0
"""Clip to the steady limits only when the whole signal spans more than this many times them
(a moderate overshoot stays in view)."""
LABEL_BOX = {"facecolor": "white", "alpha": 0.75, "lw": 0, "pad": 1.0}
"""Background of a label drawn over data (it stays readable over the lines)."""
LAMBDA_ZERO_REL = 1e-15
"""λ_min at or below this fraction of the panel's scale (the threshold, else the largest λ_min)
is drawn as zero: the round-off of an empty or rank-deficient Σ (measured ≤ 2e-16; the first
real values are ~1e-11)."""


def new_figure(
    nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (7.0, 4.0), **kw: Any
) -> tuple[Figure, np.ndarray]:
    """A constrained-layout figure and its axes as a 2-D array (nrows, ncols)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False, **kw)


def grid_shape(n: int, max_cols: int = 4) -> tuple[int, int]:
    """(rows, cols) of nearly square small multiples for n panels, at most ``max_cols`` wide."""
    cols = max(1, min(max_cols, math.ceil(math.sqrt(n))))
    return math.ceil(n / cols), cols


def time_axis(a: Axes, t: np.ndarray, label: str = "time [s]") -> None:
    """x from the first to the last sample, no margin, with a label."""
    t = np.asarray(t, dtype=float)
    lo = float(t[0]) if t.size else 0.0
    a.set_xlim(lo, float(t[-1]) if t.size and t[-1] > lo else lo + 1.0)
    a.set_xlabel(label)


def finish(a: Axes, ylabel: str | None = None, legend: Any = "upper right") -> None:
    """A panel's y label, grid and legend (``legend``: its location; ``"outside"``: right of
    the panel; ``None``: none)."""
    if ylabel is not None:
        a.set_ylabel(ylabel)
    a.grid(alpha=0.3)
    if legend == "outside":
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    elif legend is not None:
        a.legend(loc=legend, fontsize=8)


def bottom_time_axes(ax: np.ndarray, used: int, t: np.ndarray) -> None:
    """Hide the panels past ``used`` and put the time axis under each column's last panel."""
    rows, cols = ax.shape
    for a in ax.flat[used:]:
        a.set_visible(False)
    for c in range(min(cols, used)):
        time_axis(ax[max(r for r in range(rows) if r * cols + c < used), c], t)


def torque_unit(joint_unit: str) -> str:
    """``"N·m"`` for a revolute joint (coordinate in rad), ``"N"`` for a prismatic one."""
    return TORQUE_UNITS.get(joint_unit, "N·m")


def joint_label(robot: RobotModel, j: int, symbol: str = "q", bars: bool = False) -> str:
    """``"$q_{1}$ (arm_joint)"``: the symbol with the joint's number (``bars``: ``$|e_{1}|$``)
    and, past the paper's arm, the joint's name."""
    sym = f"{symbol}_{{{j + 1}}}"
    sym = f"$|{sym}|$" if bars else f"${sym}$"
    return sym if robot.paper is not None else f"{sym} ({robot.joint_names[j]})"


def stack_unit(theta_units: Sequence[str], joint_units: Sequence[str]) -> str:
    """The unit of λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ}: entry (i, j) is in (𝒯's unit)² / ([θᵢ][θⱼ]) with
    𝒯 = ∫τ dt in N·m·s (N·s for prismatic joints); one unit when all θ entries share one, else
    the formula (the eigenvalue mixes SI units)."""
    torque = {torque_unit(u) for u in joint_units}
    impulse = f"{torque.pop()}·s" if len(torque) == 1 else "N·m·s or N·s"
    units = {unit_text(u) for u in theta_units}
    if len(units) == 1:
        return f"({impulse} / {units.pop()})²"
    return f"({impulse})² / ([θᵢ][θⱼ]), SI"


def steady_limits(
    t: np.ndarray, y: np.ndarray, t_from: float | None = None
) -> tuple[tuple[float, float] | None, tuple[float, float]]:
    """(y-limits that show the steady part of a signal, or ``None`` when no clipping is
    needed; the whole signal's range). Steady: t >= ``t_from`` (default :data:`STEADY_FROM`
    of the run); its :data:`STEADY_PERCENTILES` padded by 10 % set the limits."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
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
    return (None if full[1] - full[0] <= CLIP_FACTOR * (hi - lo) else (lo, hi)), full


def annotate_clipped(
    a: Axes, t: np.ndarray, y: np.ndarray, limits: tuple[float, float], unit: str, color: str
) -> None:
    """A triangle at the edge where a signal leaves the panel, at the time of its extreme
    beyond each limit, labelled with that extreme's value and time."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    lo, hi = limits
    for beyond, edge, marker, dy in ((y > hi, hi, "^", -4), (y < lo, lo, "v", 4)):
        if not beyond.any():
            continue
        k = int(np.nanargmax(np.where(beyond, np.abs(y), -np.inf)))
        a.plot([t[k]], [edge], marker=marker, color=color, ms=7, clip_on=False, zorder=5)
        text = f"off scale: {y[k]:.3g}{' ' + unit if unit else ''} at t = {t[k]:.2f} s"
        a.annotate(text, (t[k], edge), textcoords="offset points", xytext=(10, dy), fontsize=8,
                   va="top" if dy < 0 else "bottom", color=color, bbox=LABEL_BOX)  # fmt: skip


def lambda_panel(
    a: Axes,
    t: np.ndarray,
    lam: np.ndarray,
    *,
    threshold: float | None,
    excitation_time: float | None,
    p: int,
    unit: str,
) -> None:
    """λ_min(t) [``unit``] on a log axis: the rank-deficient start (fewer than p independent
    columns) shaded, and, for a policy that freezes (``threshold`` given), the freezing
    threshold and the time the stack froze (``excitation_time`` [s] or ``None``)."""
    t, lam = np.asarray(t, dtype=float), np.asarray(lam, dtype=float)
    finite = lam[np.isfinite(lam)]
    scale = threshold if threshold is not None else (float(finite.max()) if finite.size else 1.0)
    zero = ~(lam > LAMBDA_ZERO_REL * max(scale, 1e-300))
    if (~zero).any():
        a.semilogy(t, np.where(zero, np.nan, lam), color="C0", label=r"$\lambda_{min}$")
    if zero.any() and t.size:
        first = int(np.argmax(~zero)) if (~zero).any() else t.size - 1
        label = rf"$\lambda_{{min}} = 0$ (rank < {p})"
        a.axvspan(float(t[0]), float(t[first]), color="0.85", label=label)
    if threshold is not None:
        a.axhline(threshold, color="C3", ls="--", lw=1, label=f"freezing threshold {threshold:g}")
        if excitation_time is not None:
            label = f"stack frozen at {excitation_time:.2f} s"
            a.axvline(excitation_time, color="k", ls=":", lw=1, label=label)
    shown = lam[~zero & np.isfinite(lam)]
    if shown.size:
        lo, hi = float(shown.min()), float(shown.max())
        if threshold is not None:
            lo, hi = min(lo, threshold), max(hi, threshold)
        a.set_ylim(lo / 3, 3 * hi)
    finish(a, rf"$\lambda_{{min}}$ [{unit}]", "lower right")
