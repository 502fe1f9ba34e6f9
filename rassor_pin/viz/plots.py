"""The paper's figures (Figs 2–7) of a simulation result, for any robot (N joints, P payload
links, p parameters); on the paper's arm in its θ they are the paper's. Each function draws a
new figure and returns it; :func:`save_figures` writes them all (:data:`FIGURES`).

* Fig. 2 :func:`plot_tracking_error` — e(t) per joint, linear and |e| on a log axis;
* Fig. 3 :func:`plot_control` — τ(t) per joint, scaled to its steady part;
* Figs 4, 5 :func:`plot_theta`, :func:`plot_theta_error` (:mod:`.theta_figures`);
* Fig. 6 :func:`plot_lambda_min` — λ_min of the stack, in its unit;
* Fig. 7 :func:`plot_mass` (:mod:`.mass_figures`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import figure_tools as ft
from .mass_figures import estimate_mass_figure, plot_mass, plot_online_mass
from .theta_figures import plot_theta, plot_theta_error
from .timing import Progress, steps

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..sim.simulation import SimulationResult

__all__ = ["FIGURES", "estimate_mass_figure", "figure_names", "plot_control", "plot_lambda_min",
           "plot_mass", "plot_online_mass", "plot_theta", "plot_theta_error", "plot_tracking_error",
           "save_figures"]  # fmt: skip


def plot_tracking_error(result: SimulationResult) -> Figure:
    """Fig. 2: e(t) = q_d − q per joint, linear (top) and |e| on a log axis (bottom) with the
    e^{−αt} decay of eq. (11) through ‖e(0)‖; one column per coordinate unit (rad, m)."""
    robot, t, alpha = result.robot, result.t, result.gains.alpha
    groups: dict[str, list[int]] = {}
    for j, u in enumerate(robot.joint_units):
        groups.setdefault(u, []).append(j)
    fig, ax = ft.new_figure(2, len(groups), (7.0 * len(groups), 6.0), sharex=True)
    for c, (unit, joints) in enumerate(groups.items()):
        lin, log = ax[0, c], ax[1, c]
        for j in joints:
            lin.plot(t, result.e[:, j], color=f"C{j}", label=ft.joint_label(robot, j, "e"))
            label = ft.joint_label(robot, j, "e", bars=True)
            log.semilogy(t, np.abs(result.e[:, j]), color=f"C{j}", label=label)
        e, e0 = np.abs(result.e[:, joints]), float(np.linalg.norm(result.e[0, joints]))
        if e0 > 0:
            label = rf"$\|e(0)\|\,e^{{-\alpha t}}$, α = {alpha:g} 1/s"
            log.semilogy(t, e0 * np.exp(-alpha * t), "k--", lw=1, label=label)
        positive = e[e > 0]
        if positive.size:
            log.set_ylim(max(positive.min(), 1e-12) / 2, 2 * max(e0, positive.max()))
        ft.finish(lin, f"tracking error [{unit}]")
        ft.finish(log, f"|tracking error| [{unit}]")
        ft.time_axis(log, t)
    ax[0, 0].set_title("Fig. 2: tracking error e(t) = q_d − q")
    return fig


def plot_control(result: SimulationResult) -> Figure:
    """Fig. 3: τ(t) per joint [N·m or N], each panel scaled to its steady part; a start-up
    spike beyond it is marked at the edge with its value and time."""
    robot, n = result.robot, result.robot.nv
    fig, ax = ft.new_figure(n, 1, (7.5, 1.2 + 1.9 * n), sharex=True)
    for j in range(n):
        a, unit, tau = ax[j, 0], ft.torque_unit(robot.joint_units[j]), result.tau[:, j]
        a.plot(result.t, tau, color=f"C{j}", lw=1.0)
        limits, _ = ft.steady_limits(result.t, tau)
        if limits is not None:
            a.set_ylim(*limits)
            ft.annotate_clipped(a, result.t, tau, limits, unit, f"C{j}")
        ft.finish(a, ft.joint_label(robot, j, r"\tau") + f" [{unit}]", None)
    ax[0, 0].set_title(r"Fig. 3: control input $\tau(t)$ (scaled to the steady part)")
    ft.time_axis(ax[-1, 0], result.t)
    return fig


def plot_lambda_min(result: SimulationResult) -> Figure:
    """Fig. 6: λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ} of the history stack in its unit; the freezing threshold only
    for a policy that freezes (the cumulative policy never does)."""
    fig, ax = ft.new_figure(1, 1, (7.5, 4.2))
    policy = result.gains.policy
    freezes = bool(policy.freezes)
    ft.lambda_panel(
        ax[0, 0],
        result.t_lambda,
        result.lambda_min,
        threshold=float(policy.lambda_stop) if freezes else None,
        excitation_time=result.excitation_time if freezes else None,
        p=result.param.n,
        unit=ft.stack_unit(result.param.units, result.robot.joint_units),
    )
    how = "freezes at the threshold" if freezes else "never freezes"
    ax[0, 0].set_title(
        r"Fig. 6: $\lambda_{min}\{\sum w_i\,\mathcal{Y}_i^T\mathcal{Y}_i\}$"
        f" (policy {policy.name!r}: {how})"
    )
    ft.time_axis(ax[0, 0], result.t_lambda if result.t_lambda.size else result.t)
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
    """The file names :func:`save_figures` writes (known before the run)."""
    return tuple(FIGURES)


def save_figures(
    result: SimulationResult, out_dir: str | Path, dpi: int = 120, *, progress: Progress = None
) -> list[Path]:
    """Write Figs 2–7 as PNG files into ``out_dir`` (created); their paths in the order of
    :data:`FIGURES`. ``progress``: see :mod:`rassor_pin.viz.timing`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with steps(progress, len(FIGURES), "figures") as step:
        for name, func in FIGURES.items():
            func(result).savefig(out / name, dpi=dpi)
            step(1)
    return [out / name for name in FIGURES]
