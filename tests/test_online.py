"""rassor_pin.estimation.online.MassTracker: the mass now, through changes.

Two closed-loop runs of the paper's set-up are fed one after the other (3 kg, then 1 kg):
the jump between them is a change of payload the tracker must find, from an ``excavating``
flag over the junction or, without it, from the residuals. Noise-free, the tracker must
recover each mass to rounding-level accuracy; with the standard noise, without false alarms.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rassor_pin.estimation.online import MassTracker, TrackerSettings, trips_from_segments
from rassor_pin.sim.scenario import default_scenario, run_scenario
from rassor_pin.sim.simulation import SensorModel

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
    sc = default_scenario()
    sensors = (
        SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01, seed=seed)
        if noise
        else SensorModel()
    )
    return run_scenario(
        dataclasses.replace(
            sc,
            robot=dataclasses.replace(sc.robot, regolith_mass=m),
            sensors=sensors,
            run=dataclasses.replace(sc.run, duration=duration),
        )
    )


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
    assert len(tr.changes) == 1, f"{tr.changes=}"
    t_change = tr.changes[0]
    assert t0 < t_change <= t0 + FLAGGED_S + 1.0, f"{t0=} {t_change=}"
    before = tr.all_segments[0]
    assert abs(before.kg - M_BEFORE) < MASS_TOL_NOISE_FREE_KG, f"{before.kg=}"
    trips = tr.trips()
    assert len(trips) == 1
    assert abs(trips[0].dumped_kg - (M_BEFORE - M_AFTER)) < 2 * MASS_TOL_NOISE_FREE_KG
    if flags:  # the new segment starts with the first window after the flagged interval
        assert t_change == pytest.approx(t0 + FLAGGED_S + tr.settings.window, abs=2e-3)
        h = np.array([(t, kg) for t, kg, _, change in tr.history if not change])
        after = h[h[:, 0] >= t_change + RECOVERY_S]
        assert np.all(np.abs(after[:, 1] - M_AFTER) < RECOVERY_TOL_KG), after[:3]


def test_constant_mass_has_no_false_change():
    a = _run(M_BEFORE, 30.0, True, 3)
    tr = MassTracker(a.robot, a.rate)
    for k in range(a.t.size):
        tr.push(a.t[k], a.q_meas[k], a.dq_meas[k], a.tau_meas[k])
    tr.flush()
    r = tr.mass_estimate()
    assert tr.changes == [], f"{tr.changes=}"
    assert r.identifiable and abs(r.kg - M_BEFORE) < NOISY_TOL_KG, f"{r=}"
    assert abs(r.kg - M_BEFORE) < 4 * r.std_kg + 1e-3, f"{r=}"


def test_empty_hauls_and_digs_are_not_trips():
    class Seg:
        def __init__(self, t, kg, std):
            self.t_start, self.kg, self.std_kg = t, kg, std

    segs = [Seg(0, 0.0, 0.01), Seg(5, 3.0, 0.01), Seg(9, 0.02, 0.01), Seg(14, 0.0, 0.01)]
    trips = trips_from_segments(segs, TrackerSettings().min_trip_kg)  # type: ignore[arg-type]
    assert [(t.trip, t.t_dump_s) for t in trips] == [(1, 9)]
    assert trips[0].dumped_kg == pytest.approx(2.98)
