"""Scenario files, one schema for every robot: defaults, per-link and flat payload sections,
per-joint lists, round trip, partial files, and clear errors (naming the key) for bad ones."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from rassor_pin.cli import main
from rassor_pin.exceptions import ScenarioError
from rassor_pin.model.files import urdf_path
from rassor_pin.params import PAPER_Q0
from rassor_pin.sim.scenario import (
    apply_overrides,
    default_scenario,
    load_scenario,
    run_scenario,
)
from rassor_pin.sim.scenario_parse import parse_scenario

FULL = {"urdf": "rassor_full.urdf"}
"""The two-drum RASSOR (4 joints, payload links front_regolith and rear_regolith)."""
TRAJECTORY_4 = {f"q{i + 1}": {"offset": 0.5, "cos": [[0.1, 1.0 + i, 0.0]]} for i in range(4)}
"""A trajectory of its four joints (a robot other than the paper's has no default one)."""
TWO_DRUMS = {
    "robot": {**FULL, "payload_masses": {"front_regolith": 1.2, "rear_regolith": 4.5}},
    "trajectory": TRAJECTORY_4,
    "payload": {
        "front_regolith": {"schedule": [[0.0, 0.0], [1.0, 0.0], [2.0, 2.6]]},
        "rear_regolith": {"schedule": [[0.0, 3.0], [3.0, 3.0], [3.5, 0.5]]},
    },
    "excavation": {
        "front_regolith": {
            "intervals": [[1.0, 2.0]],
            "arm_torque": [1.5, 2.0],
            "drum_torque": [-3.0, 3.0],
            "seed": 4,
        },
        "rear_regolith": {"intervals": [[3.0, 3.5]], "correlation_time_s": 0.02},
    },
    "gains": {"k": [40.0, 8.0, 40.0, 8.0]},
    "sensors": {"tau_bias": [0.01, 0.0, -0.01, 0.02], "tau_noise_std": 0.001, "seed": 3},
    "actuators": {"tau_limit": 70.0},
    "run": {"duration": 5.0},
    "tracker": {"flags": False},
}
"""Every section, per link and per joint, for the two-drum RASSOR."""


def test_default_is_the_paper():
    s = default_scenario()
    assert s.gains.k == 50 and s.gains.alpha == 1 and s.gains.k_icl == 0.05
    assert s.gains.window == 0.2 and s.gains.gamma == 50 and s.gains.policy.lambda_stop == 20
    assert s.param.kind == "paper" and s.robot.paper is not None
    assert PAPER_Q0 == pytest.approx(
        (math.sqrt(2) * math.pi / 2, -(1 + math.sqrt(2)) * math.pi / 2)
    )
    qd, _, _ = s.trajectory(0.0)
    assert qd == pytest.approx([1.1, -math.pi / 2 - 1.1 + 0.1])
    assert s.robot.payload_masses() == {"regolith": 3.0} and s.robot.gravity == 1.65
    assert s.run.duration == 20.0 and s.run.rate == 1000.0 and s.run.sampling == "sampled"
    assert not s.payloads and not s.excavation and s.tracker_settings() is None
    # q(0) is the robot's default: §V's on the paper's robot
    res = run_scenario(apply_overrides(s, {"run.duration": 0.25}))
    np.testing.assert_array_equal(res.q[0], PAPER_Q0)
    np.testing.assert_array_equal(res.dq[0], [0.0, 0.0])


def test_round_trip(tmp_path):
    s = default_scenario()
    p = tmp_path / "s.toml"
    p.write_text(s.to_toml())
    assert load_scenario(p).to_dict() == s.to_dict()


def test_round_trip_of_every_section(tmp_path):
    """Per-link payload and excavation sections, per-joint lists, the tracker: the same
    scenario back from its TOML, and the same parsed objects."""
    s = parse_scenario(TWO_DRUMS)
    p = tmp_path / "s.toml"
    p.write_text(s.to_toml())
    again = load_scenario(p)
    assert again.to_dict() == s.to_dict()
    assert again.payloads == s.payloads and again.excavation == s.excavation
    assert again.gains == s.gains and again.sensors == s.sensors
    assert again.actuators == s.actuators and again.tracker == s.tracker
    np.testing.assert_array_equal(again.trajectory.coefficients, s.trajectory.coefficients)
    assert again.robot.payload_masses() == s.robot.payload_masses()
    assert again.robot.urdf_path == s.robot.urdf_path == urdf_path("rassor_full.urdf")


def test_per_link_sections():
    s = parse_scenario(TWO_DRUMS)
    assert s.robot.nv == 4 and s.robot.payload_links == ("front_regolith", "rear_regolith")
    assert s.param.kind == "base"
    assert s.robot.payload_masses() == {"front_regolith": 1.2, "rear_regolith": 4.5}
    assert set(s.payloads) == set(s.excavation) == {"front_regolith", "rear_regolith"}
    front, rear = s.payloads["front_regolith"], s.payloads["rear_regolith"]
    assert float(front.mass(1.5)) == pytest.approx(1.3) and float(rear.mass(3.25)) == 1.75
    assert s.masses_true_final() == {"front_regolith": 2.6, "rear_regolith": 0.5}
    ex = s.excavation["front_regolith"]
    assert ex.intervals == ((1.0, 2.0),) and ex.arm_torque == (1.5, 2.0) and ex.seed == 4
    assert s.excavation["rear_regolith"].correlation_time_s == 0.02
    assert s.gains.k == (40.0, 8.0, 40.0, 8.0)
    assert s.sensors.tau_bias == (0.01, 0.0, -0.01, 0.02)
    assert s.actuators.tau_limit == (70.0,) * 4  # one number: every joint
    assert s.tracker_settings() is not None and s.tracker.flags is False
    kw = s.simulate_kwargs()
    assert set(kw["payloads"]) == set(kw["excavation"]) == set(s.payloads)


def test_flat_form_for_one_payload_link():
    """[payload] and [excavation] without a link name are the robot's one payload link's;
    [payload.<link>] says the same."""
    sched = {"schedule": [[0.0, 1.0], [2.0, 2.0]]}
    exc = {"intervals": [[0.5, 1.0]]}
    flat = parse_scenario({"payload": sched, "excavation": exc})
    named = parse_scenario({"payload": {"regolith": sched}, "excavation": {"regolith": exc}})
    assert set(flat.payloads) == set(flat.excavation) == {"regolith"}
    assert flat.payloads == named.payloads and flat.excavation == named.excavation
    traj = {f"q{i + 1}": {"offset": -0.2, "cos": [[0.1, 1.0 + i, 0.0]]} for i in range(3)}
    exc3 = parse_scenario(
        {
            "robot": {"urdf": "excavator_3dof.urdf", "gravity": 9.81},
            "trajectory": traj,
            "payload": sched,
        }
    )
    assert exc3.robot.payload_links == ("payload",) and set(exc3.payloads) == {"payload"}
    assert exc3.robot.gravity == 9.81 and exc3.trajectory.n == 3


def test_partial_file_and_relative_urdf(tmp_path):
    shutil.copy(urdf_path(), tmp_path / "my_robot.urdf")
    p = tmp_path / "s.toml"
    p.write_text(
        '[robot]\nurdf = "my_robot.urdf"\nregolith_mass = 1.5\ngravity = 3.721\n'
        "[trajectory]\nq1 = {offset = 1.0, cos = [[0.05, 2.0, 0.3]]}\n"
        "[run]\nduration = 5\n[sensors]\ntau_noise_std = 0.01\nseed = 4\n"
    )
    s = load_scenario(p)
    assert s.robot.urdf_path == tmp_path / "my_robot.urdf"
    assert s.robot.payload_masses() == {"regolith": pytest.approx(1.5)} and s.run.duration == 5.0
    assert s.trajectory.joints[0].terms == ((0.05, 2.0, 0.3),)
    assert s.trajectory.joints[1] == default_scenario().trajectory.joints[1]
    assert s.sensors.tau_noise_std == 0.01 and s.sensors.seed == 4
    assert s.robot.gravity == 3.721
    # the file is found again from the scenario's own text, wherever it is read from
    again = tmp_path / "elsewhere" / "again.toml"
    again.parent.mkdir()
    again.write_text(s.to_toml())
    assert load_scenario(again).robot.urdf_path == tmp_path / "my_robot.urdf"


def _full(**sections):  # type: ignore[no-untyped-def]
    """The two-drum robot with its trajectory, and other sections."""
    robot = {**FULL, **sections.pop("robot", {})}
    return {"robot": robot, "trajectory": TRAJECTORY_4, **sections}


BAD = [
    ({"gains": {"kk": 1}}, "gains.kk", "unknown key"),
    ({"robots": {}}, "robots", "unknown key"),
    ({"run": 3}, "run", "table"),
    ({"initial": {"q": [1.0]}}, "initial.q", "list of 2 numbers"),
    ({"initial": {"theta_hat": [0] * 8}}, "initial.theta_hat", "list of 9"),
    ({"robot": {"regolith_mass": -1.0}}, "robot.regolith_mass", ">= 0"),
    ({"robot": {"gravity": 0}}, "robot.gravity", "> 0"),
    ({"robot": {"parameterization": "magic"}}, "robot.parameterization", "one of"),
    ({"run": {"duration": 0.2}}, "run.duration", "exceed the ICL window"),
    ({"run": {"duration": 0.1}}, "run.duration", "exceed the ICL window"),
    ({"run": {"duration": 0.4}, "gains": {"window": 0.5}}, "run.duration", "exceed"),
    ({"run": {"rate": 333}}, "run.rate", "whole number"),
    ({"gains": {"window": 0.2005}}, "run.rate", "whole number"),
    ({"run": {"rate": 0}}, "run.rate", "> 0"),
    ({"run": {"sampling": "analog"}}, "run.sampling", "one of"),
    ({"gains": {"policy": "magic"}}, "gains.policy", "one of"),
    ({"gains": {"k": "fifty"}}, "gains.k", "finite number"),
    (
        {"trajectory": {"q1": {"offset": 1, "cos": [[1, 2]]}}},
        "trajectory.q1.cos[0]",
        "list of 3",
    ),
    ({"trajectory": {"q3": {"offset": 0.0}}}, "trajectory.q3", "unknown key"),
    ({"sensors": {"encoder_counts_per_rev": 1.5}}, "sensors.encoder_counts_per_rev", "integer"),
    # per-link and flat payload sections
    ({"payload": {"nope": {"schedule": [[0, 1.0]]}}}, "payload.nope", "not a payload link"),
    ({"excavation": {"nope": {"intervals": [[0, 1]]}}}, "excavation.nope", "payload link"),
    ({"payload": {"schedule": [[0, -1.0]]}}, "payload.schedule", ">= 0"),
    ({"payload": {}}, "payload.schedule", "needs schedule"),
    ({"payload": {"regolith": {"schedule": [[0, -1.0]]}}}, "payload.regolith.schedule", ">= 0"),
    ({"payload": {"regolith": {"plan": []}}}, "payload.regolith.plan", "unknown key"),
    (_full(payload={"schedule": [[0, 1.0]]}), "payload", r"payload\.<link>"),
    (_full(excavation={"intervals": [[0, 1]]}), "excavation", r"excavation\.<link>"),
    (_full(payload={"nope": {"schedule": [[0, 1.0]]}}), "payload.nope", "payload link"),
    (_full(payload={"front_regolith": {"plan": []}}), "payload.front_regolith.plan", "unknown"),
    (
        _full(payload={"rear_regolith": {"schedule": [[1, 1.0], [0.5, 2.0]]}}),
        "payload.rear_regolith.schedule",
        "increase",
    ),
    (
        _full(excavation={"rear_regolith": {"intervals": [[3, 2]]}}),
        "excavation.rear_regolith.intervals",
        "t0 < t1",
    ),
    (
        _full(excavation={"front_regolith": {"intervals": [[1, 2]], "drum_torque": [0, -1]}}),
        "excavation.front_regolith.drum_torque",
        "std >= 0",
    ),
    (
        _full(excavation={"front_regolith": {"torque": [0, 1]}}),
        "excavation.front_regolith.torque",
        "unknown key",
    ),
    # the robot's payload links and masses
    (_full(robot={"regolith_mass": 1.0}), "robot.regolith_mass", "exactly one payload link"),
    (
        _full(robot={"payload_masses": {"front_regolith": -1.0}}),
        "robot.payload_masses.front_regolith",
        ">= 0",
    ),
    (_full(robot={"payload_masses": {"nope": 1.0}}), "robot.payload_masses.nope", "nope"),
    ({"robot": {"payload_links": ["nope"]}}, "robot.payload_links", "nope"),
    ({"robot": {"payload_links": "regolith"}}, "robot.payload_links", "list of link names"),
    # per-joint lists of another length than the robot's joints
    ({"robot": FULL}, "trajectory.q1", "4 joints"),
    (_full(robot={"q_offset": [0.0, 0.0]}), "robot.q_offset", "4"),
    (_full(initial={"q": [0.1, 0.2]}), "initial.q", "list of 4 numbers"),
    (_full(initial={"dq": [0.0] * 5}), "initial.dq", "list of 4 numbers"),
    (_full(initial={"theta_hat": [0.0] * 9}), "initial.theta_hat", "list of 20 numbers"),
    (_full(gains={"k": [1.0, 2.0, 3.0]}), "gains.k", "4 numbers"),
    (_full(gains={"gamma": [1.0, 2.0]}), "gains.gamma", "20 numbers"),
    (_full(sensors={"tau_bias": [0.1, 0.2, 0.3]}), "sensors.tau_bias", "4 numbers"),
    (_full(sensors={"tau_drift": [0.1, 0.2, 0.3]}), "sensors.tau_drift", "4 numbers"),
    (_full(actuators={"tau_limit": [1.0, 2.0]}), "actuators.tau_limit", "4 numbers"),
    (_full(trajectory={**TRAJECTORY_4, "q5": {"offset": 0.0}}), "trajectory.q5", "unknown"),
]
"""(scenario mapping, the key its error must name, a pattern of the message)."""


@pytest.mark.parametrize(("data", "key", "match"), BAD, ids=[key for _, key, _ in BAD])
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


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[run]\nduration = 0.1\n", "run.duration"),
        ("[run]\nrate = 333\n", "run.rate"),
        ('[robot]\nurdf = "rassor_full.urdf"\n', "trajectory.q1"),
        ("[payload.nope]\nschedule = [[0, 1.0]]\n", "payload.nope"),
        ("[sensors]\ntau_bias = [0.1, 0.2, 0.3]\n", "sensors.tau_bias"),
        ("[gains]\nkk = 1\n", "gains.kk"),
    ],
)
def test_cli_names_the_bad_key(tmp_path, capsys, text, key):
    """The command line reports a bad scenario in one line naming the file and the key."""
    p = tmp_path / "bad.toml"
    p.write_text(text)
    assert main(["simulate", "--scenario", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "bad.toml" in err and f"[{key}]" in err, err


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
        "tracking_error_final",
        "theta_true",
        "theta_hat_final",
        "wall_s",
        "estimators",
        "payloads",
    ):
        assert key in data, key
    assert data["m_reg_true_kg"] == 3.0
    assert abs(data["m_reg_hat_final_kg"] - 3.0) < 1e-3
    assert data["payloads"]["regolith"]["mass_hat_kg"] == data["m_reg_hat_final_kg"]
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
