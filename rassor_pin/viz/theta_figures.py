"""Figs 4 and 5: the parameter estimates θ̂(t) against the true θ(t), and the error θ̃(t).

The truth is ``result.theta_true`` (it moves when a payload changes). θ's entries are grouped
by meaning, one unit per group (:func:`theta_groups`): for the paper's θ its four groups
(inertia, gravity, viscous and Coulomb friction), for base parameters their units (first
moments, inertias, …) and the two friction kinds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .figure_tools import grid_shape, new_figure, pretty_unit, time_axis

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..dynamics.parameterization import Parameterization
    from ..sim.simulation import SimulationResult

__all__ = [
    "MAX_LINES",
    "MAX_PANELS",
    "plot_theta",
    "plot_theta_error",
    "theta_groups",
    "theta_symbol",
]

MAX_PANELS = 24
"""Fig. 4 draws one panel per parameter up to this many; beyond, one panel per group of the
error relative to the group's scale."""
MAX_LINES = 8
"""A panel names its lines in a legend up to this many."""

_LATEX = {
    "p1": ("p", "1"),
    "p2": ("p", "2"),
    "p3": ("p", "3"),
    "G1": ("G", "1"),
    "G2": ("G", "2"),
    "fv1": ("f", "v1"),
    "fv2": ("f", "v2"),
    "fs1": ("f", "s1"),
    "fs2": ("f", "s2"),
}
"""The paper's θ names as (mathtext base, subscript)."""
_MEANING = {
    "kg": "mass",
    "kg*m": "first moment",
    "kg*m^2": "inertia",
    "N*m": "gravity",
    "N": "gravity",
    "m": "length",
}


def theta_symbol(param: Parameterization, k: int, decoration: str = "") -> str:
    """Entry k's name for a label: the paper's symbols in mathtext (``decoration`` e.g.
    ``"hat"``), other names as text (the panel's label says what is drawn)."""
    name = param.names[k]
    if param.kind == "paper" and name in _LATEX:
        base, sub = _LATEX[name]
        return "$" + (rf"\{decoration}{{{base}}}" if decoration else base) + f"_{{{sub}}}$"
    return name


def theta_groups(param: Parameterization) -> list[tuple[str, list[int]]]:
    """(title, entries) of θ's groups, one unit each: the rigid entries by unit, then the
    viscous and the Coulomb friction coefficients."""
    groups: dict[str, list[int]] = {}
    for k in range(param.n_rigid):
        unit = param.units[k]
        groups.setdefault(f"{_MEANING.get(unit, 'rigid')} [{pretty_unit(unit)}]", []).append(k)
    out = list(groups.items())
    for title, cols in (
        ("viscous friction", param.viscous_columns),
        ("Coulomb friction", param.coulomb_columns),
    ):
        if cols:
            out.append((f"{title} [{pretty_unit(param.units[cols[0]])}]", list(cols)))
    return out


def _hide_unused(ax: np.ndarray, used: int) -> None:
    for a in ax.flat[used:]:
        a.set_visible(False)


def plot_theta(result: SimulationResult) -> Figure:
    """Fig. 4: θ̂(t) against the true θ(t), one panel per parameter in its unit (the paper's
    3 × 3 for its θ); past :data:`MAX_PANELS` parameters, one panel per group of
    (θ̂ − θ) relative to the group's largest |θ|."""
    param = result.param
    if param.n > MAX_PANELS:
        return _plot_theta_relative(result)
    rows, cols = (3, 3) if param.kind == "paper" else grid_shape(param.n, 5)
    fig, ax = new_figure(rows, cols, (2.3 * cols + 1.0, 1.9 * rows + 1.2), sharex=True)
    truth = result.theta_true
    for k in range(param.n):
        a = ax.flat[k]
        a.plot(result.t, result.theta_hat[:, k], lw=1.0, label="estimate θ̂(t)")
        a.plot(result.t, truth[:, k], "k--", lw=1.0, label="true θ(t)")
        a.set_title(theta_symbol(param, k), fontsize=10)
        a.set_ylabel(f"[{pretty_unit(param.units[k])}]", fontsize=8)
        a.tick_params(labelsize=8)
        a.grid(alpha=0.3)
    ax.flat[0].legend(loc="lower right", fontsize=7)
    _hide_unused(ax, param.n)
    for c in range(cols):
        bottom = max(r for r in range(rows) if r * cols + c < param.n)
        time_axis(ax[bottom, c], result.t)
    fig.suptitle(
        r"Fig. 4: parameter estimates $\hat\theta(t)$ and the true $\theta(t)$"
        f" ({param.kind} parameters, p = {param.n})"
    )
    return fig


def _plot_theta_relative(result: SimulationResult) -> Figure:
    """Fig. 4 of a large θ: per group, (θ̂ − θ) / max|θ| of the group."""
    param = result.param
    groups = theta_groups(param)
    rows, cols = grid_shape(len(groups), 2)
    fig, ax = new_figure(rows, cols, (5.5 * cols, 3.2 * rows + 0.8), sharex=True)
    truth = result.theta_true
    for a, (title, idx) in zip(ax.flat, groups, strict=False):
        scale = float(np.abs(truth[:, idx]).max()) or 1.0
        rel = (result.theta_hat[:, idx] - truth[:, idx]) / scale
        _lines(a, result.t, rel, param, idx, "hat")
        a.axhline(0.0, color="k", lw=0.6)
        a.set(title=f"{title}, scale {scale:.3g}", ylabel="(θ̂ − θ) / scale")
    _hide_unused(ax, len(groups))
    for a in ax[-1]:
        time_axis(a, result.t)
    fig.suptitle(
        f"Fig. 4: parameter estimates relative to each group's largest |θ| "
        f"({param.kind} parameters, p = {param.n})"
    )
    return fig


def _lines(
    a: Axes, t: np.ndarray, y: np.ndarray, param: Parameterization, idx: list[int], decoration: str
) -> None:
    """One line per entry; a legend for up to :data:`MAX_LINES`, else a count."""
    many = len(idx) > MAX_LINES
    for i, k in enumerate(idx):
        a.plot(
            t,
            y[:, i],
            color=f"C{k % 10}",
            lw=0.8 if many else 1.1,
            label=None if many else theta_symbol(param, k, decoration),
        )
    if many:
        a.text(
            0.99,
            0.97,
            f"{len(idx)} parameters",
            transform=a.transAxes,
            ha="right",
            va="top",
            fontsize=8,
        )
    else:
        a.legend(loc="upper right", fontsize=8)
    a.grid(alpha=0.3)


def plot_theta_error(result: SimulationResult) -> Figure:
    """Fig. 5: parameter error θ̃(t) = θ(t) − θ̂(t), one panel per group (one unit each)."""
    param = result.param
    groups = theta_groups(param)
    rows, cols = grid_shape(len(groups), 2)
    fig, ax = new_figure(rows, cols, (5.0 * cols, 3.1 * rows + 0.6), sharex=True)
    err = result.theta_true - result.theta_hat
    for a, (title, idx) in zip(ax.flat, groups, strict=False):
        _lines(a, result.t, err[:, idx], param, idx, "tilde")
        a.axhline(0.0, color="k", lw=0.6)
        a.set(title=title, ylabel=rf"$\tilde\theta$ [{title.rsplit('[', 1)[1]}")
    _hide_unused(ax, len(groups))
    for c in range(cols):
        bottom = max(r for r in range(rows) if r * cols + c < len(groups))
        time_axis(ax[bottom, c], result.t)
    fig.suptitle(r"Fig. 5: parameter error $\tilde\theta(t) = \theta(t) - \hat\theta(t)$")
    return fig
