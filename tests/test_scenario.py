"""Scenario files: defaults, round trip, partial files, and clear errors for bad ones."""

from __future__ import annotations

import json
import math

import pytest

from rassor_pin.cli import main
from rassor_pin.exceptions import ScenarioError
from rassor_pin.sim.scenario import default_scenario, load_scenario, parse_scenario


def test_default_is_the_paper():
    s = default_scenario()
    assert s.gains.k == 50 and s.gains.alpha == 1 and s.gains.k_icl == 0.05
    assert s.gains.window == 0.2 and s.gains.gamma == 50 and s.gains.policy.lambda_stop == 20
    assert s.initial.q == pytest.approx(
        (math.sqrt(2) * math.pi / 2, -(1 + math.sqrt(2)) * math.pi / 2)
    )
    qd, _, _ = s.trajectory(0.0)
    assert qd == pytest.approx([1.1, -math.pi / 2 - 1.1 + 0.1])
    r = s.load_robot()
    assert r.m_reg == 3.0 and r.gravity == 1.65


def test_round_trip(tmp_path):
    s = default_scenario()
    p = tmp_path / "s.toml"
    p.write_text(s.to_toml())
    assert load_scenario(p).to_dict() == s.to_dict()


def test_partial_file_and_relative_urdf(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(
        "[robot]\nregolith_mass = 1.5\ngravity = 3.721\n"
        "[trajectory]\nq1 = {offset = 1.0, cos = [[0.05, 2.0, 0.3]]}\n"
        "[run]\nduration = 5\n[sensors]\ntau_noise_std = 0.01\nseed = 4\n"
    )
    s = load_scenario(p)
    assert s.robot.regolith_mass == 1.5 and s.run.duration == 5.0
    assert s.trajectory.joints[0].terms == ((0.05, 2.0, 0.3),)
    assert s.trajectory.joints[1] == default_scenario().trajectory.joints[1]
    assert s.sensors.tau_noise_std == 0.01 and s.sensors.seed == 4
    r = s.load_robot()
    assert r.m_reg == pytest.approx(1.5) and r.gravity == 3.721


@pytest.mark.parametrize(
    ("data", "key", "match"),
    [
        ({"gains": {"kk": 1}}, "gains.kk", "unknown key"),
        ({"robots": {}}, "robots", "unknown key"),
        ({"initial": {"q": [1.0]}}, "initial.q", "list of 2 numbers"),
        ({"initial": {"theta_hat": [0] * 8}}, "initial.theta_hat", "list of 9"),
        ({"robot": {"regolith_mass": -1.0}}, "robot.regolith_mass", ">= 0"),
        ({"robot": {"gravity": 0}}, "robot.gravity", "> 0"),
        ({"run": {"duration": 0.2}}, "run.duration", "exceed the ICL window"),
        ({"run": {"rate": 333}}, "run.rate", "whole number"),
        ({"gains": {"policy": "magic"}}, "gains.policy", "one of"),
        ({"gains": {"k": "fifty"}}, "gains.k", "finite number"),
        (
            {"trajectory": {"q1": {"offset": 1, "cos": [[1, 2]]}}},
            "trajectory.q1.cos[0]",
            "list of 3",
        ),
        ({"sensors": {"encoder_counts_per_rev": 1.5}}, "sensors.encoder_counts_per_rev", "integer"),
    ],
)
def test_bad_scenarios(data, key, match):
    with pytest.raises(ScenarioError, match=match) as info:
        parse_scenario(data)
    assert info.value.key == key
    assert isinstance(info.value, ValueError)


def test_bad_toml_file(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[gains\nk = 1\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)
    assert main(["simulate", "--scenario", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "Traceback" not in err


def test_cli_simulate_json(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        ["simulate", "--duration", "8", "--json", "--quiet", "--out", str(out), "--no-figures"]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "m_reg_true_kg",
        "m_reg_hat_final_kg",
        "mass_rms_after_7s_g",
        "mass_abs_error_final_g",
        "lambda_min_final",
        "excitation_time_s",
        "time_to_1pct_s",
        "time_to_0p1pct_s",
        "tracking_error_final_rad",
        "theta_true",
        "theta_hat_final",
        "wall_s",
        "estimators",
    ):
        assert key in data, key
    assert data["m_reg_true_kg"] == 3.0
    assert abs(data["m_reg_hat_final_kg"] - 3.0) < 1e-3
    assert set(data["theta_true"]) == {"p1", "p2", "p3", "G1", "G2", "fv1", "fv2", "fs1", "fs2"}
    assert (out / "summary.json").is_file() and (out / "timeseries.csv").is_file()
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and "tau1_Nm" in header and "m_reg_hat_kg" in header


def test_cli_simulate_other_gravity_and_mass(capsys):
    code = main(
        [
            "simulate",
            "--duration",
            "6",
            "--json",
            "--quiet",
            "--gravity",
            "3.721",
            "--regolith-mass",
            "1.0",
        ]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["m_reg_true_kg"] == 1.0 and data["gravity_m_s2"] == 3.721
    assert data["theta_true"]["G2"] == pytest.approx(6 * 3.721 * 0.092)
