"""The figure of ``estimate --track``: each payload link's mass through a log, with its ±2σ
band, its change points and trips.

Written against the shape of a mass track (attributes read by name): ``t`` [s] (m,), ``kg``
and ``std_kg`` [kg] ((m, P), or (m,) for one link), ``change`` ((m, P) bool: a new segment
starts at that reading), ``links`` (P names; default one called ``regolith``), ``trips``
(each with ``link``, ``trip``, ``t_dump_s``, ``dumped_kg``) and optionally ``flagged``
(whether the log's excavation flags were used).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["save_track_figure", "track_figure"]


def _columns(track: Any, name: str, n: int, P: int) -> np.ndarray:
    return np.asarray(getattr(track, name), dtype=float).reshape(n, P)


def track_figure(
    track: Any, truth: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None
) -> Figure:
    """Per payload link, m̂(t) [kg] with ±2σ, a dotted line at each change, the trips, and
    optionally the true mass (``truth[link] = (t, kg)``)."""
    from .figure_tools import new_figure, time_axis

    t = np.asarray(track.t, dtype=float)
    links = tuple(getattr(track, "links", None) or ("regolith",))
    P = len(links)
    kg, sd = _columns(track, "kg", t.size, P), _columns(track, "std_kg", t.size, P)
    change = np.asarray(track.change, dtype=bool).reshape(t.size, P)
    method = "flagged" if getattr(track, "flagged", False) else "detected"
    fig, ax = new_figure(P, 1, (9.5, 1.3 + 3.0 * P), sharex=True)
    for k, link in enumerate(links):
        a = ax[k, 0]
        ok = np.isfinite(kg[:, k])
        a.fill_between(
            t,
            np.where(ok, kg[:, k] - 2 * sd[:, k], np.nan),
            np.where(ok, kg[:, k] + 2 * sd[:, k], np.nan),
            color="C0",
            alpha=0.25,
            lw=0,
            label="±2σ",
        )
        a.plot(t, kg[:, k], color="C0", lw=1.2, label="online estimate (physical, segmented)")
        if truth is not None and link in truth:
            a.plot(*truth[link], "k--", lw=1.0, label="true mass")
        for i, tc in enumerate(t[change[:, k]]):
            a.axvline(
                tc, color="C3", ls=":", lw=1.0, label=f"change ({method})" if i == 0 else None
            )
        _trips(a, track, link, P)
        a.set(ylabel=f"mass of {link!r} [kg]")
        a.grid(alpha=0.3)
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax[0, 0].set_title("payload mass through the log (changes start new segments)")
    time_axis(ax[-1, 0], t)
    return fig


def _trips(a: Axes, track: Any, link: str, P: int) -> None:
    for trip in getattr(track, "trips", ()):
        if getattr(trip, "link", "") in (link, "") or P == 1:
            a.annotate(
                f"trip {trip.trip}: {trip.dumped_kg:.3f} kg",
                (trip.t_dump_s, 0.95),
                xycoords=("data", "axes fraction"),
                textcoords="offset points",
                xytext=(4, -10),
                fontsize=8,
                color="C3",
            )


def save_track_figure(track: Any, out_dir: str | Path) -> list[Path]:
    """``mass_track.png`` in ``out_dir``; returns its path in a list."""
    path = Path(out_dir) / "mass_track.png"
    track_figure(track).savefig(path, dpi=110)
    return [path]
