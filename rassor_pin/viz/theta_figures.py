"""Figs 4 and 5: θ̂(t) against the true θ(t) (``result.theta_true``, which moves when a payload
changes), and the error θ̃(t). θ's entries are grouped by meaning, one unit per group
(:func:`theta_groups`): the paper's inertia, gravity, viscous and Coulomb friction; for base
parameters their units (first moments, inertias, …) and the two friction kinds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..params import unit_text
from .figure_tools import bottom_time_axes, finish, grid_shape, new_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..dynamics.parameterization import Parameterization
    from ..sim.simulation import SimulationResult

__all__ = ["MAX_LINES", "MAX_PANELS", "plot_theta", "plot_theta_error", "theta_groups"]

MAX_PANELS = 24
"""Fig. 4 draws one panel per parameter up to this many; beyond, one panel per group of the
error relative to the group's scale."""
MAX_LINES = 8
"""A panel names its lines in a legend up to this many."""
_LATEX = {"fv1": ("f", "v1"), "fv2": ("f", "v2"), "fs1": ("f", "s1"), "fs2": ("f", "s2")}
_LATEX |= {n: (n[0], n[1]) for n in ("p1", "p2", "p3", "G1", "G2")}
"""The paper's θ names as (mathtext base, subscript)."""
_MEANING = {"kg": "mass", "kg*m": "first moment", "kg*m^2": "inertia", "N*m": "gravity"}
_MEANING |= {"N": "gravity", "m": "length"}


def theta_symbol(param: Parameterization, k: int, decoration: str = "") -> str:
    """Entry k's name: the paper's symbols in mathtext (``decoration`` e.g. ``"hat"``), other
    names as text."""
    name = param.names[k]
    if param.kind != "paper" or name not in _LATEX:
        return name
    base, sub = _LATEX[name]
    return "$" + (rf"\{decoration}{{{base}}}" if decoration else base) + f"_{{{sub}}}$"


def theta_groups(param: Parameterization) -> list[tuple[str, list[int]]]:
    """(title with unit, entries) of θ's groups: the rigid entries by unit, then the viscous
    and the Coulomb friction coefficients."""
    groups: dict[str, list[int]] = {}
    for k in range(param.n_rigid):
        unit = param.units[k]
        groups.setdefault(f"{_MEANING.get(unit, 'rigid')} [{unit_text(unit)}]", []).append(k)
    kinds = (("viscous friction", param.viscous_columns),
             ("Coulomb friction", param.coulomb_columns))  # fmt: skip
    extra = [(f"{name} [{unit_text(param.units[c[0]])}]", list(c)) for name, c in kinds if c]
    return list(groups.items()) + extra


def plot_theta(result: SimulationResult) -> Figure:
    """Fig. 4: θ̂(t) against the true θ(t), one panel per parameter in its unit (the paper's
    3 × 3); past :data:`MAX_PANELS`, :func:`plot_theta_error` relative to each group's
    largest |θ|."""
    param = result.param
    if param.n > MAX_PANELS:
        return plot_theta_error(result, relative=True)
    rows, cols = (3, 3) if param.kind == "paper" else grid_shape(param.n, 5)
    fig, ax = new_figure(rows, cols, (2.3 * cols + 1.0, 1.9 * rows + 1.2), sharex=True)
    for k in range(param.n):
        a = ax.flat[k]
        a.plot(result.t, result.theta_hat[:, k], lw=1.0, label="estimate θ̂(t)")
        a.plot(result.t, result.theta_true[:, k], "k--", lw=1.0, label="true θ(t)")
        a.set_title(theta_symbol(param, k), fontsize=10)
        a.set_ylabel(f"[{unit_text(param.units[k])}]", fontsize=8)
        a.tick_params(labelsize=8)
        a.grid(alpha=0.3)
    ax.flat[0].legend(loc="lower right", fontsize=7)
    bottom_time_axes(ax, param.n, result.t)
    fig.suptitle(
        r"Fig. 4: parameter estimates $\hat\theta(t)$ and the true $\theta(t)$"
        f" ({param.kind} parameters, p = {param.n})"
    )
    return fig


def _lines(a: Axes, t: np.ndarray, y: np.ndarray, param: Parameterization, idx: list[int],
           decoration: str) -> None:  # fmt: skip
    """One line per entry; a legend for up to :data:`MAX_LINES`, else a count."""
    many = len(idx) > MAX_LINES
    for i, k in enumerate(idx):
        label = None if many else theta_symbol(param, k, decoration)
        a.plot(t, y[:, i], color=f"C{i % 10}", lw=0.8 if many else 1.1, label=label)
    if many:
        a.text(0.99, 0.97, f"{len(idx)} parameters", transform=a.transAxes, ha="right",
               va="top", fontsize=8)  # fmt: skip
    finish(a, None, None if many else "upper right")
    a.axhline(0.0, color="k", lw=0.6)


def plot_theta_error(result: SimulationResult, relative: bool = False) -> Figure:
    """Fig. 5: θ̃(t) = θ(t) − θ̂(t), one panel per group (one unit each); ``relative``: Fig. 4
    of a large θ, (θ̂ − θ) / max|θ| per group."""
    param, truth = result.param, result.theta_true
    groups = theta_groups(param)
    rows, cols = grid_shape(len(groups), 2)
    fig, ax = new_figure(rows, cols, (5.0 * cols, 3.1 * rows + 0.6), sharex=True)
    for a, (title, idx) in zip(ax.flat, groups, strict=False):
        err = truth[:, idx] - result.theta_hat[:, idx]
        if relative:
            scale = float(np.abs(truth[:, idx]).max()) or 1.0
            _lines(a, result.t, -err / scale, param, idx, "hat")
            a.set(title=f"{title}, scale {scale:.3g}", ylabel="(θ̂ − θ) / scale")
        else:
            _lines(a, result.t, err, param, idx, "tilde")
            a.set(title=title, ylabel=rf"$\tilde\theta$ [{title.rsplit('[', 1)[1]}")
    bottom_time_axes(ax, len(groups), result.t)
    fig.suptitle(
        f"Fig. 4: parameter estimates relative to each group's largest |θ| ({param.kind} "
        f"parameters, p = {param.n})"
        if relative
        else r"Fig. 5: parameter error $\tilde\theta(t) = \theta(t) - \hat\theta(t)$"
    )
    return fig
