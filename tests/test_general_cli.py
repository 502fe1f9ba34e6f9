"""The general route through its CLI entry points: excite → scenario → simulate on the three
robots, the scenario file's errors, and estimate from an N-joint log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rassor_pin.cli import general as cli
from rassor_pin.dynamics.base_params import load_urdf
from rassor_pin.exceptions import LogError, OutputExistsError, ScenarioError
from rassor_pin.model.loading import urdf_path
from rassor_pin.sim.general_scenario import load_general_scenario, parse_general_scenario

NOISY_TOL = 1e-3
"""Relative error with the standard noise, 4 s (measured 9e-5; σ of the fit 7.6e-4)."""
FINAL_TOL = 1e-5
"""Relative error of the final noise-free estimate (measured ≤ 3e-6)."""

ROBOTS = [
    ("rassor_full.urdf", 1.65, ["front_regolith", "rear_regolith"]),
    ("excavator_3dof.urdf", 9.80665, ["payload"]),
    ("rassor.urdf", 1.65, ["regolith"]),
]


@pytest.mark.parametrize(("name", "gravity", "links"), ROBOTS)
def test_excite_then_simulate(tmp_path: Path, name: str, gravity: float, links: list[str]) -> None:
    out = tmp_path / "s.toml"
    ex = cli.excite_result(urdf_path(name), links, out, gravity=gravity, fast=True)
    assert max(ex["peak_velocity_fraction"]) <= 0.8 + 1e-9
    assert max(ex["peak_effort_fraction"]) <= 0.8 + 1e-9
    sc = load_general_scenario(out)
    assert sc.gravity == gravity and sc.payload_links == tuple(links)
    assert cli.is_general_scenario_file(out)
    res = cli.simulate_result(out)
    json.dumps(res, allow_nan=False)
    for link in links:
        p = res["payloads"][link]
        assert p["time_to_1pct_s"] is not None and p["time_to_1pct_s"] < 10.0, f"{link=} {p=}"
        assert abs(p["mass_hat_kg"] - p["mass_true_kg"]) < FINAL_TOL * p["mass_true_kg"], f"{p=}"
    lo, hi = load_urdf(urdf_path(name), gravity).position_limits
    traj = sc.trajectory.evaluate(np.linspace(0, 10, 2001))[0]
    assert np.all(traj >= lo) and np.all(traj <= hi)


def test_run_simulate_prints_one_json_object(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s.toml"
    cli.excite_result(urdf_path("rassor.urdf"), ["regolith"], out, fast=True)
    text = out.read_text().replace("duration = 10.0", "duration = 4.0")
    text += "\n[sensors]\nq_noise_std = 1e-4\ndq_noise_std = 1e-3\ntau_noise_std = 0.01\nseed = 3\n"
    text = text.replace("[robot]", "[robot]\npayload_masses = { regolith = 2.0 }", 1)
    out.write_text(text)
    assert cli.run_simulate(out, as_json=True) == 0
    obj = json.loads(capsys.readouterr().out)
    p = obj["payloads"]["regolith"]
    assert set(p) >= {"mass_true_kg", "mass_hat_kg", "mass_std_kg", "time_to_1pct_s"}
    assert p["mass_true_kg"] == 2.0
    assert abs(p["mass_hat_kg"] - 2.0) < NOISY_TOL * 2.0, f"{p=}"
    assert p["time_to_1pct_s"] is not None and p["time_to_1pct_s"] < 4.0, f"{p=}"
    with pytest.raises(OutputExistsError):
        cli.excite_result(urdf_path("rassor.urdf"), ["regolith"], out, fast=True)


def test_scenario_round_trip_and_gains(tmp_path: Path) -> None:
    out = tmp_path / "s.toml"
    cli.excite_result(urdf_path("excavator_3dof.urdf"), ["payload"], out, gravity=9.81, fast=True)
    text = out.read_text() + "\n[gains]\nk = [100.0, 50.0, 20.0]\nalpha = 2.0\n"
    out.write_text(text)
    sc = load_general_scenario(out)
    again = parse_general_scenario(__import__("tomllib").loads(sc.to_toml()), out)
    assert again.to_dict() == sc.to_dict()
    from rassor_pin.dynamics.base_params import base_parameters

    g = sc.resolve_gains(base_parameters(sc.load_robot()))
    assert g.k == (100.0, 50.0, 20.0) and g.alpha == 2.0 and g.k_icl > 0


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (lambda d: d["robot"].pop("payload_links"), "robot.payload_links"),
        (lambda d: d["robot"].update(gravity=-1.0), "robot.gravity"),
        (lambda d: d["trajectory"].pop("q1"), "trajectory"),
        (lambda d: d.update(extra={}), "extra"),
        (lambda d: d.setdefault("gains", {}).update(kk=1.0), "gains.kk"),
        (lambda d: d.setdefault("gains", {}).update(policy="x"), "gains.policy"),
        (lambda d: d["trajectory"]["q2"].update(cos=[[1.0, 2.0]]), "trajectory.q2.cos[0]"),
        (lambda d: d.setdefault("run", {}).update(substeps=0), "run.substeps"),
        (lambda d: d.setdefault("initial", {}).update(q=[0.0]), "initial.q"),
    ],
)
def test_scenario_errors_name_the_key(change, key: str) -> None:  # type: ignore[no-untyped-def]
    data = {
        "robot": {"urdf": str(urdf_path("rassor.urdf")), "payload_links": ["regolith"]},
        "trajectory": {"q1": {"offset": 1.0, "cos": [[0.1, 1.0, 0.0]]}, "q2": {"offset": 0.0}},
    }
    change(data)
    with pytest.raises(ScenarioError) as info:
        parse_general_scenario(data)
    assert info.value.key == key, f"{info.value}"


def test_estimate_from_a_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rassor_pin.design.general_excite import design_general
    from rassor_pin.estimation.general_log import write_general_log
    from rassor_pin.sim.general import simulate_general

    robot = load_urdf(urdf_path("rassor_full.urdf"), 1.65)
    links = ["front_regolith", "rear_regolith"]
    masses = {"front_regolith": 2.5, "rear_regolith": 1.5}
    d = design_general(robot, links, fast=True)
    res = simulate_general(robot, d.trajectory, links, payload_masses=masses, duration=5.0)
    log = write_general_log(tmp_path / "log.csv", res.t, res.q, res.dq, res.tau)
    assert cli.run_estimate(log, urdf_path("rassor_full.urdf"), links, as_json=True) == 0
    obj = json.loads(capsys.readouterr().out)
    for link, m in masses.items():
        assert abs(obj["payloads"][link]["mass_hat_kg"] - m) < FINAL_TOL * m, f"{link=} {obj=}"
    nodq = write_general_log(tmp_path / "nodq.csv", res.t, res.q, None, res.tau)
    r = cli.estimate_result(nodq, urdf_path("rassor_full.urdf"), links)
    for link, m in masses.items():  # q̇ from Savitzky-Golay: measured error 3e-5 relative
        assert abs(r["payloads"][link]["mass_hat_kg"] - m) < 3e-4 * m, f"{link=} {r=}"
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,q1_rad,tau1_Nm\n0,0,0\n0.001,0,0\n")
    with pytest.raises(LogError, match="missing columns"):
        cli.estimate_result(bad, urdf_path("rassor_full.urdf"), links)
