"""Fig. 7 (each payload link's mass over a run), the mass figure of a log estimate and the
shared panel of a mass through its changes (:func:`mass_panel`, also ``estimate --track``'s).

Fig. 7 has one column per payload link. A run whose payload stays put shows, as the paper,
the whole range (symmetric-log with ticks at 1, 2, 5 × 10ᵏ when wide), a linear zoom on the
truth and |error| [g], with eq. (17) beside the default estimator on the paper's arm in its θ.
A run whose payload changes, or that ran the online tracker, shows the estimate with ±2σ
against the true mass, the excavation intervals and the tracker's changes and trips. The
masses are :func:`rassor_pin.sim.summary.mass_history` (causal).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from . import figure_tools as ft

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..sim.simulation import SimulationResult

__all__ = ["PAPER_MASS_ERROR_G", "estimate_mass_figure", "mass_panel", "plot_mass",
           "plot_online_mass", "symlog_ticks"]  # fmt: skip

PAPER_MASS_ERROR_G = 4.9
"""The paper's figure of merit: eq. (17)'s RMS error after 7 s [g] (§V)."""


def plot_mass(result: SimulationResult) -> Figure:
    """Fig. 7: each payload link's m̂(t) [kg] against its true mass (the module doc's two
    layouts)."""
    m_true = result.masses_true()
    if not result.payload_links:
        fig, ax = ft.new_figure(1, 1, (7.0, 2.5))
        text = f"{result.robot.name} has no payload link: no mass to show"
        ax[0, 0].text(0.5, 0.5, text, ha="center", va="center", transform=ax[0, 0].transAxes)
        ax[0, 0].set_axis_off()
        ax[0, 0].set_title("Fig. 7: payload mass")
        return fig
    if result.m_hat_online is not None or (m_true.size and np.ptp(m_true, axis=0).max() > 0):
        return plot_online_mass(result)
    from ..estimation.estimators import DEFAULT_ESTIMATOR
    from ..sim.summary import mass_history

    links, paper = result.payload_links, result.robot.paper
    eq17_link = None
    if paper is not None and result.param.kind == "paper" and paper.regolith_link is not None:
        from ..estimation.paper_estimators import eq17_series

        eq17_link, eq17 = paper.regolith_link, eq17_series(result.theta_hat, paper.constants)
    fig, ax = ft.new_figure(3, len(links), (7.0 * len(links), 8.5), sharex=True)
    m_hat = mass_history(result)
    for k, link in enumerate(links):
        curves = [(f"{DEFAULT_ESTIMATOR} (default)", m_hat[:, k])]
        if link == eq17_link:
            curves.insert(0, ("eq. (17), the paper's", eq17))
        _constant_column(ax[:, k], result.t, float(m_true[0, k]), curves, eq17_link is not None)
        ax[0, k].set_title(f"Fig. 7: mass of {link!r}")
    for a in ax[-1]:
        ft.time_axis(a, result.t)
    return fig


def _constant_column(
    ax: np.ndarray, t: np.ndarray, m_true: float, curves: list[tuple[str, np.ndarray]],
    paper: bool,
) -> None:  # fmt: skip
    """The three panels of one link with a constant true mass: whole range, zoom, |error|."""
    full, zoom, err = ax
    masses = np.array([m for _, m in curves])
    for i, (label, m) in enumerate(curves):
        full.plot(t, m, color=f"C{i}", lw=1.0)
        zoom.plot(t, m, color=f"C{i}", lw=1.0, label=label)
        err.semilogy(t, np.abs(m - m_true) * 1000.0, color=f"C{i}", lw=1.0, label=label)
    none = ~np.isfinite(masses).any(axis=0)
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
    log = _symlog(full, masses, m_true)
    half = max(0.5, 0.15 * abs(m_true))
    zoom.set_ylim(m_true - half, m_true + half)
    if paper:
        label = f"paper: {PAPER_MASS_ERROR_G:g} g RMS after 7 s"
        err.axhline(PAPER_MASS_ERROR_G, color="0.4", ls=":", lw=1, label=label)
    ft.finish(full, r"$\hat m$ [kg], whole range" + (" (symmetric log)" if log else ""), None)
    ft.finish(zoom, r"$\hat m$ [kg], zoom on the truth")
    ft.finish(err, r"$|\hat m - m|$ [g]")


def _symlog(a: Axes, masses: np.ndarray, m_true: float) -> bool:
    """The whole range: linear within ±max(10, 2 m_true) kg, else symmetric-log (linear
    inside that) with plain-number ticks (:func:`symlog_ticks`). Whether it is symlog."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    linthresh = max(10.0, 2.0 * abs(m_true))
    finite = masses[np.isfinite(masses)]
    lo = min(float(finite.min()) if finite.size else 0.0, m_true, 0.0)
    hi = max(float(finite.max()) if finite.size else 0.0, m_true, 1.0)
    if -linthresh <= lo and hi <= linthresh:
        a.set_ylim(lo - 0.06 * (hi - lo), hi + 0.06 * (hi - lo))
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
    """Ticks of a symmetric-log axis on [lo, hi]: about five nice values inside ±linthresh,
    then ±1, 2, 5 × 10ᵏ beyond it."""
    from matplotlib.ticker import MaxNLocator

    inner = MaxNLocator(5).tick_values(max(lo, -linthresh), min(hi, linthresh))
    ticks = [float(v) for v in inner if lo <= v <= hi and abs(v) <= linthresh]
    k = math.floor(math.log10(linthresh))
    while 10.0**k <= max(abs(lo), abs(hi)):
        for v in (1.0 * 10.0**k, 2.0 * 10.0**k, 5.0 * 10.0**k):
            if v > linthresh * 1.0001:
                ticks += [x for x in (v, -v) if lo <= x <= hi]
        k += 1
    return sorted(set(ticks))


