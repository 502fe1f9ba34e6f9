"""Figures of ``rassor-pin estimate``: the mass estimate over a log and the window residuals."""

from __future__ import annotations

import math
from pathlib import Path

from ..estimation.log import LogEstimate

__all__ = ["save_figures"]


def save_figures(estimate: LogEstimate, out_dir: str | Path) -> list[Path]:
    """``mass.png`` (m̂_reg(t) of the batch LS and the ICL replay with the final ±2σ band,
    λ_min(t) with its threshold: :func:`rassor_pin.viz.plots.estimate_mass_figure`) and
    ``residuals.png`` (𝒯 − 𝒴 θ_LS on the non-overlapping windows) in ``out_dir``."""
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    H, R = estimate.history, estimate.residuals
    name = estimate.default_estimator
    from .plots import estimate_mass_figure

    m = estimate.mass
    fig = estimate_mass_figure(
        H["t"],
        H["m_ls"],
        H["m_icl"],
        H["lambda_min"],
        estimator=name,
        kg=m.kg if m.identifiable else math.nan,
        std_kg=m.std_kg if m.identifiable else math.nan,
        lambda_stop=estimate.gains.policy.lambda_stop,
        excitation_time=estimate.excitation_time,
    )
    paths = [out / "mass.png"]
    fig.savefig(paths[0], dpi=110)
    fig = Figure(figsize=(8.0, 5.0), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for j, a in enumerate(axes):
        r = R[f"r{j + 1}"]
        if r.size:
            a.plot(R["t"], r / estimate.window, ".", ms=2)
        a.set(ylabel=f"joint {j + 1} [N·m]")
        a.grid(alpha=0.3)
    axes[0].set_title(
        r"residuals $(\mathcal{T} - \mathcal{Y}\hat\theta_{LS})/\Delta t$, "
        "windows every Δt/10"
    )
    axes[1].set_xlabel("log time [s]")
    paths.append(out / "residuals.png")
    fig.savefig(paths[1], dpi=110)
    return paths
