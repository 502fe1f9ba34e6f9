"""rassor_pin.estimation.online.MassTracker: the mass now, through changes.

Two closed-loop runs of the paper's set-up are fed one after the other (3 kg, then 1 kg):
the jump between them is a change of payload the tracker must find, from an ``excavating``
flag over the junction or, without it, from the residuals. Noise-free, the tracker must
recover each mass to rounding-level accuracy; with the standard noise, without false alarms.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rassor_pin.estimation.ledger import REGOLITH_DENSITY_KG_M3, Segment, trips_from_segments
from rassor_pin.estimation.online import MassTracker, TrackerSettings
from rassor_pin.model.files import urdf_path
from rassor_pin.model.loading import load_model
from rassor_pin.sim.scenario import apply_overrides, default_scenario, run_scenario

M_BEFORE, M_AFTER = 3.0, 1.0
FLAGGED_S = 4.0  # the second run's first seconds (its start-up transient) are flagged
MASS_TOL_NOISE_FREE_KG = 2e-5
"""Measured 2.4e-6 kg after the change (flagged and detected) and 3e-7 kg before."""
RECOVERY_S = 2.0
"""After a flagged interval the mass is within RECOVERY_TOL_KG this soon (measured 0.8 s)."""
RECOVERY_TOL_KG = 1e-4
NOISY_TOL_KG = 0.03
"""The issue's 30 g; measured 3–7 g on these runs."""


def _run(m: float, duration: float, noise: bool, seed: int):
    over = {"robot.regolith_mass": m, "run.duration": duration}
    if noise:
        over |= {"sensors.q_noise_std": 1e-4, "sensors.dq_noise_std": 1e-3,
                 "sensors.tau_noise_std": 0.01, "sensors.seed": seed}  # fmt: skip
    return run_scenario(apply_overrides(default_scenario(), over))


def _feed(tr: MassTracker, a, b, flags: bool) -> float:
    t0 = float(a.t[-1]) + 1.0 / a.rate
    for k in range(a.t.size):
        tr.push(a.t[k], a.q_meas[k], a.dq_meas[k], a.tau_meas[k], False if flags else None)
    for k in range(b.t.size):
        exc = bool(b.t[k] < FLAGGED_S) if flags else None
        tr.push(t0 + b.t[k], b.q_meas[k], b.dq_meas[k], b.tau_meas[k], exc)
    tr.flush()
    return t0


@pytest.fixture(scope="module")
def clean_runs():
    return _run(M_BEFORE, 12.0, False, 0), _run(M_AFTER, 14.0, False, 0)


@pytest.mark.parametrize("flags", [True, False])
def test_a_change_is_tracked_noise_free(clean_runs, flags):
    a, b = clean_runs
    tr = MassTracker(a.robot, a.rate)
    t0 = _feed(tr, a, b, flags)
    r = tr.mass_estimate()
    assert r.identifiable and abs(r.kg - M_AFTER) < MASS_TOL_NOISE_FREE_KG, f"{r=}"
    assert len(tr.changes[0]) == 1, f"{tr.changes=}"
    t_change = tr.changes[0][0]
    assert t0 < t_change <= t0 + FLAGGED_S + 1.0, f"{t0=} {t_change=}"
    before = tr.segments[0][0]
    assert abs(before.kg - M_BEFORE) < MASS_TOL_NOISE_FREE_KG, f"{before.kg=}"
    trips = tr.trips()
    assert len(trips) == 1
    assert abs(trips[0].dumped_kg - (M_BEFORE - M_AFTER)) < 2 * MASS_TOL_NOISE_FREE_KG
    if flags:  # the new segment starts at the first unflagged sample
        assert t_change == pytest.approx(t0 + FLAGGED_S, abs=2e-3)
        h = np.array([(t, kg) for t, kg, _, change in tr.history[0] if not change])
        after = h[h[:, 0] >= t_change + RECOVERY_S]
        assert np.all(np.abs(after[:, 1] - M_AFTER) < RECOVERY_TOL_KG), after[:3]


def test_constant_mass_has_no_false_change():
    a = _run(M_BEFORE, 30.0, True, 3)
    tr = MassTracker(a.robot, a.rate)
    for k in range(a.t.size):
        tr.push(a.t[k], a.q_meas[k], a.dq_meas[k], a.tau_meas[k])
    tr.flush()
    r = tr.mass_estimate()
    assert tr.changes == [[]], f"{tr.changes=}"
    assert r.identifiable and abs(r.kg - M_BEFORE) < NOISY_TOL_KG, f"{r=}"
    assert abs(r.kg - M_BEFORE) < 4 * r.std_kg + 1e-3, f"{r=}"


MIN_TRIP_KG = TrackerSettings().min_trip_kg


def _segs(*kg_std: tuple[float, float]) -> list[Segment]:
    return [Segment(5.0 * i, i, kg=kg, std_kg=std) for i, (kg, std) in enumerate(kg_std)]


def test_empty_hauls_and_digs_are_not_trips():
    segs = _segs((0.0, 0.01), (3.0, 0.01), (0.02, 0.01), (0.0, 0.01))
    trips = trips_from_segments(segs, MIN_TRIP_KG)
    assert [(t.trip, t.t_dump_s, t.status) for t in trips] == [(1, 10.0, "ok")]
    assert trips[0].dumped_kg == pytest.approx(2.98)
    assert trips[0].std_kg == pytest.approx(np.hypot(0.01, 0.01))


def test_a_trip_needs_both_masses_identified():
    segs = _segs((3.0, 0.01), (np.nan, np.nan), (0.2, 0.01))
    assert trips_from_segments(segs, MIN_TRIP_KG) == []


@pytest.mark.parametrize(
    ("segs", "capacity", "reason"),
    [
        (((3.0, 0.01), (0.1, 0.01)), 2.5, "capacity"),  # the full drum above the capacity
        (((3.0, 0.5), (0.1, 0.5)), None, "σ"),  # σ 0.71 kg > 5 % of 2.9 kg
        (((20.0, 0.1), (0.0, 0.1), (1.0, 0.01), (0.0, 0.01)), None, ""),  # 2× the largest
    ],
)
def test_uncertain_trips_carry_their_reason(segs, capacity, reason):
    trips = trips_from_segments(_segs(*segs), MIN_TRIP_KG, "regolith", capacity)
    first = trips[0]
    if reason:
        assert first.status == "uncertain" and reason in first.reason, first
        assert first.to_dict()["status"] == "uncertain"
    else:  # 20 kg is the largest seen: within 2× of itself; the 1 kg trip is ok too
        assert [t.status for t in trips] == ["ok", "ok"], trips


def test_capacity_defaults_to_the_drum_volume():
    drum = ET.parse(urdf_path("rassor.urdf")).getroot().find("./link[@name='drum']")
    assert drum is not None
    cyl = drum.find("./visual/geometry/cylinder")
    assert cyl is not None
    volume = math.pi * float(cyl.get("radius", "")) ** 2 * float(cyl.get("length", ""))
    robot = load_model("rassor.urdf")
    want = volume * REGOLITH_DENSITY_KG_M3
    assert MassTracker(robot, 1000.0).capacity == [pytest.approx(want, rel=1e-12)]
    assert MassTracker(robot, 1000.0, TrackerSettings(capacity_kg=2.0)).capacity == [2.0]
