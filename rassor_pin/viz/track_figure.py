"""The figure of ``estimate --track``: the regolith mass over a log, with its ±2σ band and
the change points."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..estimation.track import MassTrack

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["save_track_figure", "track_figure"]


def track_figure(track: MassTrack, truth: tuple[np.ndarray, np.ndarray] | None = None) -> Figure:
    """m̂_reg(t) [kg] with ±2σ, a vertical line at each change, optionally the truth (t, kg)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.5), layout="constrained")
    ax = fig.subplots()
    ok = np.isfinite(track.kg)
    ax.fill_between(
        track.t,
        np.where(ok, track.kg - 2 * track.std_kg, np.nan),
        np.where(ok, track.kg + 2 * track.std_kg, np.nan),
        color="C0",
        alpha=0.25,
        lw=0,
        label="±2σ",
    )
    ax.plot(track.t, track.kg, color="C0", lw=1.2, label="online estimate (physical, segmented)")
    if truth is not None:
        ax.plot(truth[0], truth[1], "k--", lw=1.0, label="true mass")
    method = "flagged" if track.flagged else "detected"
    for i, tc in enumerate(track.changes_s):
        ax.axvline(tc, color="C3", ls=":", lw=1.0, label=f"change ({method})" if i == 0 else None)
    for trip in track.trips:
        ax.annotate(
            f"trip {trip.trip}: {trip.dumped_kg:.3f} kg",
            (trip.t_dump_s, float(np.nanmax(track.kg)) if ok.any() else 0.0),
            textcoords="offset points",
            xytext=(4, -12),
            fontsize=8,
            color="C3",
        )
    ax.set(xlabel="time [s]", ylabel="regolith mass [kg]", xlim=(0, max(track.t[-1], 1e-9)))
    ax.set_title("regolith mass through the log (changes start new segments)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig


def save_track_figure(track: MassTrack, out_dir: str | Path) -> list[Path]:
    """``mass_track.png`` in ``out_dir``."""
    path = Path(out_dir) / "mass_track.png"
    track_figure(track).savefig(path, dpi=110)
    return [path]
