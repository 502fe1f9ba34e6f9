"""Figures of ``rassor-pin estimate``: the mass estimate over a log and the window residuals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..estimation.log import LogEstimate

__all__ = ["save_figures"]


def save_figures(estimate: LogEstimate, out_dir: str | Path) -> list[Path]:
    """``mass.png`` (m̂_reg(t) of the batch LS and the ICL replay, λ_min(t)) and
    ``residuals.png`` (𝒯 − 𝒴 θ_LS on the non-overlapping windows) in ``out_dir``."""
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    H, R = estimate.history, estimate.residuals
    name = estimate.default_estimator
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    if H["t"].size:
        ax1.plot(H["t"], H["m_ls"], label=f"batch LS ({name})")
        if np.any(np.isfinite(H["m_icl"])):
            ax1.plot(H["t"], H["m_icl"], label=f"ICL replay ({name})", alpha=0.8)
        m = estimate.mass
        if m.identifiable and math.isfinite(m.std_kg):
            ax1.axhspan(
                m.kg - 2 * m.std_kg,
                m.kg + 2 * m.std_kg,
                color="C0",
                alpha=0.15,
                label="final LS ± 2σ",
            )
        finite = H["m_ls"][np.isfinite(H["m_ls"])]
        if finite.size:
            mid, spread = float(np.median(finite)), float(np.ptp(finite[finite.size // 2 :]))
            pad = max(5 * spread, 0.05 * abs(mid), 1e-3)
            ax1.set_ylim(mid - pad, mid + pad)
        ax2.semilogy(H["t"], np.clip(H["lambda_min"], 1e-12, None))
    if estimate.excitation_time is not None:
        ax2.axvline(estimate.excitation_time, color="k", ls=":", label="excitation")
        ax2.legend()
    ax2.axhline(estimate.gains.policy.lambda_stop, color="C3", ls="--", lw=0.8)
    ax1.set(ylabel="regolith mass [kg]", title="mass estimate over the log")
    ax1.grid(alpha=0.3)
    ax1.legend()
    ax2.set(xlabel="log time [s]", ylabel=r"$\lambda_{min}\{\Sigma w\,\mathcal{Y}^T\mathcal{Y}\}$")
    ax2.grid(alpha=0.3)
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
