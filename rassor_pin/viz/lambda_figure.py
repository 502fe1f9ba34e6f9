"""Fig. 6: λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ} of the history stack, and the λ_min panel of the log figures.

The freezing threshold ``lambda_stop`` is drawn only for a policy that freezes the stack
(``policy.freezes``, the paper's); the cumulative policy never freezes, so its λ_min is shown
alone. The axis carries the stack's unit (:func:`~rassor_pin.viz.figure_tools.stack_unit`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .figure_tools import new_figure, stack_unit, time_axis

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..sim.simulation import SimulationResult

__all__ = ["LAMBDA_ZERO_REL", "lambda_panel", "plot_lambda_min"]

LAMBDA_ZERO_REL = 1e-15
"""λ_min at or below this fraction of the panel's scale (the threshold, else the largest
λ_min) is drawn as zero: the roundoff of an empty or rank-deficient Σ (measured ≤ 2e-16 in
magnitude; the first real values are ~1e-11)."""


def lambda_panel(
    a: Axes,
    t: np.ndarray,
    lam: np.ndarray,
    *,
    threshold: float | None,
    excitation_time: float | None,
    p: int,
    unit: str,
) -> None:
    """λ_min(t) on a log axis into ``a``: the rank-deficient start shaded (not a line from the
    bottom edge), and, when ``threshold`` is given, the freezing threshold and the time the
    stack froze, labelled with their values.

    Args:
        a: The axes.
        t: Times [s]. lam: λ_min at those times (in ``unit``).
        threshold: The freezing threshold (``None``: a policy that never freezes).
        excitation_time: When λ_min reached the threshold [s], or ``None``.
        p: Columns of the stack (for the "rank < p" label).
        unit: The stack's unit, for the y label.
    """
    t = np.asarray(t, dtype=float)
    lam = np.asarray(lam, dtype=float)
    finite = lam[np.isfinite(lam)]
    scale = threshold if threshold is not None else (float(finite.max()) if finite.size else 1.0)
    zero = ~(lam > LAMBDA_ZERO_REL * max(scale, 1e-300))
    if (~zero).any():
        a.semilogy(t, np.where(zero, np.nan, lam), color="C0", label=r"$\lambda_{min}$")
    if zero.any() and t.size:
        first = int(np.argmax(~zero)) if (~zero).any() else t.size - 1
        a.axvspan(
            float(t[0]), float(t[first]), color="0.85", label=rf"$\lambda_{{min}} = 0$ (rank < {p})"
        )
    if threshold is not None:
        a.axhline(threshold, color="C3", ls="--", lw=1, label=f"freezing threshold {threshold:g}")
        if excitation_time is not None:
            a.axvline(
                excitation_time,
                color="k",
                ls=":",
                lw=1,
                label=f"stack frozen at {excitation_time:.2f} s",
            )
    shown = lam[~zero & np.isfinite(lam)]
    if shown.size:
        lo, hi = float(shown.min()), float(shown.max())
        if threshold is not None:
            lo, hi = min(lo, threshold), max(hi, threshold)
        a.set_ylim(lo / 3, 3 * hi)
    a.set_ylabel(rf"$\lambda_{{min}}$ [{unit}]")
    a.legend(loc="lower right", fontsize=8)
    a.grid(alpha=0.3)


def plot_lambda_min(result: SimulationResult) -> Figure:
    """Fig. 6: λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ} of the history stack over the run, in the stack's unit; the
    freezing threshold only for a policy that freezes."""
    fig, ax = new_figure(1, 1, (7.5, 4.2))
    a = ax[0, 0]
    policy = result.gains.policy
    freezes = bool(policy.freezes)
    unit = stack_unit(result.param.units, result.robot.joint_units)
    lambda_panel(
        a,
        result.t_lambda,
        result.lambda_min,
        threshold=float(policy.lambda_stop) if freezes else None,
        excitation_time=result.excitation_time if freezes else None,
        p=result.param.n,
        unit=unit,
    )
    how = "freezes at the threshold" if freezes else "never freezes"
    a.set_title(
        r"Fig. 6: $\lambda_{min}\{\sum w_i\,\mathcal{Y}_i^T\mathcal{Y}_i\}$"
        f" (policy {policy.name!r}: {how})"
    )
    time_axis(a, result.t_lambda if result.t_lambda.size else result.t)
    return fig
