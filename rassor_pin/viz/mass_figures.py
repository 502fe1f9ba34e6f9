"""Fig. 7 (the payload mass of each link over a run) and the mass figure of a log estimate.

Fig. 7 has one column per payload link. A run whose payload stays put shows, as the paper,
the whole range (on a symmetric-log axis with ticks at 1, 2, 5 × 10ᵏ when it is wide), a
linear zoom on the truth and |error| [g]; on the paper's arm in its θ it draws eq. (17) (the
paper's estimator) beside the default one. A run whose payload changes, or that ran the
online tracker, shows the estimate with its ±2σ band against the true mass, the excavation
intervals and the tracker's changes and trips. The masses are
:func:`rassor_pin.sim.summary.mass_history` (causal).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .figure_tools import new_figure, steady_limits, time_axis
from .lambda_figure import lambda_panel

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..sim.simulation import SimulationResult

__all__ = ["PAPER_MASS_ERROR_G", "estimate_mass_figure", "plot_mass", "plot_online_mass"]

PAPER_MASS_ERROR_G = 4.9
"""The paper's figure of merit: eq. (17)'s RMS error after 7 s [g] (§V)."""


def _payload_changes(result: SimulationResult) -> bool:
    """Whether a payload's true mass moves, or the run has online tracker readings."""
    if result.m_hat_online is not None:
        return True
    m = result.masses_true()
    return bool(m.size and np.ptp(m, axis=0).max() > 0)


def _no_payload(result: SimulationResult) -> Figure:
    fig, ax = new_figure(1, 1, (7.0, 2.5))
    ax[0, 0].text(
        0.5,
        0.5,
        f"{result.robot.name} has no payload link: no mass to show",
        ha="center",
        va="center",
        transform=ax[0, 0].transAxes,
    )
    ax[0, 0].set_axis_off()
    ax[0, 0].set_title("Fig. 7: payload mass")
    return fig


def plot_mass(result: SimulationResult) -> Figure:
    """Fig. 7: the mass estimate m̂(t) [kg] of every payload link against its true mass (see
    the module doc for the two layouts)."""
    if not result.payload_links:
        return _no_payload(result)
    if _payload_changes(result):
        return plot_online_mass(result)
    from ..estimation.estimators import DEFAULT_ESTIMATOR
    from ..sim.summary import mass_history

    links = result.payload_links
    fig, ax = new_figure(3, len(links), (7.0 * len(links), 8.5), sharex=True)
    m_hat = mass_history(result)
    eq17 = _eq17(result)
    for k, link in enumerate(links):
        curves = [(f"{DEFAULT_ESTIMATOR} (default)", m_hat[:, k])]
        if eq17 is not None and link == eq17[0]:
            curves.insert(0, ("eq. (17), the paper's", eq17[1]))
        _constant_column(ax[:, k], result, k, curves)
        ax[0, k].set_title(f"Fig. 7: mass of {link!r}")
    for a in ax[-1]:
        time_axis(a, result.t)
    return fig


def _eq17(result: SimulationResult) -> tuple[str, np.ndarray] | None:
    """(regolith link, eq. (17) along θ̂(t)) on the paper's arm in its θ, else ``None``."""
    paper = result.robot.paper
    if paper is None or result.param.kind != "paper" or paper.regolith_link is None:
        return None
    from ..estimation.paper_estimators import eq17_series

    return paper.regolith_link, eq17_series(result.theta_hat, paper.constants)


def _constant_column(
    ax: np.ndarray, result: SimulationResult, k: int, curves: list[tuple[str, np.ndarray]]
) -> None:
    """The three panels of one link with a constant true mass: symlog, zoom, |error|."""
    full, zoom, err = ax
    t = result.t
    m_true = float(result.masses_true()[0, k])
    for i, (label, m) in enumerate(curves):
        full.plot(t, m, color=f"C{i}", lw=1.0)
        zoom.plot(t, m, color=f"C{i}", lw=1.0, label=label)
        err.semilogy(t, np.abs(m - m_true) * 1000.0, color=f"C{i}", lw=1.0, label=label)
    none = ~np.isfinite(np.array([m for _, m in curves])).any(axis=0)
    if none.any():
        until = float(t[int(np.argmax(~none))]) if (~none).any() else float(t[-1])
        for a in ax:
            a.axvspan(
                float(t[0]), until, color="0.9", label="not identifiable" if a is zoom else None
            )
    for a in (full, zoom):
        a.axhline(
            m_true, color="k", ls="--", lw=1, label=f"true {m_true:g} kg" if a is zoom else None
        )
    log = _symlog(full, np.array([m for _, m in curves]), m_true)
    half = max(0.5, 0.15 * abs(m_true))
    zoom.set_ylim(m_true - half, m_true + half)
    if result.robot.paper is not None and result.param.kind == "paper":
        err.axhline(
            PAPER_MASS_ERROR_G, color="0.4", ls=":", lw=1, label="paper: 4.9 g RMS after 7 s"
        )
    full.set_ylabel(r"$\hat m$ [kg], whole range" + (" (symmetric log)" if log else ""))
    zoom.set_ylabel(r"$\hat m$ [kg], zoom on the truth")
    err.set_ylabel(r"$|\hat m - m|$ [g]")
    for a in (zoom, err):
        a.legend(loc="upper right", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)


