"""The paper's figures (Figs 2–7) from a simulation result, with matplotlib.

Every function draws into a new figure (or the given axes) and returns the figure; nothing
needs a screen (use the Agg backend headless).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ..params import THETA_NAMES, THETA_UNITS

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..sim.simulation import SimulationResult

__all__ = [
    "PAPER_FIGURES",
    "estimate_mass_figure",
    "plot_control",
    "plot_lambda_min",
    "plot_mass",
    "plot_online_mass",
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

THETA_GROUPS: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("inertia", (0, 1, 2)),
    ("gravity", (3, 4)),
    ("viscous friction", (5, 6)),
    ("Coulomb friction", (7, 8)),
)
"""θ's entries grouped by meaning (one unit per group), for Fig. 5."""

LAMBDA_ZERO_REL = 1e-15
"""λ_min at or below this fraction of the threshold is drawn as zero: the roundoff of an
empty or rank-deficient Σ (measured ≤ 2e-16 in magnitude; the first real values are ~1e-11)."""

PAPER_MASS_ERROR_G = 4.9
"""The paper's figure of merit: eq. (17)'s RMS error after 7 s [g] (§V)."""


def _unit(ascii_unit: str) -> str:
    """``"kg*m^2"`` → ``"kg·m²"``."""
    return ascii_unit.replace("*", "·").replace("^2", "²")


def _fig(nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (7.0, 4.0), **kw):  # type: ignore[no-untyped-def]
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _time_axis(a: Axes, t: np.ndarray, label: str = "time [s]") -> None:
    """x from 0 to the last sample, no margin; grid."""
    a.set_xlim(0.0, float(t[-1]) if len(t) and t[-1] > 0 else 1.0)
    a.set_xlabel(label)


def plot_tracking_error(result: SimulationResult) -> Figure:
    """Fig. 2: tracking error e(t) = q_d − q [rad], linear and |e| on a log axis with the
    e^{−αt} decay of eq. (11) through ‖e(0)‖."""
    fig, ax = _fig(2, 1, (7.0, 6.0), sharex=True)
    lin, log = ax[0, 0], ax[1, 0]
    t, alpha = result.t, result.gains.alpha
    for j in (0, 1):
        lin.plot(t, result.e[:, j], color=f"C{j}", label=rf"$e_{j + 1}$")
        log.semilogy(t, np.abs(result.e[:, j]), color=f"C{j}", label=rf"$|e_{j + 1}|$")
    e0 = float(np.linalg.norm(result.e[0]))
    if e0 > 0:
        log.semilogy(
            t,
            e0 * np.exp(-alpha * t),
            "k--",
            lw=1,
            label=rf"$\|e(0)\|\,e^{{-\alpha t}}$, α = {alpha:g} 1/s",
        )
    lin.set(ylabel="tracking error [rad]", title="Fig. 2: tracking error e(t)")
    log.set(ylabel="|tracking error| [rad]")
    positive = np.abs(result.e)[np.abs(result.e) > 0]
    if positive.size:
        log.set_ylim(max(positive.min(), 1e-12) / 2, 2 * max(e0, positive.max()))
    for a in (lin, log):
        a.legend(loc="upper right")
        a.grid(alpha=0.3)
    _time_axis(log, t)
    return fig


def plot_control(result: SimulationResult) -> Figure:
    """Fig. 3: control input τ(t) [N·m] for both motors."""
    fig, ax = _fig(2, 1, (7.0, 5.0), sharex=True)
    for j in (0, 1):
        a = ax[j, 0]
        a.plot(result.t, result.tau[:, j], color=f"C{j}")
        a.set(ylabel=rf"$\tau_{j + 1}$ [N·m]")
        a.grid(alpha=0.3)
    ax[0, 0].set_title(r"Fig. 3: control input $\tau(t)$")
    _time_axis(ax[1, 0], result.t)
    return fig


