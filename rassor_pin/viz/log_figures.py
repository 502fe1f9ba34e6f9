"""Figures of ``rassor-pin estimate``: the payload masses over a log and the window residuals.

Written against the shape of :class:`~rassor_pin.estimation.log_estimate.LogEstimate`
(attributes read by name, so any object of that shape will do):

* ``history``: a mapping with ``t`` [s] (m,), ``m_ls`` and ``m_icl`` [kg] ((m, P), or (m,)
  for one link; ``m_icl`` may be absent) and ``lambda_min`` (m,);
* ``payloads``: each payload link's final mass (``kg``, ``std_kg``, ``identifiable``) by
  link, in the columns' order (or ``links`` and ``masses``; or ``mass`` for one link), and
  ``identifiable`` for the log as a whole;
* ``residuals``: a mapping with ``t`` [s] and ``r`` (m, N) [N·m·s] (𝒯 − 𝒴 θ_LS per joint;
  or ``r1`` … ``rN``);
* ``window`` [s], ``default_estimator``, ``excitation_time`` [s] or ``None``,
  ``gains.policy`` (``freezes``, ``lambda_stop``), ``param`` (θ's ``units``), and
  optionally ``joint_units`` (default: revolute joints).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["estimate_links", "final_masses", "save_figures"]


def estimate_links(estimate: Any) -> tuple[str, ...]:
    """The payload links of a log estimate (module doc)."""
    payloads = getattr(estimate, "payloads", None)
    if isinstance(payloads, Mapping) and payloads:
        return tuple(payloads)
    for name in ("links", "payload_links"):
        links = getattr(estimate, name, None)
        if links:
            return tuple(links)
    return ("regolith",)


def final_masses(estimate: Any, links: tuple[str, ...]) -> tuple[list[float], list[float]]:
    """Each link's final mass and σ [kg] (NaN where not identifiable)."""
    by_link = getattr(estimate, "payloads", None)
    if not isinstance(by_link, Mapping):
        by_link = getattr(estimate, "masses", None)
    overall = bool(getattr(estimate, "identifiable", True))
    kg, sd = [], []
    for link in links:
        m = by_link.get(link) if isinstance(by_link, Mapping) else None
        if m is None and len(links) == 1:
            m = getattr(estimate, "mass", None)
        ok = overall and m is not None and bool(getattr(m, "identifiable", False))
        kg.append(float(m.kg) if ok else math.nan)  # type: ignore[union-attr]
        sd.append(float(m.std_kg) if ok else math.nan)  # type: ignore[union-attr]
    return kg, sd


def _joint_units(estimate: Any, n: int) -> list[str]:
    units = getattr(estimate, "joint_units", None)
    return list(units) if units else ["rad"] * n


def _stack_unit(estimate: Any) -> str:
    param = getattr(estimate, "param", None)
    if param is None:
        return "units of Σ𝒴ᵀ𝒴"
    from .figure_tools import stack_unit

    return stack_unit(param.units, _joint_units(estimate, param.n_joints))


def _mass_figure(estimate: Any) -> Any:
    from .mass_figures import estimate_mass_figure

    H = estimate.history
    links = estimate_links(estimate)
    kg, sd = final_masses(estimate, links)
    policy = estimate.gains.policy
    freezes = bool(getattr(policy, "freezes", policy.name == "paper"))
    theta = getattr(estimate, "theta_ls", None)
    return estimate_mass_figure(
        H["t"],
        H["m_ls"],
        H.get("m_icl"),
        H["lambda_min"],
        links=links,
        estimator=str(estimate.default_estimator),
        kg=kg,
        std_kg=sd,
        threshold=float(policy.lambda_stop) if freezes else None,
        excitation_time=estimate.excitation_time if freezes else None,
        p=int(np.size(theta)) if theta is not None else 9,
        unit=_stack_unit(estimate),
    )


def _residual_columns(R: Mapping[str, Any]) -> np.ndarray:
    """The residuals per joint, (m, N), from ``r`` (m, N) or ``r1`` … ``rN``."""
    if "r" in R:
        r = np.asarray(R["r"], dtype=float)
        return r.reshape(r.shape[0], -1) if r.size else np.zeros((0, 0))
    keys = sorted((k for k in R if k[:1] == "r" and k[1:].isdigit()), key=lambda k: int(k[1:]))
    return (
        np.column_stack([np.asarray(R[k], dtype=float) for k in keys]) if keys else np.zeros((0, 0))
    )


def _residual_figure(estimate: Any) -> Any:
    """(𝒯 − 𝒴 θ_LS)/Δt per joint [N·m or N] on the windows."""
    from .figure_tools import new_figure, time_axis, torque_unit

    R = estimate.residuals
    r = _residual_columns(R)
    t = np.asarray(R["t"], dtype=float)
    n = max(r.shape[1], 1)
    fig, axes = new_figure(n, 1, (8.0, 1.4 + 1.8 * n), sharex=True)
    names = list(getattr(estimate, "joints", ()) or [])
    for j, (a, unit) in enumerate(zip(axes[:, 0], _joint_units(estimate, n), strict=False)):
        if r.shape[0] and j < r.shape[1]:
            a.plot(t, r[:, j] / estimate.window, ".", ms=2)
        if j < len(names):
            a.text(0.01, 0.95, names[j], transform=a.transAxes, va="top", fontsize=8)
        a.set(ylabel=f"joint {j + 1} [{torque_unit(unit)}]")
        a.grid(alpha=0.3)
    axes[0, 0].set_title(
        r"residuals $(\mathcal{T} - \mathcal{Y}\hat\theta_{LS})/\Delta t$, windows every Δt/10"
    )
    time_axis(axes[-1, 0], t, "log time [s]")
    return fig


def save_figures(estimate: Any, out_dir: str | Path) -> list[Path]:
    """``mass.png`` (each payload link's m̂(t) of the batch LS and the ICL replay with the
    final ±2σ band, one panel per link, then λ_min(t)) and ``residuals.png`` (𝒯 − 𝒴 θ_LS on
    the windows, one panel per joint) in ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "mass.png", out / "residuals.png"]
    _mass_figure(estimate).savefig(paths[0], dpi=110)
    _residual_figure(estimate).savefig(paths[1], dpi=110)
    return paths
