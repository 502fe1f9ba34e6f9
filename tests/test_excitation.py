"""The exciting-trajectory design for any robot, and ``rassor-pin excite``.

Over the shipped robots (rassor.urdf, rassor_drum.urdf, rassor_full.urdf with both drums,
excavator_3dof.urdf at 9.81 m/s²) and example-robot-data's UR5 with a payload on its flange:

* the fast rows U = Y1 A of the design equal the Regressor's, its torque Pinocchio's;
* the score's stack (∫ Y1 by the trapezoidal rule at the design rate) predicts the σ of the
  ICL stack at 1 kHz;
* a ``--fast`` design respects every limit, checked independently: Pinocchio's RNEA along the
  trajectory and finite differences of the sampled positions for the rates;
* its payloads are identified within 1 % in a 3 s closed-loop simulation started at rest on it;
* the command line writes a scenario that loads and starts on its trajectory at rest, prints
  one to stdout without ``--out``, and refuses what it cannot honour in one line.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rassor_pin.cli import main
from rassor_pin.cli.excite import scenario_document
from rassor_pin.design import (
    DesignSettings,
    LinearBand,
    PayloadResponse,
    design_excitation,
    design_limits,
    excitation,
)
from rassor_pin.design.problem import CoefficientProblem
from rassor_pin.exceptions import NonPhysicalParameterError, UrdfError
from rassor_pin.model.files import example_robot_urdf, urdf_path
from rassor_pin.model.loading import load_model
from rassor_pin.sim.scenario import load_scenario, run_scenario
from rassor_pin.sim.summary import summarize

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PAYLOAD_JOINT = """<link name="payload"><inertial><origin xyz="0 0 0.05"/><mass value="2.0"/>
<inertia ixx="0.002" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="payload_joint" type="fixed"><parent link="tool0"/><child link="payload"/>
<origin xyz="0 0 0"/></joint></robot>"""
"""A 2 kg payload fixed to the UR5's flange (tool0), its centre of mass 5 cm out."""

ROBOTS = {
    "rassor": ("rassor.urdf", 1.65),
    "rassor_drum": ("rassor_drum.urdf", 1.65),
    "rassor_full": ("rassor_full.urdf", 1.65),
    "excavator_3dof": ("excavator_3dof.urdf", 9.81),
    "ur5_payload": (None, 9.81),
}
"""Name → (shipped URDF, or None for the UR5 + payload; gravity [m/s²])."""

RTOL_ROWS = 1e-12
"""U = Y1 A from Pinocchio's regressor vs the Regressor's: the same sums, rounding only
(entries O(1) after the payload model's column scaling)."""
RTOL_TORQUE = 1e-10
"""RNEA + friction vs Y1 θ, relative to the largest torque (rounding of ~10 sums)."""
RTOL_SCORE = 0.05
"""σ of the score's stack (trapezoid at the fast rate, 25 Hz) vs the ICL stack at 1 kHz
(measured: within 1.7 % on every robot)."""
CHECK_RATE = 20_000.0
"""Samples per second of the independent limit check [Hz]."""
FD_RTOL = 1e-4
"""Central differences at 20 kHz of cosines up to ~10 rad/s: relative error (ωh)²/6 ≈ 5e-8 of
the peak rate, far below this slack on the limits."""
SIM_DURATION_S = 3.0
"""Closed-loop run started at rest on the design [s]."""
MASS_RTOL = 0.01
"""Each payload's final estimate within 1 % of the true mass."""


@pytest.fixture(scope="module")
def ur5_urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """example-robot-data's UR5 with :data:`PAYLOAD_JOINT` at its flange, in a temporary file."""
    text = example_robot_urdf("ur_description/urdf/ur5_robot.urdf").read_text()
    path = tmp_path_factory.mktemp("ur5") / "ur5_payload.urdf"
    path.write_text(text.replace("</robot>", PAYLOAD_JOINT), encoding="utf-8")
    return path


def _urdf(name: str, ur5: Path) -> Path:
    file, _ = ROBOTS[name]
    return ur5 if file is None else urdf_path(file)