def plot_theta(result: SimulationResult) -> Figure:
    """Fig. 4: parameter estimates θ̂(t) against the true θ, each in its unit."""
    fig, ax = _fig(3, 3, (11.0, 7.5), sharex=True)
    for k, name in enumerate(THETA_NAMES):
        a = ax[k // 3, k % 3]
        sym = _LATEX[name]
        a.plot(result.t, result.theta_hat[:, k], label=rf"$\hat{{{sym}}}$")
        a.axhline(result.theta[k], color="k", ls="--", lw=1, label=rf"${sym}$ (true)")
        a.set_title(rf"${sym}$")
        a.set_ylabel(f"[{_unit(THETA_UNITS[k])}]")
        a.legend(loc="best", fontsize=7)
        a.grid(alpha=0.3)
    for a in ax[2]:
        _time_axis(a, result.t)
    fig.suptitle(r"Fig. 4: parameter estimates $\hat\theta(t)$ and true $\theta$")
    return fig


def plot_theta_error(result: SimulationResult) -> Figure:
    """Fig. 5: parameter estimate error θ̃(t) = θ − θ̂(t), one panel per unit."""
    fig, ax = _fig(2, 2, (10.0, 6.5), sharex=True)
    err = result.theta - result.theta_hat
    for a, (group, idx) in zip(ax.flat, THETA_GROUPS, strict=True):
        for k in idx:
            a.plot(
                result.t, err[:, k], color=f"C{k}", label=rf"$\tilde{{{_LATEX[THETA_NAMES[k]]}}}$"
            )
        a.axhline(0.0, color="k", lw=0.6)
        a.set(title=group, ylabel=rf"$\tilde\theta$ [{_unit(THETA_UNITS[idx[0]])}]")
        a.legend(loc="upper right")
        a.grid(alpha=0.3)
    for a in ax[1]:
        _time_axis(a, result.t)
    fig.suptitle(r"Fig. 5: parameter error $\tilde\theta(t) = \theta - \hat\theta(t)$")
    return fig


def _lambda_panel(
    a: Axes,
    t: np.ndarray,
    lam: np.ndarray,
    threshold: float,
    excitation_time: float | None,
    excitation_label: str,
) -> None:
    """λ_min(t) on a log axis: the zero region shaded (not a line from the bottom edge),
    the threshold and the time it was reached labelled with their values."""
    lam = np.asarray(lam, dtype=float)
    zero = ~(lam > LAMBDA_ZERO_REL * threshold)
    a.semilogy(t, np.where(zero, np.nan, lam), label=r"$\lambda_{min}$")
    if zero.any() and len(t):
        first = int(np.argmax(~zero)) if (~zero).any() else len(t) - 1
        a.axvspan(0.0, float(t[first]), color="0.85", label=r"$\lambda_{min} = 0$ (rank < 9)")
    a.axhline(threshold, color="C3", ls="--", lw=1, label=f"threshold = {threshold:g}")
    if excitation_time is not None:
        a.axvline(
            excitation_time,
            color="k",
            ls=":",
            lw=1,
            label=f"{excitation_label} {excitation_time:.2f} s",
        )
    shown = lam[~zero]
    if shown.size:
        lo = min(float(shown.min()), threshold) / 3
        a.set_ylim(lo, 3 * max(float(shown.max()), threshold))
    a.legend(loc="lower right")
    a.grid(alpha=0.3)


def plot_lambda_min(result: SimulationResult) -> Figure:
    """Fig. 6: λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} of the history stack, with the threshold."""
    fig, ax = _fig()
    a = ax[0, 0]
    policy = result.gains.policy
    label = "stack frozen at" if policy.name == "paper" else "threshold reached at"
    _lambda_panel(
        a, result.t_lambda, result.lambda_min, policy.lambda_stop, result.excitation_time, label
    )
    a.set(
        ylabel=r"$\lambda_{min}$",
        title=r"Fig. 6: $\lambda_{min}\{\sum \mathcal{Y}_i^T\mathcal{Y}_i\}$ "
        f"(policy {policy.name!r})",
    )
    _time_axis(a, result.t_lambda)
    return fig


def _mass_label(name: str, default: str) -> str:
    if name == "eq17":
        return "eq. (17), the paper's" + (" (default)" if name == default else "")
    return name + (" (default)" if name == default else "")


def plot_mass(result: SimulationResult, estimators: Sequence[str] | None = None) -> Figure:
    """Fig. 7: regolith-mass estimate m̂_reg(t) [kg] of eq. (17) (the paper's) and of the
    default estimator against the true m_reg: the whole range (symlog), a zoom on the truth
    and |error| [g] against the paper's 4.9 g; shaded while no estimator is identifiable."""
    from ..estimation.payload import DEFAULT_ESTIMATOR
    from ..sim.summary import mass_history

    if result.m_reg_hat_online is not None and estimators is None:
        return plot_online_mass(result)
    names = list(estimators or dict.fromkeys(("eq17", DEFAULT_ESTIMATOR)))
    fig, ax = _fig(3, 1, (7.5, 8.5), sharex=True)
    full, zoom, err = ax[:, 0]
    t, m_true = result.t, float(result.robot.m_reg)
    masses = np.array([mass_history(result, name) for name in names])
    for i, (name, m) in enumerate(zip(names, masses, strict=True)):
        label = _mass_label(name, DEFAULT_ESTIMATOR)
        full.plot(t, m, color=f"C{i}", label=label)
        zoom.plot(t, m, color=f"C{i}")
        err.semilogy(t, np.abs(m - m_true) * 1000.0, color=f"C{i}", label=label)
    none = ~np.isfinite(masses).any(axis=0)
    if none.any():
        until = float(t[int(np.argmax(~none))]) if (~none).any() else float(t[-1])
        for a in ax[:, 0]:
            a.axvspan(0.0, until, color="0.9", label="not identifiable" if a is full else None)
    for a in (full, zoom):
        a.axhline(m_true, color="k", ls="--", lw=1, label=f"true {m_true:g} kg")
    linthresh = max(10.0, 2 * m_true)
    full.set_yscale("symlog", linthresh=linthresh)
    finite = masses[np.isfinite(masses)]
    if finite.size:
        full.set_ylim(min(-linthresh, 2 * finite.min()), max(linthresh, 2 * finite.max()))
    half = max(1.0, 0.5 * m_true)
    zoom.set_ylim(m_true - half, m_true + half)
    err.axhline(PAPER_MASS_ERROR_G, color="0.4", ls=":", lw=1, label="paper: 4.9 g RMS after 7 s")
    full.set(
        ylabel=r"$\hat m_{reg}$ [kg] (symlog)",
        title=f"Fig. 7: regolith mass estimate; default estimator {DEFAULT_ESTIMATOR!r}",
    )
    zoom.set(ylabel=r"$\hat m_{reg}$ [kg], zoom on the truth")
    err.set(ylabel="|error| [g]")
    for a in (full, err):
        a.legend(loc="upper right", fontsize=8)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    _time_axis(err, t)
    return fig


def plot_online_mass(result: SimulationResult) -> Figure:
    """Fig. 7 of a run with a changing payload: the online tracker's m̂_reg(t) [kg] with its
    ±2σ band, the true mass, the excavation intervals (shaded) and the detected or flagged
    changes (dotted)."""
    fig, ax = _fig(1, 1, (8.5, 4.5))
    a = ax[0, 0]
    t = result.t
    m, sd = result.m_reg_hat_online, result.m_reg_std_online
    assert m is not None and sd is not None
    if result.excavating is not None and result.excavating.any():
        a.fill_between(t, 0, 1, where=result.excavating, transform=a.get_xaxis_transform(),
                       color="0.85", lw=0, label="excavating")  # fmt: skip
    a.fill_between(t, m - 2 * sd, m + 2 * sd, color="C1", alpha=0.3, lw=0, label="±2σ")
    a.plot(t, m, color="C1", lw=1.2, label="online tracker (physical, segmented)")
    truth = (
        result.m_reg_true if result.m_reg_true is not None else np.full(t.size, result.robot.m_reg)
    )
    a.plot(t, truth, "k--", lw=1.0, label="true mass")
    changes = [] if result.tracker is None else result.tracker.changes
    for i, tc in enumerate(changes):
        a.axvline(tc, color="C3", ls=":", lw=1.0, label="new segment" if i == 0 else None)
    _time_axis(a, t)
    a.set(ylabel=r"$\hat m_{reg}$ [kg]", title="Fig. 7: regolith mass through the changes")
    a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig


def estimate_mass_figure(
    t: np.ndarray,
    m_ls: np.ndarray,
    m_icl: np.ndarray | None,
    lambda_min: np.ndarray,
    *,
    estimator: str,
    kg: float,
    std_kg: float,
    lambda_stop: float,
    excitation_time: float | None = None,
) -> Figure:
    """``rassor-pin estimate``'s mass figure from arrays: m̂_reg(t) [kg] of the batch least
    squares and of the ICL replay (NaN where not identifiable) with the final estimate's ±2σ
    band, and λ_min(t) with the threshold, both in the legend with their values.

    Args:
        t: Log time of each point [s].
        m_ls, m_icl: Mass estimates along the log [kg]; ``m_icl`` may be ``None``.
        lambda_min: λ_min of the stack at each point (units of Σ).
        estimator: Name of the estimator that made ``m_ls`` and ``m_icl``.
        kg, std_kg: The final estimate and its standard deviation [kg] (NaN: no band).
        lambda_stop: The λ_min threshold.
        excitation_time: When λ_min reached the threshold [s], or ``None``.
    """
    t = np.asarray(t, dtype=float)
    fig, ax = _fig(2, 1, (8.0, 6.5), sharex=True)
    top, bottom = ax[:, 0]
    if t.size:
        top.plot(t, m_ls, label=f"batch LS ({estimator})")
        if m_icl is not None and np.any(np.isfinite(m_icl)):
            top.plot(t, m_icl, label=f"ICL replay ({estimator})", alpha=0.8)
        _lambda_panel(bottom, t, lambda_min, lambda_stop, excitation_time, "threshold reached at")
    if math.isfinite(kg) and math.isfinite(std_kg):
        two = 2 * std_kg
        top.axhspan(
            kg - two,
            kg + two,
            color="C0",
            alpha=0.2,
            label=f"final {kg:.4f} kg ± {1000 * two:.3g} g (2σ)",
        )
        for edge in (kg - two, kg + two):
            top.axhline(edge, color="C0", lw=0.6, alpha=0.6)
    finite = np.asarray(m_ls, dtype=float)
    finite = finite[np.isfinite(finite)]
    if finite.size:
        mid = float(np.median(finite))
        spread = float(np.ptp(finite[finite.size // 2 :]))
        pad = max(
            5 * spread, 3 * (2 * std_kg if math.isfinite(std_kg) else 0.0), 0.01 * abs(mid), 1e-3
        )
        top.set_ylim(mid - pad, mid + pad)
    top.set(ylabel="regolith mass [kg]", title="mass estimate over the log")
    top.legend(loc="best", fontsize=8)
    top.grid(alpha=0.3)
    bottom.set(ylabel=r"$\lambda_{min}\{\Sigma w\,\mathcal{Y}^T\mathcal{Y}\}$")
    _time_axis(bottom, t, "log time [s]")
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
