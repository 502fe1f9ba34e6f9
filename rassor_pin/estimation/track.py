"""The mass through a log of dig–haul–dump cycles: the online tracker replayed on a log.

:func:`track_log` feeds a recorded log to :class:`~rassor_pin.estimation.online.MassTracker`
sample by sample, exactly as the controller would have online (so the track is causal: each
reading uses the data up to its time), with the log's ``excavating`` flags when it has them
(then a new segment starts when each flagged interval ends) or change detection otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.icl import StackPolicy
from ..model.loading import RobotModel
from .log import SampledLog
from .online import MassTracker, TrackerSettings, Trip

__all__ = ["READING_PERIOD_S", "MassTrack", "track_log"]

READING_PERIOD_S = 0.1
"""Period of the readings in the track [s] (the tracker answers at any rate; 10 Hz here)."""


@dataclass(frozen=True, eq=False)
class MassTrack:
    """The tracked mass of a log.

    Attributes:
        t: Reading times [s], shape (m,).
        kg: Regolith mass at each reading (NaN while not identifiable) [kg].
        std_kg: Its standard deviation [kg].
        change: Whether a new segment (a change of payload) started at that reading.
        changes_s: Times at which segments started [s].
        trips: The dumps (mass before − mass left after), see
            :func:`~rassor_pin.estimation.online.trips_from_segments`.
        flagged: Whether the log's ``excavating`` flags were used (else: detection).
    """

    t: np.ndarray
    kg: np.ndarray
    std_kg: np.ndarray
    change: np.ndarray
    changes_s: tuple[float, ...]
    trips: tuple[Trip, ...]
    flagged: bool

    def to_dict(self) -> dict[str, object]:
        """The object of ``rassor-pin estimate --track --json``."""
        i = int(np.flatnonzero(np.isfinite(self.kg))[-1]) if np.isfinite(self.kg).any() else -1
        return {
            "m_reg_hat_kg": float(self.kg[i]) if i >= 0 else None,
            "m_reg_std_kg": float(self.std_kg[i]) if i >= 0 else None,
            "changes_s": list(self.changes_s),
            "method": "excavating flags" if self.flagged else "change detection",
            "trips": [trip.to_dict() for trip in self.trips],
        }


def track_log(
    log: SampledLog,
    robot: RobotModel,
    *,
    excavating: np.ndarray | None = None,
    settings: TrackerSettings | None = None,
    policy: StackPolicy | None = None,
) -> MassTrack:
    """Replay the online tracker over the log (one segment after the other).

    Args:
        log: The log (rates used as given; the torque of row k is applied over
            [t_k, t_{k+1})).
        robot: The robot's model (its known constants).
        excavating: Per-row digging/dumping flags (the log's ``excavating`` column), or
            ``None`` to detect changes.
        settings: Tracker tuning.
        policy: Stack policy (reversal filter).
    """
    tr = MassTracker(robot, 1.0 / float(log.dt), settings, policy)
    every = max(1, round(READING_PERIOD_S / float(log.dt)))
    out_t, out_kg, out_std, out_change = [], [], [], []
    n_changes = 0
    for a, b in log.segments:
        if (a, b) != log.segments[0]:
            tr.mark_change(float(log.t[a]))  # a gap: what happened in it is unknown
        for k in range(a, b):
            tau_prev = log.tau[k - 1] if k > a else np.zeros(2)
            flag = None if excavating is None else bool(excavating[k])
            tr.push(float(log.t[k]), log.q[k], log.dq[k], tau_prev, flag)
            if (k - a) % every == every - 1:
                r = tr.mass_estimate()
                out_t.append(float(log.t[k]))
                out_kg.append(r.kg if r.identifiable else math.nan)
                out_std.append(r.std_kg if r.identifiable else math.nan)
                out_change.append(len(tr.changes) > n_changes)
                n_changes = len(tr.changes)
    tr.flush()
    return MassTrack(
        np.array(out_t),
        np.array(out_kg),
        np.array(out_std),
        np.array(out_change, dtype=bool),
        tuple(tr.changes),
        tuple(tr.trips()),
        excavating is not None,
    )