@pytest.fixture(scope="module")
def designs(ur5_urdf: Path) -> dict[str, tuple]:
    """Each robot, its payload response and a ``--fast`` design."""
    out = {}
    for name, (_, g) in ROBOTS.items():
        robot = load_model(_urdf(name, ur5_urdf), g, with_geometry=False)
        response = PayloadResponse(robot)
        result = design_excitation(robot, settings=DesignSettings.fast(), response=response)
        out[name] = (robot, response, result)
    return out


# --- the fast rows -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ROBOTS))
def test_rows_and_torque_equal_the_regressor(designs, name):
    robot, response, _ = designs[name]
    rng = np.random.default_rng(5)
    q, dq, ddq = (rng.uniform(-1, 1, (12, robot.nv)) for _ in range(3))
    dq[0, 0] = 0.0  # sgn(0) = 0 in both
    reg, A = response.regressor, response.model.A
    want = np.stack([reg.Y1(q[k], dq[k], ddq[k]) @ A for k in range(12)])
    got = response.rows(q, dq, ddq)
    np.testing.assert_allclose(got, want, rtol=0, atol=RTOL_ROWS * np.abs(want).max())
    theta = reg.param.theta_of(robot)
    tau = np.stack([reg.Y1(q[k], dq[k], ddq[k]) @ theta for k in range(12)])
    np.testing.assert_allclose(
        response.torque(q, dq, ddq), tau, rtol=0, atol=RTOL_TORQUE * np.abs(tau).max()
    )


@pytest.mark.parametrize("name", list(ROBOTS))
def test_score_predicts_the_icl_stack(designs, name):
    _, response, result = designs[name]
    st, s = result.settings, result.series
    prob = CoefficientProblem(
        response, result.limits, s.offsets, np.ones(s.offsets.size), s.omega,
        np.ones(s.offsets.size), st,
    )  # fmt: skip
    y = np.hstack([np.zeros((s.offsets.size, 1)), s.amplitudes]).ravel()
    want = np.array(list(result.sigma.values()))
    np.testing.assert_allclose(prob.sigmas(y), want, rtol=RTOL_SCORE)


# --- the design --------------------------------------------------------------------------------


def _independent_check(robot, limits, trajectory, period):
    """Margins from Pinocchio's RNEA and central differences of sampled positions."""
    h = 1.0 / CHECK_RATE
    t = np.arange(-1, int(period * CHECK_RATE) + 2) * h
    q = np.column_stack(
        [j.offset + sum(a * np.cos(w * t + p) for a, w, p in j.terms) for j in trajectory.joints]
    )
    dq = (q[2:] - q[:-2]) / (2 * h)
    ddq = (q[2:] - 2 * q[1:-1] + q[:-2]) / h**2
    q = q[1:-1]
    data = robot.model.createData()
    tau = np.array(
        [pin.rnea(robot.model, data, robot.config(q[k]), dq[k], ddq[k]) for k in range(len(q))]
    )
    tau += np.asarray(robot.model.damping) * dq + np.asarray(robot.model.friction) * np.sign(dq)
    lo, hi = robot.position_limits
    slack = 1 + FD_RTOL
    assert np.all(q >= np.where(np.isfinite(lo), limits.lower, -np.inf) - 1e-12)
    assert np.all(q <= np.where(np.isfinite(hi), limits.upper, np.inf) + 1e-12)
    assert np.all(limits.upper <= hi) and np.all(limits.lower >= lo)
    for name, x, lim in (
        ("speed", dq, robot.velocity_limit * limits.usage),
        ("accel", ddq, limits.accel),
        ("effort", tau, robot.effort_limit * limits.usage),
    ):
        assert np.all(np.abs(x).max(axis=0) <= lim * slack), (name, np.abs(x).max(axis=0), lim)
    for b in limits.bands:
        v = b.values(q)
        assert b.lower - 1e-12 <= v.min() and v.max() <= b.upper + 1e-12, b.name


