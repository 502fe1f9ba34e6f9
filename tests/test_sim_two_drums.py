"""Dig, haul, dump with both drums of rassor_full: per-link payload schedules and excavation
intervals (different for each drum), the online tracker told the intervals, its mass per drum
after each interval and its trips per drum."""

from __future__ import annotations

import numpy as np
import pytest
from test_sim_robots import exciting_trajectory

from rassor_pin.model.loading import load_model
from rassor_pin.sim.scenario import run_scenario
from rassor_pin.sim.scenario_parse import parse_scenario

LINKS = ("front_regolith", "rear_regolith")
SCHEDULES = {
    "front_regolith": [[0.0, 0.0], [2.0, 0.0], [3.0, 2.5], [8.0, 2.5], [9.0, 0.3],
                       [14.0, 0.3], [15.0, 1.8], [18.0, 1.8], [18.8, 0.1]],
    "rear_regolith": [[0.0, 1.0], [5.0, 1.0], [6.0, 3.2], [11.0, 3.2], [12.0, 0.4],
                      [14.6, 0.4], [15.6, 2.9], [17.8, 2.9], [18.6, 0.6]],
}  # fmt: skip
"""Each drum's regolith mass [kg] over time: the front one digs 2.5 kg, dumps to 0.3, digs
to 1.8 and dumps to 0.1; the rear one digs from 1.0 to 3.2, dumps to 0.4, digs to 2.9 and
dumps to 0.6 — one drum at a time first, then both at once (overlapping intervals)."""
INTERVALS = {
    "front_regolith": [[2.0, 3.0], [8.0, 9.0], [14.0, 15.0], [18.0, 18.8]],
    "rear_regolith": [[5.0, 6.0], [11.0, 12.0], [14.6, 15.6], [17.8, 18.6]],
}
"""When each drum digs or dumps [s] (its mass changes only then)."""
TORQUES = {
    "front_regolith": {"arm_torque": [1.5, 2.0], "drum_torque": [-3.0, 3.0], "seed": 1},
    "rear_regolith": {"arm_torque": [-1.0, 1.5], "drum_torque": [2.0, 2.5], "seed": 2},
}
"""The unmodelled excavation torques [N·m] (mean, std) on each drum's arm and drum joints."""
DURATION_S = 21.5
MASS_TOL_KG = 0.03
"""Each drum's tracked mass [kg] from RECOVERY_S after each of its intervals until its next
one (noise-free; the excavation torques act only inside the intervals): measured 0.2 g
(front) and 2.4 g (rear), within 30 g 0.7 s after each interval."""
RECOVERY_S = 2.0
TRIP_RTOL = 0.01
"""Each trip's dumped mass, relative to the true one (measured 3e-6)."""


def _settled(t: np.ndarray, link: str) -> np.ndarray:
    """The samples at which a drum is not digging or dumping and its last interval (or the
    start) is RECOVERY_S behind."""
    ok = t >= RECOVERY_S
    for a, b in INTERVALS[link]:
        ok &= ~((t >= a) & (t < b + RECOVERY_S))
    return ok


def _dumps(link: str) -> list[tuple[float, float]]:
    """A drum's true dumps: (end of the interval [s], mass dumped [kg]) of each interval in
    which its schedule falls (interval i runs from schedule point 2i + 1 to 2i + 2)."""
    pts, out = SCHEDULES[link], []
    for i, (a, b) in enumerate(INTERVALS[link]):
        (t0, m0), (t1, m1) = pts[2 * i + 1], pts[2 * i + 2]
        assert (t0, t1) == (a, b), "the schedule changes only inside the intervals"
        if m1 < m0:
            out.append((b, m0 - m1))
    return out


