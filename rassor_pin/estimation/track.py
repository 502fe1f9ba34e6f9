"""The masses through a log of dig–haul–dump cycles: the online tracker replayed on a log.

:func:`track_log` feeds a recorded log to :class:`~rassor_pin.estimation.online.MassTracker`
sample by sample, exactly as the controller would have online (so the track is causal: each
reading uses the data up to its time), with the log's ``excavating`` flags when it has them
(then a link's new segment starts when each of its flagged intervals ends) or change detection
otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.icl import StackPolicy
from ..dynamics.parameterization import Parameterization
from ..model.robot import RobotModel
from .log import SampledLog
from .online import MassTracker, TrackerSettings, Trip

__all__ = ["READING_PERIOD_S", "MassTrack", "track_log"]

READING_PERIOD_S = 0.1
"""Period of the readings in the track [s] (the tracker answers at any rate; 10 Hz here)."""


@dataclass(frozen=True, eq=False)
class MassTrack:
    """The tracked masses of a log.

    Attributes:
        links: The payload links, in the columns' order.
        t: Reading times [s], shape (m,).
        kg: Each link's mass at each reading (NaN while not identifiable) [kg], (m, P).
        std_kg: Its standard deviation [kg], (m, P).
        change: Whether a link's new segment (a change of payload) started at that reading.
        changes_s: Per link, the times at which its segments started [s].
        trips: The dumps of every link, by time.
        flagged: Whether the log's ``excavating`` flags were used (else: detection).
    """

    links: tuple[str, ...]
    t: np.ndarray
    kg: np.ndarray
    std_kg: np.ndarray
    change: np.ndarray
    changes_s: tuple[tuple[float, ...], ...]
    trips: tuple[Trip, ...]
    flagged: bool

    def to_dict(self) -> dict[str, object]:
        """The object of ``rassor-pin estimate --track --json``."""
        out: dict[str, object] = {
            "method": "excavating flags" if self.flagged else "change detection",
            "links": {},
            "trips": [trip.to_dict() for trip in self.trips],
        }
        for k, link in enumerate(self.links):
            ok = np.isfinite(self.kg[:, k])
            i = int(np.flatnonzero(ok)[-1]) if ok.any() else -1
            out["links"][link] = {  # type: ignore[index]
                "mass_kg": float(self.kg[i, k]) if i >= 0 else None,
                "std_kg": float(self.std_kg[i, k]) if i >= 0 else None,
                "changes_s": list(self.changes_s[k]),
            }
        if len(self.links) == 1:
            one = out["links"][self.links[0]]  # type: ignore[index]
            out.update(
                m_reg_hat_kg=one["mass_kg"], m_reg_std_kg=one["std_kg"], changes_s=one["changes_s"]
            )
        return out


def track_log(
    log: SampledLog,
    robot: RobotModel,
    *,
    excavating: np.ndarray | None = None,
    settings: TrackerSettings | None = None,
    policy: StackPolicy | None = None,
    parameterization: Parameterization | None = None,
) -> MassTrack:
    """Replay the online tracker over the log (one segment after the other).

    Args:
        log: The log (rates used as given; the torque of row k is applied over
            [t_k, t_{k+1})).
        robot: The robot (its payload links are tracked).
        excavating: Per-row digging/dumping flags, (n,) for every link or (n, P) per link
            (the log's ``excavating`` columns), or ``None`` to detect changes.
        settings: Tracker tuning.
        policy: Stack policy (reversal filter).
        parameterization: θ's columns (the robot's default).
    """
    tr = MassTracker(robot, 1.0 / float(log.dt), settings, policy, parameterization)
    P = len(tr.links)
    flags = (
        None if excavating is None else np.asarray(excavating, dtype=bool).reshape(len(log.t), -1)
    )
    if flags is not None and flags.shape[1] not in (1, P):
        raise ValueError(f"excavating flags for {flags.shape[1]} links; the robot tracks {P}")
    every = max(1, round(READING_PERIOD_S / float(log.dt)))
    out_t: list[float] = []
    out_kg, out_std, out_change = [], [], []
    seen = [0] * P
    zero = np.zeros(robot.nv)
    for a, b in log.segments:
        if (a, b) != log.segments[0]:
            tr.mark_change(float(log.t[a]))  # a gap: what happened in it is unknown
        for k in range(a, b):
            flag = None if flags is None else np.broadcast_to(flags[k], (P,))
            tr.push(float(log.t[k]), log.q[k], log.dq[k], log.tau[k - 1] if k > a else zero, flag)
            if (k - a) % every == every - 1:
                rs = [tr.mass_estimate(link) for link in tr.links]
                out_t.append(float(log.t[k]))
                out_kg.append([r.kg if r.identifiable else math.nan for r in rs])
                out_std.append([r.std_kg if r.identifiable else math.nan for r in rs])
                out_change.append([len(tr.changes[j]) > seen[j] for j in range(P)])
                seen = [len(c) for c in tr.changes]
    tr.flush()
    return MassTrack(
        tr.links,
        np.array(out_t),
        np.array(out_kg).reshape(-1, P),
        np.array(out_std).reshape(-1, P),
        np.array(out_change, dtype=bool).reshape(-1, P),
        tuple(tuple(c) for c in tr.changes),
        tuple(tr.trips()),
        flags is not None,
    )
