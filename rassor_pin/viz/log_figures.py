"""Figures of ``rassor-pin estimate``: the payload masses over a log and the window residuals.

Reads a :class:`~rassor_pin.estimation.log_estimate.LogEstimate` by attribute name (any object
of that shape will do): ``history`` (``t`` [s], ``m_ls`` and optionally ``m_icl`` [kg] (m, P)
or (m,), ``lambda_min``), ``payloads`` (by link: ``kg``, ``std_kg``, ``identifiable``),
``identifiable``, ``residuals`` (``t`` [s], ``r`` (m, N) [N·m·s] = 𝒯 − 𝒴 θ_LS), ``window``
[s], ``default_estimator``, ``excitation_time``, ``gains.policy`` (``freezes``,
``lambda_stop``), ``param`` (``units``, ``n_joints``), ``theta_ls``, and optionally
``joint_units`` (default revolute) and ``joints`` (names).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from . import figure_tools as ft

__all__ = ["final_masses", "save_figures"]


def final_masses(estimate: Any) -> tuple[list[float], list[float]]:
    """Each payload link's final mass and σ [kg] (NaN where not identifiable)."""
    kg, sd = [], []
    for m in estimate.payloads.values():
        ok = bool(getattr(estimate, "identifiable", True)) and bool(m.identifiable)
        kg.append(float(m.kg) if ok else math.nan)
        sd.append(float(m.std_kg) if ok else math.nan)
    return kg, sd


def _joint_units(estimate: Any, n: int) -> list[str]:
    return list(getattr(estimate, "joint_units", None) or ["rad"] * n)


def _mass_figure(estimate: Any) -> Any:
    from .mass_figures import estimate_mass_figure

    H, param, policy = estimate.history, estimate.param, estimate.gains.policy
    kg, sd = final_masses(estimate)
    freezes = bool(policy.freezes)
    return estimate_mass_figure(
        H["t"],
        H["m_ls"],
        H.get("m_icl"),
        H["lambda_min"],
        links=tuple(estimate.payloads),
        estimator=str(estimate.default_estimator),
        kg=kg,
        std_kg=sd,
        threshold=float(policy.lambda_stop) if freezes else None,
        excitation_time=estimate.excitation_time if freezes else None,
        p=int(np.size(estimate.theta_ls)),
        unit=ft.stack_unit(param.units, _joint_units(estimate, param.n_joints)),
    )


def _residual_figure(estimate: Any) -> Any:
    """(𝒯 − 𝒴 θ_LS)/Δt per joint [N·m or N] on the windows."""
    R = estimate.residuals
    r, t = np.asarray(R["r"], dtype=float), np.asarray(R["t"], dtype=float)
    r = r.reshape(r.shape[0], -1) if r.size else np.zeros((0, 0))
    n = max(r.shape[1], 1)
    fig, axes = ft.new_figure(n, 1, (8.0, 1.4 + 1.8 * n), sharex=True)
    names = list(getattr(estimate, "joints", ()) or [])
    for j, (a, unit) in enumerate(zip(axes[:, 0], _joint_units(estimate, n), strict=False)):
        if r.shape[0] and j < r.shape[1]:
            a.plot(t, r[:, j] / estimate.window, ".", ms=2)
        if j < len(names):
            a.text(0.01, 0.95, names[j], transform=a.transAxes, va="top", fontsize=8)
        ft.finish(a, f"joint {j + 1} [{ft.torque_unit(unit)}]", None)
    axes[0, 0].set_title(
        r"residuals $(\mathcal{T} - \mathcal{Y}\hat\theta_{LS})/\Delta t$, windows every Δt/10"
    )
    ft.time_axis(axes[-1, 0], t, "log time [s]")
    return fig


def save_figures(estimate: Any, out_dir: str | Path) -> list[Path]:
    """``mass.png`` (:func:`~rassor_pin.viz.mass_figures.estimate_mass_figure`) and
    ``residuals.png`` (𝒯 − 𝒴 θ_LS on the windows per joint) in ``out_dir``; their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "mass.png", out / "residuals.png"]
    _mass_figure(estimate).savefig(paths[0], dpi=110)
    _residual_figure(estimate).savefig(paths[1], dpi=110)
    return paths
