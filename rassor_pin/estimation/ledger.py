"""The trip ledger: what a dump carried, only when the data can say it.

A trip is a drop of a link's mass between two consecutive constant-payload segments by more
than max(``min_trip_kg``, 3σ): dumped = mass before − mass left after. It is listed only when
both masses are identified; its σ is that of the difference, with the covariance of the two
estimates (they share the friction and offset estimates, so their errors are correlated).
A trip is ``"uncertain"`` (with the reason), never a plain number among the others, when

* it, or the mass before it, exceeds the drum's capacity (``capacity_kg``; by default the
  volume of the drum's largest cylinder in the URDF filled with regolith of
  :data:`REGOLITH_DENSITY_KG_M3`, else :data:`CAPACITY_FACTOR` × the largest mass seen), or
* its σ exceeds :data:`MAX_REL_STD` of its mass.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..model.robot import RobotModel

__all__ = [
    "CAPACITY_FACTOR",
    "MAX_REL_STD",
    "REGOLITH_DENSITY_KG_M3",
    "Segment",
    "Trip",
    "drum_capacity",
    "trips_from_segments",
]

REGOLITH_DENSITY_KG_M3 = 1900.0
"""Bulk density of densely packed lunar regolith [kg/m³] (the upper end of the 1.5–1.9 g/cm³
measured in Apollo cores), so a full drum is not called over capacity."""
CAPACITY_FACTOR = 2.0
"""Without a drum volume, trips above this many times the largest mass seen are uncertain."""
MAX_REL_STD = 0.05
"""A trip whose σ exceeds this fraction of its mass is uncertain."""


@dataclass
class Segment:
    """One constant-payload segment of one link (its estimate is updated while it is live).

    Attributes:
        t_start: Time from which its data count [s] (the end of the interval before it).
        var: Its variable's id in the information form (-1 once marginalized).
        t_end: When its interval of excavation started [s] (NaN while current).
        kg, std_kg: Its mass and σ (NaN while not identified).
        diff_std: σ of (previous segment's mass − its mass) [kg], from their covariance
            while both are live (kept once the previous one is marginalized).
    """

    t_start: float
    var: int
    t_end: float = math.nan
    kg: float = math.nan
    std_kg: float = math.nan
    diff_std: float = math.nan


@dataclass(frozen=True)
class Trip:
    """One dump of one link: the mass before it minus the mass left after it.

    Attributes:
        status: ``"ok"`` or ``"uncertain"`` (then ``reason`` says why).
    """

    trip: int
    t_dump_s: float
    dumped_kg: float
    std_kg: float
    link: str = ""
    status: str = "ok"
    reason: str = ""

    def to_dict(self) -> dict[str, float | int | str]:
        keys = ("trip", "link", "t_dump_s", "dumped_kg", "std_kg", "status", "reason")
        return {k: getattr(self, k) for k in keys}


def drum_capacity(robot: RobotModel, link: str) -> float | None:
    """The payload's capacity from the URDF [kg]: the largest cylinder among the visual or
    collision shapes of the body that carries it (not of the payload link itself), filled at
    :data:`REGOLITH_DENSITY_KG_M3`; ``None`` without one (or without geometry loaded)."""
    frames = robot.model.frames
    body = robot.payload(link).body
    volumes = [
        math.pi * g.geometry.radius**2 * 2.0 * g.geometry.halfLength
        for gm in (robot.visual_model, robot.collision_model)
        if gm is not None
        for g in gm.geometryObjects
        if g.parentJoint == body
        and frames[g.parentFrame].name != link
        and type(g.geometry).__name__ == "Cylinder"
    ]
    return max(volumes) * REGOLITH_DENSITY_KG_M3 if volumes else None


def trips_from_segments(
    segments: Sequence[Segment],
    min_trip_kg: float,
    link: str = "",
    capacity_kg: float | None = None,
) -> list[Trip]:
    """The trips of one link's segments (module doc), numbered from 1."""
    seen = [s.kg for s in segments if math.isfinite(s.kg)]
    cap = CAPACITY_FACTOR * max(seen) if capacity_kg is None and seen else capacity_kg
    out: list[Trip] = []
    for before, after in itertools.pairwise(segments):
        if not (math.isfinite(before.kg) and math.isfinite(after.kg)):
            continue
        d = before.kg - after.kg
        std = after.diff_std
        if not math.isfinite(std):
            std = math.hypot(before.std_kg, after.std_kg)
        if not d > max(min_trip_kg, 3.0 * std):
            continue
        reason = ""
        if cap is not None and max(d, before.kg) > cap:
            reason = f"{max(d, before.kg):.3g} kg is above the drum's capacity {cap:.3g} kg"
        elif std > MAX_REL_STD * d:
            reason = f"σ = {std:.3g} kg is above {MAX_REL_STD:.0%} of the trip"
        status = "uncertain" if reason else "ok"
        out.append(Trip(len(out) + 1, after.t_start, d, std, link, status, reason))
    return out