@pytest.fixture(scope="module")
def run():  # type: ignore[no-untyped-def]
    robot = load_model("rassor_full.urdf", with_geometry=False)
    traj = exciting_trajectory(robot)
    data = {
        "robot": {"urdf": "rassor_full.urdf", "payload_links": list(LINKS)},
        "trajectory": traj.to_dict(),
        "run": {"duration": DURATION_S},
        "payload": {link: {"schedule": SCHEDULES[link]} for link in LINKS},
        "excavation": {link: {"intervals": INTERVALS[link], **TORQUES[link]} for link in LINKS},
        "tracker": {"flags": True},
    }
    sc = parse_scenario(data)
    assert sc.tracker_settings() is not None and sc.tracker.flags
    return run_scenario(sc)


def test_the_plant_follows_each_schedule(run):
    assert run.robot.payload_links == LINKS
    assert run.m_true is not None and run.excavating is not None
    for k, link in enumerate(LINKS):
        pts = np.asarray(SCHEDULES[link])
        np.testing.assert_allclose(run.m_true[:, k], np.interp(run.t, pts[:, 0], pts[:, 1]))
        inside = np.zeros(run.t.size, dtype=bool)
        for a, b in INTERVALS[link]:
            inside |= (run.t >= a) & (run.t < b)
        np.testing.assert_array_equal(run.excavating[:, k], inside)


def test_each_drum_is_tracked_after_each_interval(run):
    """Within 30 g from 2 s after each of its intervals (and after the start) until its next
    one; the tracker starts a new segment of a drum where each of its intervals ends, and
    only then."""
    tr = run.tracker
    assert tr is not None and tr.links == LINKS
    t, m_hat, m_true = run.t, run.m_hat_online, run.m_true
    assert m_hat is not None and m_hat.shape == (t.size, 2)
    for k, link in enumerate(LINKS):
        ends = [b for _, b in INTERVALS[link]]
        assert tr.changes[k] == pytest.approx(ends, abs=1e-6), f"{link=} {tr.changes[k]=}"
        starts = [a for a, _ in INTERVALS[link]] + [t[-1] + 1.0]
        for begin, nxt in zip([0.0, *ends], starts, strict=True):
            sel = (t >= begin + RECOVERY_S) & (t < nxt)
            if begin == 0.0 and not sel.any():
                continue  # the front drum digs at 2 s
            assert sel.sum() >= 0.2 * run.rate, f"{link=} {begin=}"
            err = np.abs(m_hat[sel, k] - m_true[sel, k])
            assert np.all(np.isfinite(err)), f"{link=} {begin=}"
            assert err.max() < MASS_TOL_KG, f"{link=} {begin=} {err.max()=}"


def test_one_drum_digging_leaves_the_other_alone(run):
    """While one drum digs or dumps, the other one's tracked mass stays within 30 g of its
    truth wherever that one is settled (not digging itself, its last interval 2 s behind)."""
    t, m_hat, m_true = run.t, run.m_hat_online, run.m_true
    checked = 0
    for k, link in enumerate(LINKS):
        other = 1 - k
        for a, b in INTERVALS[link]:
            sel = (t >= a) & (t < b) & _settled(t, LINKS[other])
            if not sel.any():
                continue
            err = np.abs(m_hat[sel, other] - m_true[sel, other])
            assert err.max() < MASS_TOL_KG, f"{link=} [{a}, {b}] {err.max()=}"
            checked += 1
    assert checked >= 6, checked


def test_trips_per_drum(run):
    """One trip per dump of each drum, at the end of its interval, within 1 %."""
    tr = run.tracker
    for link in LINKS:
        trips, want = tr.trips(link), _dumps(link)
        assert len(want) == 2
        assert [trip.link for trip in trips] == [link] * len(want), f"{link=} {trips=}"
        for trip, (t_end, kg) in zip(trips, want, strict=True):
            assert abs(trip.dumped_kg - kg) < TRIP_RTOL * kg, f"{link=} {trip=} {kg=}"
            # at the start of the segment after the dump: the end of its interval
            assert trip.t_dump_s == pytest.approx(t_end, abs=1e-6), f"{trip=}"
    every = tr.trips()
    assert len(every) == 4 and [x.trip for x in every] == [1, 2, 3, 4]
    assert [x.t_dump_s for x in every] == sorted(x.t_dump_s for x in every)