@pytest.mark.parametrize("name", list(ROBOTS))
def test_design_respects_every_limit(designs, name):
    robot, _, result = designs[name]
    assert result.report.ok, result.report.violations()
    _independent_check(robot, result.limits, result.trajectory, result.series.period)
    _, dq0, _ = result.trajectory(0.0)
    np.testing.assert_array_equal(dq0, 0.0)  # cosines: at rest at t = 0
    assert all(math.isfinite(s) and s > 0 for s in result.sigma.values())
    assert result.excitation.identifiable_from is not None


@pytest.mark.parametrize(
    "name",  # six joints: the closed loop takes minutes here, so a slow system test
    [pytest.param(n, marks=pytest.mark.slow) if n == "ur5_payload" else n for n in ROBOTS],
)
def test_payloads_identified_in_a_short_simulation(designs, name, tmp_path):
    robot, _, result = designs[name]
    doc = scenario_document(result, robot, duration=SIM_DURATION_S, urdf=str(robot.urdf_path))
    path = tmp_path / "s.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    sc = load_scenario(path)
    np.testing.assert_array_equal(np.asarray(sc.initial.q), sc.trajectory(0.0)[0])
    summary = summarize(run_scenario(sc))
    assert set(summary.payloads) == set(result.links)
    for link, p in summary.payloads.items():
        m = p["mass_true_kg"]
        assert p["identifiable"], (link, p["reason"])
        assert abs(p["mass_hat_kg"] - m) < MASS_RTOL * m, (link, p)
        assert p["time_to_1pct_s"] is not None, (link, p)


def test_design_is_deterministic(designs):
    robot, response, result = designs["rassor"]
    again = design_excitation(robot, settings=DesignSettings.fast(), response=response)
    np.testing.assert_array_equal(again.series.amplitudes, result.series.amplitudes)
    np.testing.assert_array_equal(again.series.offsets, result.series.offsets)


def test_bands_are_data(designs):
    """The paper's robots get §V's bands by default; the others none; any band is a row."""
    for name, (robot, _, result) in designs.items():
        expected = {"q1 range", "drum tilt"} if robot.paper is not None else set()
        assert {b.name for b in result.limits.bands} == expected, name
    robot = designs["excavator_3dof"][0]
    band = LinearBand((1.0, 1.0, 0.0), -0.3, 0.0, "boom + stick")
    assert design_limits(robot, bands=[band]).bands == (band,)
    with pytest.raises(NonPhysicalParameterError, match="one per joint"):
        design_limits(robot, bands=[LinearBand((1.0, 1.0), 0.0, 1.0)])
    with pytest.raises(NonPhysicalParameterError, match="lower < upper"):
        LinearBand((1.0, 0.0, 0.0), 1.0, 0.0)


def test_limits_that_admit_nothing_raise(designs):
    robot, response, _ = designs["excavator_3dof"]
    weak = dataclasses.replace(design_limits(robot), effort=np.full(robot.nv, 1.0))
    with pytest.raises(NonPhysicalParameterError, match="holding the robot still"):
        design_excitation(robot, limits=weak, settings=DesignSettings.fast(), response=response)


def test_a_robot_without_payload_is_refused(ur5_urdf):
    robot = load_model(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), 9.81,
                       with_geometry=False)  # fmt: skip
    with pytest.raises(UrdfError, match="--payload-link"):
        PayloadResponse(robot)


def test_excitation_grows_with_the_horizon(designs):
    _, response, result = designs["rassor_full"]
    short = excitation(result.trajectory, response, horizon=2.0)
    long = result.excitation
    for a, b in zip(short.sigma[-1], long.sigma[-1], strict=True):
        assert b < a  # more data, smaller σ


# --- the command line --------------------------------------------------------------------------


