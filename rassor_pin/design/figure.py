"""The design's figure: the trajectory against its limits, and the predicted σ(t).

Each panel is scaled to its signal: a limit beyond the view is named in the corner rather than
drawn (±80 N·m limits do not flatten a 5 N·m torque). Rates and torques are a percentage of
their limits, bands the deviation from their centre (allowed width shaded); values below
:data:`ROUNDOFF_FLOOR` of a panel's largest (a velocity of 1e-17 at a reversal) are drawn as 0.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..model.robot import RobotModel
from .response import urdf_torque

__all__ = ["PLOT_SAMPLES", "ROUNDOFF_FLOOR", "write_design_figure"]

ROUNDOFF_FLOOR = 1e-9
"""|x| below this fraction of a panel's largest |x| is drawn as 0."""
PLOT_SAMPLES = 2000
"""Samples of the trajectory drawn."""
VIEW_PAD = 0.08
"""Margin of a panel's view beyond its data, as a fraction of the data's span."""


def _limit_lines(ax: Any, values: np.ndarray, limits: list[tuple[float, str]], label: str) -> None:
    """Scale ``ax`` to ``values``; lines at the limits (value, colour) inside the view, the
    others named in the corner."""
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    pad = VIEW_PAD * max(hi - lo, 1e-12 * max(abs(hi), 1.0), 1e-9)
    ax.set_ylim(lo - pad, hi + pad)
    outside = sorted({v for v, _ in limits if math.isfinite(v) and not lo - pad <= v <= hi + pad})
    for v, color in limits:
        if lo - pad <= v <= hi + pad:
            ax.axhline(v, color=color, lw=0.8, ls="--")
    if outside:
        shown = ", ".join(f"{v:.3g}" for v in sorted(outside, key=abs)[:3])
        text = f"{label} at {shown}{' …' if len(outside) > 3 else ''}: off scale"
        kw = {"ha": "right", "va": "bottom", "fontsize": 7, "color": "0.3"}
        ax.text(0.99, 0.02, text, transform=ax.transAxes, **kw)


def _positions(ax: Any, t: np.ndarray, q: np.ndarray, robot: RobotModel, result: Any) -> None:
    """Each joint about its offset (the offsets in the legend), its limits where in view."""
    deg = np.array([180.0 / math.pi if u == "rad" else 1.0 for u in robot.joint_units])
    offsets, lim = result.series.offsets, result.limits
    dev, bounds = (q - offsets) * deg, []
    for i, name in enumerate(robot.joint_names):
        unit = "°" if robot.joint_units[i] == "rad" else " m"
        (line,) = ax.plot(t, dev[:, i], label=f"{name} (offset {offsets[i] * deg[i]:.4g}{unit})")
        c = line.get_color()
        bounds += [((v - offsets[i]) * deg[i], c) for v in (lim.lower[i], lim.upper[i])]
    _limit_lines(ax, dev, bounds, "position limits")
    unit = "deg" if all(u == "rad" for u in robot.joint_units) else "deg or m"
    ax.set(title="joint positions q_d(t) − offset", ylabel=f"[{unit}]")


def _bands(ax: Any, t: np.ndarray, q: np.ndarray, limits: Any) -> None:
    for b in limits.bands:
        (line,) = ax.plot(t, np.degrees(b.values(q) - b.center), label=b.name)
        h = math.degrees(b.half_width)
        ax.axhspan(-h, h, color=line.get_color(), alpha=0.12, zorder=0)
        for v in (h, -h):
            ax.axhline(v, color=line.get_color(), lw=0.8, ls="--")
    widths = [math.degrees(b.half_width) for b in limits.bands]
    ax.set_ylim(-1.15 * max(widths), 1.15 * max(widths))
    ax.set(title="bands: deviation from centre (shaded: allowed)", ylabel="[deg]")


def _percent(
    ax: Any, t: np.ndarray, x: np.ndarray, lim: np.ndarray, names: tuple[str, ...], title: str
) -> None:
    pct = 100.0 * x / np.where(np.isfinite(lim), lim, np.inf)
    pct = np.where(np.abs(pct) < ROUNDOFF_FLOOR * np.nanmax(np.abs(pct)), 0.0, pct)
    for i, name in enumerate(names):
        if math.isfinite(lim[i]):
            ax.plot(t, pct[:, i], label=name)
    _limit_lines(ax, pct, [(100.0, "k"), (-100.0, "k")], "limits")
    ax.set(title=title, ylabel="[% of limit]")


def write_design_figure(path: str | Path, result: Any, robot: RobotModel) -> None:
    """Draw ``result`` (a :class:`~rassor_pin.design.pipeline.DesignResult`) of ``robot``
    into a PNG at ``path`` (matplotlib's Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.linspace(0.0, max(result.settings.horizon, result.series.period), PLOT_SAMPLES)
    q, dq, ddq = result.trajectory.evaluate(t)
    lim, names, ex = result.limits, robot.joint_names, result.excitation
    fig, axes = plt.subplots(2, 3, figsize=(15, 7.5))
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.07, top=0.9, wspace=0.25, hspace=0.3)
    a = axes.ravel()
    _positions(a[0], t, q, robot, result)
    if lim.bands:
        _bands(a[1], t, q, lim)
    else:
        a[1].set_axis_off()
        a[1].text(0.5, 0.5, "no bands on joint combinations", ha="center", va="center")
    _percent(a[2], t, dq, lim.speed, names, "joint speed q̇_d")
    _percent(a[3], t, ddq, lim.accel, names, "joint acceleration q̈_d")
    tau = urdf_torque(robot, q, dq, ddq)
    _percent(a[4], t, tau, lim.effort, names, "torque of the URDF's model along q_d")
    for k, link in enumerate(ex.links):
        ok = np.isfinite(ex.sigma[:, k]) & (ex.sigma[:, k] > 0)
        a[5].semilogy(ex.t[ok], ex.sigma[ok, k], label=link)
    a[5].set(title="predicted σ of the payload masses", ylabel="[kg per N·m of torque noise]")
    from matplotlib.ticker import FuncFormatter

    for axis in (a[5].yaxis.set_major_formatter, a[5].yaxis.set_minor_formatter):
        axis(FuncFormatter(lambda v, _: f"{v:g}"))  # 2, 3, 4 … not 2×10⁰ on a short log axis
    for ax in a:
        if ax.axison:
            ax.set(xlabel="t [s]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(
        f"{robot.name}: exciting trajectory, ω0 = {result.series.omega:.3g} rad/s, "
        f"{result.series.harmonics} cosines per joint"
    )
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)