def mass_panel(
    a: Axes,
    t: np.ndarray,
    kg: np.ndarray,
    std_kg: np.ndarray | None,
    *,
    label: str,
    link: str,
    truth: tuple[np.ndarray, np.ndarray] | None = None,
    excavating: np.ndarray | None = None,
    changes: Iterable[float] = (),
    change_label: str = "new segment",
    trips: Iterable[Any] = (),
) -> None:
    """One link's mass through its changes: m̂(t) [kg] with ±2σ, the true mass ``truth`` =
    (t, kg), the excavation intervals (shaded), the change times (dotted) and the ``trips``
    (``trip``, ``t_dump_s``, ``dumped_kg``); scaled to the steady estimate and the truth."""
    if excavating is not None and excavating.any():
        a.fill_between(t, 0, 1, where=excavating, transform=a.get_xaxis_transform(),
                       color="0.88", lw=0, label="excavating")  # fmt: skip
    if std_kg is not None:
        ok = np.isfinite(kg)
        low, high = (np.where(ok, kg + s * 2 * std_kg, np.nan) for s in (-1, 1))
        a.fill_between(t, low, high, color="C1", alpha=0.3, lw=0, label="±2σ")
    a.plot(t, kg, color="C1", lw=1.2, label=label)
    if truth is not None:
        a.plot(*truth, "k--", lw=1.0, label="true mass")
    for i, tc in enumerate(changes):
        a.axvline(tc, color="C3", ls=":", lw=1.0, label=change_label if i == 0 else None)
    span = float(t[-1] - t[0]) if len(t) > 1 else 1.0
    for trip in trips:
        late = trip.t_dump_s > t[-1] - 0.25 * span  # label to the left of the line, not clipped
        a.annotate(f"trip {trip.trip}: {trip.dumped_kg:.3f} kg", (trip.t_dump_s, 0.95),
                   xycoords=("data", "axes fraction"), xytext=(-4 if late else 4, -10),
                   textcoords="offset points", ha="right" if late else "left",
                   fontsize=8, color="C3", bbox=ft.LABEL_BOX)  # fmt: skip
    limits, full = ft.steady_limits(t, kg)
    lo, hi = limits or full
    if truth is not None and np.isfinite(truth[1]).any():
        lo, hi = min(lo, float(np.nanmin(truth[1]))), max(hi, float(np.nanmax(truth[1])))
    pad = 0.08 * max(hi - lo, 0.1)
    a.set_ylim(lo - pad, hi + pad)
    if limits is not None:
        ft.annotate_clipped(a, t, kg, (lo - pad, hi + pad), "kg", "C1")
    ft.finish(a, f"mass of {link!r} [kg]", "outside")


