"""The paper's figures (Figs 2–7) of a simulation result, for any robot, with matplotlib.

One implementation for every robot (N joints, P payload links, p parameters); on the paper's
two-joint arm in its θ they are the paper's figures. Every function draws into a new figure
and returns it; nothing needs a screen. :func:`save_figures` writes them all
(:data:`FIGURES` names the files).

* Fig. 2 :func:`plot_tracking_error` — e(t) per joint, linear and |e| on a log axis;
* Fig. 3 :func:`plot_control` — τ(t) per joint, scaled to its steady part;
* Fig. 4 :func:`~rassor_pin.viz.theta_figures.plot_theta` — θ̂(t) against the true θ(t);
* Fig. 5 :func:`~rassor_pin.viz.theta_figures.plot_theta_error` — θ̃(t), grouped by unit;
* Fig. 6 :func:`~rassor_pin.viz.lambda_figure.plot_lambda_min` — λ_min of the stack;
* Fig. 7 :func:`~rassor_pin.viz.mass_figures.plot_mass` — m̂(t) of each payload link.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .figure_tools import (
    annotate_clipped,
    joint_label,
    new_figure,
    steady_limits,
    time_axis,
    torque_unit,
)
from .lambda_figure import plot_lambda_min
from .mass_figures import estimate_mass_figure, plot_mass, plot_online_mass
from .progress import Progress, steps
from .theta_figures import plot_theta, plot_theta_error

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..sim.simulation import SimulationResult

__all__ = [
    "FIGURES",
    "PAPER_FIGURES",
    "estimate_mass_figure",
    "figure_names",
    "plot_control",
    "plot_lambda_min",
    "plot_mass",
    "plot_online_mass",
    "plot_theta",
    "plot_theta_error",
    "plot_tracking_error",
    "save_figures",
    "save_paper_figures",
]


def _unit_groups(units: tuple[str, ...]) -> list[tuple[str, list[int]]]:
    """Joint indices grouped by coordinate unit, in order of first appearance."""
    groups: dict[str, list[int]] = {}
    for j, u in enumerate(units):
        groups.setdefault(u, []).append(j)
    return list(groups.items())


def plot_tracking_error(result: SimulationResult) -> Figure:
    """Fig. 2: tracking error e(t) = q_d − q per joint, linear (top) and |e| on a log axis
    (bottom) with the e^{−αt} decay of eq. (11) through ‖e(0)‖; one column per coordinate
    unit (rad, m)."""
    robot = result.robot
    groups = _unit_groups(robot.joint_units)
    fig, ax = new_figure(2, len(groups), (7.0 * len(groups), 6.0), sharex=True)
    t, alpha = result.t, result.gains.alpha
    for c, (unit, joints) in enumerate(groups):
        lin, log = ax[0, c], ax[1, c]
        for j in joints:
            lin.plot(t, result.e[:, j], color=f"C{j}", label=joint_label(robot, j, "e"))
            log.semilogy(
                t,
                np.abs(result.e[:, j]),
                color=f"C{j}",
                label=joint_label(robot, j, "e", bars=True),
            )
        e = np.abs(result.e[:, joints])
        e0 = float(np.linalg.norm(result.e[0, joints]))
        if e0 > 0:
            log.semilogy(
                t,
                e0 * np.exp(-alpha * t),
                "k--",
                lw=1,
                label=rf"$\|e(0)\|\,e^{{-\alpha t}}$, α = {alpha:g} 1/s",
            )
        positive = e[e > 0]
        if positive.size:
            log.set_ylim(max(positive.min(), 1e-12) / 2, 2 * max(e0, positive.max()))
        lin.set(ylabel=f"tracking error [{unit}]")
        log.set(ylabel=f"|tracking error| [{unit}]")
        for a in (lin, log):
            a.legend(loc="upper right", fontsize=8)
            a.grid(alpha=0.3)
        time_axis(log, t)
    ax[0, 0].set_title("Fig. 2: tracking error e(t) = q_d − q")
    return fig


def plot_control(result: SimulationResult) -> Figure:
    """Fig. 3: control input τ(t) per joint [N·m or N]. Each panel is scaled to the steady
    part of its signal (:func:`~rassor_pin.viz.figure_tools.steady_limits`); a start-up spike
    beyond it is marked at the edge with its value and time."""
    robot = result.robot
    n = robot.nv
    fig, ax = new_figure(n, 1, (7.5, 1.2 + 1.9 * n), sharex=True)
    for j in range(n):
        a = ax[j, 0]
        unit = torque_unit(robot.joint_units[j])
        tau = result.tau[:, j]
        a.plot(result.t, tau, color=f"C{j}", lw=1.0)
        limits, _ = steady_limits(result.t, tau)
        if limits is not None:
            a.set_ylim(*limits)
            annotate_clipped(a, result.t, tau, limits, unit, f"C{j}")
        a.set(ylabel=joint_label(robot, j, r"\tau") + f" [{unit}]")
        a.grid(alpha=0.3)
    ax[0, 0].set_title(r"Fig. 3: control input $\tau(t)$ (scaled to the steady part)")
    time_axis(ax[-1, 0], result.t)
    return fig


FIGURES: dict[str, Callable[[SimulationResult], Figure]] = {
    "fig2_tracking_error.png": plot_tracking_error,
    "fig3_control.png": plot_control,
    "fig4_theta.png": plot_theta,
    "fig5_theta_error.png": plot_theta_error,
    "fig6_lambda_min.png": plot_lambda_min,
    "fig7_mass.png": plot_mass,
}
"""File name → figure function of Figs 2–7 (the same names for every robot)."""


def figure_names() -> tuple[str, ...]:
    """The file names that :func:`save_figures` writes (the same for every robot; known
    before the run, without loading matplotlib)."""
    return tuple(FIGURES)


def save_figures(
    result: SimulationResult, out_dir: str | Path, dpi: int = 120, *, progress: Progress = None
) -> list[Path]:
    """Write Figs 2–7 of a run as PNG files into ``out_dir`` (created); returns their paths
    in the order of :data:`FIGURES`. ``progress``: see :mod:`rassor_pin.viz.progress` (by
    default a bar when stderr is a terminal)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    with steps(progress, len(FIGURES), "figures") as step:
        for name, func in FIGURES.items():
            path = out / name
            func(result).savefig(path, dpi=dpi)
            paths.append(path)
            step(1)
    return paths


PAPER_FIGURES = FIGURES
"""The former name of :data:`FIGURES`."""
save_paper_figures = save_figures
"""The former name of :func:`save_figures`."""
