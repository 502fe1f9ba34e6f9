"""The paper's figures (Figs 2–7) from a simulation result, with matplotlib.

Every function draws into a new figure (or the given axes) and returns the figure; nothing
needs a screen (use the Agg backend headless).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..params import THETA_NAMES
from ..sim.simulation import SimulationResult
from ..sim.summary import mass_history

__all__ = [
    "PAPER_FIGURES",
    "plot_control",
    "plot_lambda_min",
    "plot_mass",
    "plot_theta",
    "plot_theta_error",
    "plot_tracking_error",
    "save_paper_figures",
]

_LATEX = {
    "p1": "p_1",
    "p2": "p_2",
    "p3": "p_3",
    "G1": "G_1",
    "G2": "G_2",
    "fv1": "f_{v1}",
    "fv2": "f_{v2}",
    "fs1": "f_{s1}",
    "fs2": "f_{s2}",
}


def _fig(nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (7.0, 4.0)):  # type: ignore[no-untyped-def]
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def plot_tracking_error(result: SimulationResult) -> Figure:
    """Fig. 2: tracking error e(t) = q_d − q [rad]."""
    fig, ax = _fig()
    a = ax[0, 0]
    a.plot(result.t, result.e[:, 0], label=r"$e_1$")
    a.plot(result.t, result.e[:, 1], label=r"$e_2$")
    a.set(xlabel="time [s]", ylabel="tracking error [rad]", title="Fig. 2: tracking error e(t)")
    a.legend()
    a.grid(alpha=0.3)
    return fig


def plot_control(result: SimulationResult) -> Figure:
    """Fig. 3: control input τ(t) [N·m] for both motors."""
    fig, ax = _fig(2, 1, (7.0, 5.0))
    for j in (0, 1):
        a = ax[j, 0]
        a.plot(result.t, result.tau[:, j], color=f"C{j}")
        a.set(ylabel=rf"$\tau_{j + 1}$ [N·m]")
        a.grid(alpha=0.3)
    ax[0, 0].set_title(r"Fig. 3: control input $\tau(t)$")
    ax[1, 0].set_xlabel("time [s]")
    return fig


def plot_theta(result: SimulationResult) -> Figure:
    """Fig. 4: parameter estimates θ̂(t) against the true θ."""
    fig, ax = _fig(3, 3, (10.0, 7.0))
    for k, name in enumerate(THETA_NAMES):
        a = ax[k // 3, k % 3]
        a.plot(result.t, result.theta_hat[:, k], label=r"$\hat\theta$")
        a.axhline(result.theta[k], color="k", ls="--", lw=1, label=r"$\theta$")
        a.set_title(rf"${_LATEX[name]}$")
        a.grid(alpha=0.3)
    ax[0, 0].legend()
    for a in ax[2]:
        a.set_xlabel("time [s]")
    fig.suptitle(r"Fig. 4: parameter estimates $\hat\theta(t)$ and true $\theta$")
    return fig


def plot_theta_error(result: SimulationResult) -> Figure:
    """Fig. 5: parameter estimate error θ̃(t) = θ − θ̂(t)."""
    fig, ax = _fig(size=(7.0, 4.5))
    a = ax[0, 0]
    err = result.theta - result.theta_hat
    for k, name in enumerate(THETA_NAMES):
        a.plot(result.t, err[:, k], label=rf"$\tilde{{{_LATEX[name]}}}$")
    a.set(
        xlabel="time [s]",
        ylabel=r"$\tilde\theta$ (SI units)",
        title=r"Fig. 5: parameter error $\tilde\theta(t)$",
    )
    a.legend(ncol=3, fontsize=8)
    a.grid(alpha=0.3)
    return fig


def plot_lambda_min(result: SimulationResult) -> Figure:
    """Fig. 6: λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} of the history stack, with the threshold."""
    fig, ax = _fig()
    a = ax[0, 0]
    a.plot(result.t_lambda, result.lambda_min)
    a.axhline(result.gains.policy.lambda_stop, color="k", ls="--", lw=1, label="threshold")
    a.set(
        xlabel="time [s]",
        ylabel=r"$\lambda_{min}$",
        title=r"Fig. 6: $\lambda_{min}\{\sum \mathcal{Y}_i^T\mathcal{Y}_i\}$ "
        f"(policy {result.gains.policy.name!r})",
    )
    if np.any(result.lambda_min > 0):
        a.set_yscale("log")
    a.legend()
    a.grid(alpha=0.3)
    return fig


def plot_mass(result: SimulationResult, estimators: tuple[str, ...] | None = None) -> Figure:
    """Fig. 7: regolith-mass estimate m̂_reg(t) against the true m_reg [kg]."""
    fig, ax = _fig(2, 1, (7.0, 5.5))
    names = estimators or (None,)
    for name in names:
        m = mass_history(result, name)
        ax[0, 0].plot(result.t, m, label=name or "default estimator")
        ax[1, 0].semilogy(result.t, np.abs(m - result.robot.m_reg) * 1000.0, label=name or "")
    ax[0, 0].axhline(result.robot.m_reg, color="k", ls="--", lw=1, label="true")
    m_true = result.robot.m_reg
    ax[0, 0].set_ylim(m_true - max(1.0, 0.5 * m_true), m_true + max(1.0, 0.5 * m_true))
    ax[0, 0].set(ylabel=r"$\hat m_{reg}$ [kg]", title=r"Fig. 7: regolith mass estimate")
    ax[0, 0].legend()
    ax[1, 0].set(xlabel="time [s]", ylabel="|error| [g]")
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    return fig


PAPER_FIGURES = {
    "fig2_tracking_error.png": plot_tracking_error,
    "fig3_control.png": plot_control,
    "fig4_theta.png": plot_theta,
    "fig5_theta_error.png": plot_theta_error,
    "fig6_lambda_min.png": plot_lambda_min,
    "fig7_mass.png": plot_mass,
}
"""File name → figure function for the paper's Figs 2–7."""


def save_paper_figures(result: SimulationResult, out_dir: str | Path, dpi: int = 120) -> list[Path]:
    """Write Figs 2–7 as PNG files into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, func in PAPER_FIGURES.items():
        fig = func(result)
        path = out / name
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