def test_cli_writes_a_scenario_that_starts_at_rest(tmp_path, capsys):
    out, png = tmp_path / "s.toml", tmp_path / "exc.png"
    assert main(["excite", "--fast", "--quiet", "--out", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "predicted σ" in text and "every limit held" in text and "wrote scenario" in text
    data = tomllib.loads(out.read_text())
    assert data["robot"]["urdf"] == "rassor.urdf"  # a shipped URDF by its portable name
    sc = load_scenario(out)
    q0, dq0, _ = sc.trajectory(0.0)
    np.testing.assert_array_equal(np.asarray(data["initial"]["q"]), q0)
    np.testing.assert_array_equal(np.asarray(data["initial"]["dq"]), 0.0)
    np.testing.assert_array_equal(dq0, 0.0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exc.png", "s.toml"]  # no temp left


def test_cli_without_out_prints_a_loadable_scenario(tmp_path, capsys, monkeypatch, ur5_urdf):
    monkeypatch.chdir(tmp_path)
    args = ["excite", "--fast", "--quiet", "--urdf", str(ur5_urdf), "--gravity", "9.81",
            "--payload-link", "payload", "--horizon", "3"]  # fmt: skip
    assert main(args) == 0
    text = capsys.readouterr().out
    assert text.startswith("# written by `rassor-pin excite`")
    (tmp_path / "s.toml").write_text(text, encoding="utf-8")
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.robot.payload_links == ("payload",) and sc.robot.nv == 6


def test_cli_json_and_a_shipped_urdf_by_bare_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the shipped URDF is found from any folder
    args = [
        "excite",
        "--fast",
        "--quiet",
        "--json",
        "--urdf",
        "rassor_full.urdf",
        "--out",
        "s.toml",
    ]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["limits_ok"] is True and data["written"] == {"scenario": "s.toml"}
    assert set(data["excitation"]["sigma_kg_per_unit_torque_noise"]) == {
        "front_regolith", "rear_regolith"
    }  # fmt: skip
    assert data["scenario"]["robot"]["urdf"] == "rassor_full.urdf"
    assert load_scenario(tmp_path / "s.toml").robot.nv == 4


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--out", "{tmp}/missing/s.toml"], "--out {tmp}/missing/s.toml: the folder"),
        (["--out", "{urdf}"], "would overwrite the input"),
        (["--out", "{urdf}", "--force"], "would overwrite the input"),
        (["--plot", "{tmp}/f.jpg"], "--plot {tmp}/f.jpg: the figure is a PNG"),
        (["--out", "{tmp}/a.png", "--plot", "{tmp}/a.png"], "both name"),
        (["--urdf", "rassor_full.urdf", "--q1-range", "50", "60"], "--q1-range: rassor_full"),
        (["--urdf", "excavator_3dof.urdf", "--drum-tilt", "3"], "--drum-tilt: excavator"),
        (["--no-bands", "--drum-tilt", "3"], "--no-bands"),
        (["--q1-range", "63", "52"], "--q1-range 63 52"),
        (["--drum-tilt", "0"], "--drum-tilt 0"),
        (["--band", "1,0:0.2"], "--band '1,0:0.2': write C1"),
        (["--band", "1,0,0:0,1"], "3 coefficients for a robot of 2 joints"),
        (["--band", "1,0:1,0"], "lower < upper"),
        (["--max-accel", "1", "2", "3"], "--max-accel: 3 values"),
        (["--q-offset", "0", "0", "0"], "--q-offset 0.0 0.0 0.0"),
        (["--payload-link", "nolink"], "--payload-link nolink"),
        (["--urdf", "nothere.urdf"], "nothere.urdf: no such file"),
        (["--harmonics", "0"], "--harmonics 0"),
        (["--horizon", "0.3"], "--horizon 0.3"),
        (["--gravity", "1e9"], "--gravity"),
    ],
)
def test_cli_refuses_in_one_line(args, needle, tmp_path, capsys):
    urdf = str(urdf_path())
    filled = [a.format(tmp=tmp_path, urdf=urdf) for a in args]
    assert main(["excite", "--fast", "--quiet", *filled]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rassor-pin excite: error: ") and err.count("\n") == 1, err
    assert needle.format(tmp=tmp_path, urdf=urdf) in err, err
    assert "Traceback" not in err


def test_cli_never_overwrites_without_force(tmp_path, capsys):
    out = tmp_path / "s.toml"
    out.write_text("keep", encoding="utf-8")
    assert main(["excite", "--fast", "--quiet", "--out", str(out)]) == 2
    assert "exists already" in capsys.readouterr().err
    assert out.read_text() == "keep"
