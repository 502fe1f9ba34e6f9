"""Dig, haul, dump end to end: the scenario keys, the plant's changing mass, the tracker in
the loop, and ``estimate --track`` on the run's log (flags in the log's ``excavating``
column)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rassor_pin.exceptions import ScenarioError
from rassor_pin.sim.scenario import run_scenario
from rassor_pin.sim.scenario_parse import parse_scenario

SCHEDULE = [[0, 0.0], [8, 0.0], [10, 3.0], [20, 3.0], [21, 0.5]]
INTERVALS = [[8, 10], [20, 21]]
SCENARIO = {
    "robot": {"urdf": "rassor_drum.urdf"},
    "run": {"duration": 30.0},
    "payload": {"schedule": SCHEDULE},
    "excavation": {"intervals": INTERVALS, "arm_torque": [0.5, 1.0], "drum_torque": [-0.3, 0.5]},
}
MASS_TOL_KG = 1e-4
"""Noise-free: the tracker's mass after each change, measured within 2e-6 kg."""
RECOVERY_S = 1.5
"""After each interval the mass is within MASS_TOL_KG this soon (measured 0.8 s)."""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    here = Path(__file__).resolve().parents[1] / "urdf"
    data = {**SCENARIO, "robot": {"urdf": str(here / "rassor_drum.urdf")}}
    return run_scenario(parse_scenario(data))


def test_the_tracker_follows_the_schedule(run):
    assert run.tracker is not None and run.tracker.changes == [[10.0, 21.0]], run.tracker.changes
    t, m, truth = run.t, run.m_hat_online[:, 0], run.m_true[:, 0]
    for (_, end), (nxt, _) in zip(INTERVALS, [*INTERVALS[1:], [run.t[-1], 0]], strict=True):
        sel = (t >= end + RECOVERY_S) & (t < nxt)
        err = np.abs(m[sel] - truth[sel]).max()
        assert err < MASS_TOL_KG, f"{end=} {err=}"
    trips = run.tracker.trips()
    assert len(trips) == 1 and abs(trips[0].dumped_kg - 2.5) < 2 * MASS_TOL_KG, trips


def test_excavation_is_in_the_timeseries(run, tmp_path):
    from rassor_pin.io.results import write_timeseries

    path = tmp_path / "ts.csv"
    write_timeseries(run, path)
    header = path.read_text().splitlines()[0].split(",")
    for col in ("m_reg_true_kg", "m_reg_std_kg", "excavating"):
        assert col in header, header
    assert run.excavating.sum() == round(3.0 * run.rate), run.excavating.sum()


def test_estimate_track_on_the_log(run, tmp_path):
    from rassor_pin.io.log_writing import write_log

    log = write_log(run, tmp_path / "log.csv")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rassor_pin", "estimate", str(log), "--urdf",
           "rassor_drum.urdf", "--track", "--out", str(out), "--json"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["method"] == "excavating flags"
    assert [round(x["dumped_kg"], 3) for x in d["trips"]] == [2.5], d["trips"]
    assert abs(d["m_reg_hat_kg"] - 0.5) < MASS_TOL_KG, d
    assert {p.name for p in out.iterdir()} >= {"mass_track.csv", "trips.csv", "mass_track.png"}
    with (out / "trips.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["trip"], r["status"]) for r in rows] == [("1", "ok")], rows
    track = np.genfromtxt(out / "mass_track.csv", delimiter=",", names=True)
    names = ("t_s", "m_regolith_hat_kg", "m_regolith_std_kg", "change_regolith")
    assert track.dtype.names == names
    assert int(track["change_regolith"].sum()) == 2


@pytest.mark.parametrize(
    ("section", "value", "key"),
    [
        ("payload", {"schedule": [[0, 1.0], [0, 2.0]]}, "payload.schedule"),
        ("payload", {"schedule": [[0, -1.0]]}, "payload.schedule"),
        ("payload", {"plan": []}, "payload.plan"),
        ("excavation", {"intervals": [[3, 2]]}, "excavation.intervals"),
        ("excavation", {"intervals": [[1, 2]], "arm_torque": [0.0, -1.0]}, "excavation.arm_torque"),
        ("run", {"sampling": "analog"}, "run.sampling"),
        ("sensors", {"rate_sensor": "no"}, "sensors.rate_sensor"),
        ("tracker", {"flags": 1}, "tracker.flags"),
    ],
)
def test_bad_payload_keys_are_refused(section, value, key):
    with pytest.raises(ScenarioError) as info:
        parse_scenario({section: value})
    assert key.split(".")[0] in str(info.value), f"{key=} {info.value}"


@pytest.mark.xfail(
    strict=True, reason="sim/scenario_parse.py (H7) accepts robot.regolith_mass with a schedule"
)
def test_schedule_and_regolith_mass_together_are_refused():
    with pytest.raises(ScenarioError, match="not both"):
        parse_scenario({"robot": {"regolith_mass": 1.0}, "payload": {"schedule": SCHEDULE}})


def test_scenario_round_trips_the_new_sections():
    sc = parse_scenario(
        {**SCENARIO, "tracker": {"flags": False}, "run": {"sampling": "continuous"}}
    )
    again = parse_scenario(__import__("tomllib").loads(sc.to_toml()))
    assert again.payloads == sc.payloads and again.excavation == sc.excavation
    assert again.tracker == sc.tracker and again.run.sampling == "continuous"