def _symlog(a: Axes, masses: np.ndarray, m_true: float) -> bool:
    """The whole range: linear while it stays within ±max(10, 2 m_true) kg, else a
    symmetric-log axis (linear inside that) with plain-number ticks: a few in the linear
    part, 1, 2, 5 × 10ᵏ beyond. Returns whether the axis is symmetric-log."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    linthresh = max(10.0, 2.0 * abs(m_true))
    finite = masses[np.isfinite(masses)]
    lo = min(float(finite.min()) if finite.size else 0.0, m_true, 0.0)
    hi = max(float(finite.max()) if finite.size else 0.0, m_true, 1.0)
    if -linthresh <= lo and hi <= linthresh:
        pad = 0.06 * (hi - lo)
        a.set_ylim(lo - pad, hi + pad)
        return False
    a.set_yscale("symlog", linthresh=linthresh)
    fwd = a.yaxis.get_transform()
    y0, y1 = (float(v) for v in fwd.transform(np.array([lo, hi])))
    pad = 0.06 * (y1 - y0)
    lo, hi = (float(v) for v in fwd.inverted().transform(np.array([y0 - pad, y1 + pad])))
    a.set_ylim(lo, hi)
    a.yaxis.set_major_locator(FixedLocator(symlog_ticks(lo, hi, linthresh)))
    a.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a.yaxis.set_minor_locator(NullLocator())
    return True


def symlog_ticks(lo: float, hi: float, linthresh: float) -> list[float]:
    """Tick values of a symmetric-log axis on [lo, hi]: about five nice values inside
    ±linthresh, then ±1, 2, 5 × 10ᵏ beyond it."""
    from matplotlib.ticker import MaxNLocator

    inner = MaxNLocator(5).tick_values(max(lo, -linthresh), min(hi, linthresh))
    ticks = [float(v) for v in inner if lo <= v <= hi and abs(v) <= linthresh]
    top = max(abs(lo), abs(hi))
    k = math.floor(math.log10(linthresh))
    while 10.0**k <= top:
        for m in (1.0, 2.0, 5.0):
            v = m * 10.0**k
            if v > linthresh * 1.0001:
                ticks += [x for x in (v, -v) if lo <= x <= hi]
        k += 1
    return sorted(set(ticks))


def plot_online_mass(result: SimulationResult) -> Figure:
    """Fig. 7 of a run whose payload changes: per link, m̂(t) [kg] with its ±2σ band (the
    online tracker's σ), the true mass, the excavation intervals (shaded), the tracker's new
    segments (dotted) and its trips."""
    from ..sim.summary import mass_history

    links = result.payload_links
    fig, ax = new_figure(len(links), 1, (9.0, 1.3 + 3.2 * len(links)), sharex=True)
    t = result.t
    m_hat = mass_history(result)
    sd = result.m_std_online
    truth = result.masses_true()
    tracker = result.tracker
    for k, link in enumerate(links):
        a = ax[k, 0]
        if result.excavating is not None and result.excavating[:, k].any():
            a.fill_between(
                t,
                0,
                1,
                where=result.excavating[:, k],
                transform=a.get_xaxis_transform(),
                color="0.88",
                lw=0,
                label="excavating",
            )
        if sd is not None:
            a.fill_between(
                t,
                m_hat[:, k] - 2 * sd[:, k],
                m_hat[:, k] + 2 * sd[:, k],
                color="C1",
                alpha=0.3,
                lw=0,
                label="±2σ",
            )
        who = "online tracker" if tracker is not None else "projected θ̂"
        a.plot(t, m_hat[:, k], color="C1", lw=1.2, label=f"estimate ({who})")
        a.plot(t, truth[:, k], "k--", lw=1.0, label="true mass")
        _tracker_marks(a, tracker, k, link)
        limits, _ = steady_limits(t, np.where(np.isfinite(m_hat[:, k]), m_hat[:, k], truth[:, k]))
        lo = min(float(truth[:, k].min()), *(limits or (np.inf,)))
        hi = max(float(truth[:, k].max()), *(limits or (-np.inf,)))
        pad = 0.08 * max(hi - lo, 0.1)
        a.set_ylim(lo - pad, hi + pad)
        a.set(ylabel=f"mass of {link!r} [kg]")
        a.grid(alpha=0.3)
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax[0, 0].set_title("Fig. 7: payload mass through the changes")
    time_axis(ax[-1, 0], t)
    return fig


def _tracker_marks(a: Axes, tracker: object, k: int, link: str) -> None:
    """The tracker's change times of link k (dotted) and its trips (labelled)."""
    if tracker is None:
        return
    changes = getattr(tracker, "changes", [])
    for i, tc in enumerate(changes[k] if k < len(changes) else []):
        a.axvline(tc, color="C3", ls=":", lw=1.0, label="new segment" if i == 0 else None)
    for trip in tracker.trips():  # type: ignore[attr-defined]
        if getattr(trip, "link", link) in ("", link):
            a.annotate(
                f"trip {trip.trip}: {trip.dumped_kg:.3f} kg",
                (trip.t_dump_s, 0.92),
                xycoords=("data", "axes fraction"),
                xytext=(4, 0),
                textcoords="offset points",
                fontsize=8,
                color="C3",
            )


def estimate_mass_figure(
    t: np.ndarray,
    m_ls: np.ndarray,
    m_icl: np.ndarray | None,
    lambda_min: np.ndarray,
    *,
    links: Sequence[str],
    estimator: str,
    kg: Sequence[float],
    std_kg: Sequence[float],
    threshold: float | None,
    excitation_time: float | None = None,
    p: int = 9,
    unit: str = "units of Σ𝒴ᵀ𝒴",
) -> Figure:
    """The mass figure of a log estimate: one panel per payload link with m̂(t) [kg] of the
    batch least squares and of the ICL replay (NaN where not identifiable) and the final
    estimate's ±2σ band, then λ_min(t) of the stack.

    Args:
        t: Log time of each point [s], (m,).
        m_ls, m_icl: Mass estimates along the log [kg], (m, P) or (m,) for one link;
            ``m_icl`` may be ``None``.
        lambda_min: λ_min of the stack at each point (in ``unit``).
        links: The payload links (P names).
        estimator: Name of the estimator that made ``m_ls`` and ``m_icl``.
        kg, std_kg: Each link's final estimate and its standard deviation [kg] (NaN: no band).
        threshold: The freezing threshold of a policy that freezes, else ``None``.
        excitation_time: When the stack froze [s], or ``None``.
        p: Columns of the stack. unit: The stack's unit.
    """
    t = np.asarray(t, dtype=float)
    P = len(links)
    m_ls = np.asarray(m_ls, dtype=float).reshape(t.size, P)
    icl = None if m_icl is None else np.asarray(m_icl, dtype=float).reshape(t.size, P)
    fig, ax = new_figure(P + 1, 1, (8.0, 2.6 * P + 3.0), sharex=True)
    for k, link in enumerate(links):
        a = ax[k, 0]
        if t.size:
            a.plot(t, m_ls[:, k], color="C0", label=f"batch LS ({estimator})")
            if icl is not None and np.isfinite(icl[:, k]).any():
                a.plot(t, icl[:, k], color="C1", alpha=0.8, label=f"ICL replay ({estimator})")
        _final_band(a, float(kg[k]), float(std_kg[k]))
        _mass_limits(a, m_ls[:, k], float(std_kg[k]))
        a.set(ylabel=f"mass of {link!r} [kg]")
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    ax[0, 0].set_title("mass estimate over the log")
    bottom = ax[P, 0]
    if t.size:
        lambda_panel(
            bottom,
            t,
            lambda_min,
            threshold=threshold,
            excitation_time=excitation_time,
            p=p,
            unit=unit,
        )
    time_axis(bottom, t, "log time [s]")
    return fig


def _final_band(a: Axes, kg: float, std_kg: float) -> None:
    """The final estimate's ±2σ band, labelled with its values."""
    if not (math.isfinite(kg) and math.isfinite(std_kg)):
        return
    two = 2 * std_kg
    a.axhspan(
        kg - two,
        kg + two,
        color="C0",
        alpha=0.2,
        label=f"final {kg:.4f} kg ± {1000 * two:.3g} g (2σ)",
    )
    for edge in (kg - two, kg + two):
        a.axhline(edge, color="C0", lw=0.6, alpha=0.6)


def _mass_limits(a: Axes, m: np.ndarray, std_kg: float) -> None:
    """Y-limits around the settled estimate: the median ± the spread of the second half."""
    finite = m[np.isfinite(m)]
    if not finite.size:
        return
    mid = float(np.median(finite[finite.size // 2 :]))
    spread = float(np.ptp(finite[finite.size // 2 :]))
    band = 2 * std_kg if math.isfinite(std_kg) else 0.0
    pad = max(5 * spread, 3 * band, 0.01 * abs(mid), 1e-3)
    a.set_ylim(mid - pad, mid + pad)
