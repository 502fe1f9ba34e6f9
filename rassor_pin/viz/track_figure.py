"""The figure of ``estimate --track``: each payload link's mass through a log with ±2σ, its
change points and trips (:func:`~rassor_pin.viz.mass_figures.mass_panel`).

Reads a mass track by attribute name: ``t`` [s] (m,), ``kg`` and ``std_kg`` [kg] ((m, P), or
(m,) for one link), ``change`` ((m, P) bool: a new segment starts there), ``links`` (default
one called ``regolith``), ``trips`` (``link``, ``trip``, ``t_dump_s``, ``dumped_kg``) and
optionally ``flagged`` (whether the log's excavation flags were used).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["save_track_figure", "track_figure"]


def track_figure(
    track: Any, truth: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None
) -> Figure:
    """Per payload link, m̂(t) [kg] with ±2σ, a dotted line at each change, the trips, and
    optionally the true mass (``truth[link] = (t, kg)``)."""
    from .figure_tools import new_figure, time_axis
    from .mass_figures import mass_panel

    t = np.asarray(track.t, dtype=float)
    links = tuple(getattr(track, "links", None) or ("regolith",))
    P = len(links)
    kg, sd = (
        np.asarray(getattr(track, n), dtype=float).reshape(t.size, P) for n in ("kg", "std_kg")
    )
    change = np.asarray(track.change, dtype=bool).reshape(t.size, P)
    method = "flagged" if getattr(track, "flagged", False) else "detected"
    fig, ax = new_figure(P, 1, (9.5, 1.3 + 3.0 * P), sharex=True)
    for k, link in enumerate(links):
        trips = [
            tr
            for tr in getattr(track, "trips", ())
            if P == 1 or getattr(tr, "link", "") in (link, "")
        ]
        mass_panel(
            ax[k, 0],
            t,
            kg[:, k],
            sd[:, k],
            label="online estimate (physical, segmented)",
            link=link,
            truth=None if truth is None else truth.get(link),
            changes=t[change[:, k]],
            change_label=f"change ({method})",
            trips=trips,
        )
    ax[0, 0].set_title("payload mass through the log (changes start new segments)")
    time_axis(ax[-1, 0], t)
    return fig


def save_track_figure(track: Any, out_dir: str | Path) -> list[Path]:
    """``mass_track.png`` in ``out_dir``; its path in a list."""
    path = Path(out_dir) / "mass_track.png"
    track_figure(track).savefig(path, dpi=110)
    return [path]