def plot_online_mass(result: SimulationResult) -> Figure:
    """Fig. 7 of a run whose payload changes: per link :func:`mass_panel` with the online
    tracker's σ, its new segments and its trips."""
    from ..sim.summary import mass_history

    links, t, tracker = result.payload_links, result.t, result.tracker
    fig, ax = ft.new_figure(len(links), 1, (9.0, 1.3 + 3.2 * len(links)), sharex=True)
    m_hat, sd, truth = mass_history(result), result.m_std_online, result.masses_true()
    changes = getattr(tracker, "changes", [])
    trips = tracker.trips() if tracker is not None else []
    who = "online tracker" if tracker is not None else "projected θ̂"
    for k, link in enumerate(links):
        mass_panel(
            ax[k, 0],
            t,
            m_hat[:, k],
            None if sd is None else sd[:, k],
            label=f"estimate ({who})",
            link=link,
            truth=(t, truth[:, k]),
            excavating=None if result.excavating is None else result.excavating[:, k],
            changes=changes[k] if k < len(changes) else (),
            trips=[tr for tr in trips if getattr(tr, "link", link) in ("", link)],
        )
    ax[0, 0].set_title("Fig. 7: payload mass through the changes")
    ft.time_axis(ax[-1, 0], t)
    return fig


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
    """The mass figure of a log estimate: per payload link m̂(t) [kg] of the batch least
    squares and of the ICL replay (``m_ls``, ``m_icl``: (m, P), or (m,) for one link; NaN
    where not identifiable) with the final estimate ``kg`` ± 2 ``std_kg`` shaded, then
    λ_min(t) of the stack (:func:`~rassor_pin.viz.figure_tools.lambda_panel`)."""
    t = np.asarray(t, dtype=float)
    P = len(links)
    m_ls = np.asarray(m_ls, dtype=float).reshape(t.size, P)
    icl = None if m_icl is None else np.asarray(m_icl, dtype=float).reshape(t.size, P)
    fig, ax = ft.new_figure(P + 1, 1, (8.0, 2.6 * P + 3.0), sharex=True)
    for k, link in enumerate(links):
        a, m, sd = ax[k, 0], float(kg[k]), float(std_kg[k])
        if t.size:
            a.plot(t, m_ls[:, k], color="C0", label=f"batch LS ({estimator})")
            if icl is not None and np.isfinite(icl[:, k]).any():
                a.plot(t, icl[:, k], color="C1", alpha=0.8, label=f"ICL replay ({estimator})")
        if math.isfinite(m) and math.isfinite(sd):
            two = f"{2000 * sd:.3g} g" if 2 * sd < 1.0 else f"{2 * sd:.3g} kg"
            label = f"final {m:.4f} kg ± {two} (2σ)"
            a.axhspan(m - 2 * sd, m + 2 * sd, color="C0", alpha=0.2, label=label)
            for edge in (m - 2 * sd, m + 2 * sd):
                a.axhline(edge, color="C0", lw=0.6, alpha=0.6)
        finite = m_ls[:, k][np.isfinite(m_ls[:, k])]
        if finite.size:  # around the settled estimate: the median ± the second half's spread
            late = finite[finite.size // 2 :]
            mid, band = float(np.median(late)), 2 * sd if math.isfinite(sd) else 0.0
            pad = max(5 * float(np.ptp(late)), 3 * band, 0.01 * abs(mid), 1e-3)
            a.set_ylim(mid - pad, mid + pad)
        ft.finish(a, f"mass of {link!r} [kg]")
    ax[0, 0].set_title("mass estimate over the log")
    if t.size:
        ft.lambda_panel(
            ax[P, 0],
            t,
            lambda_min,
            threshold=threshold,
            excitation_time=excitation_time,
            p=p,
            unit=unit,
        )
    ft.time_axis(ax[P, 0], t, "log time [s]")
    return fig
