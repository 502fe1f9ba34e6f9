"""Round trips: simulate → write_log → estimate, through the API and ``rassor-pin estimate``, on
the paper's arm, the two-drum RASSOR and the 3-joint excavator; excite → simulate → estimate
through the command line."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import robot_logs as rl
import tomli_w
import tomllib

from rassor_pin.cli import main
from rassor_pin.control.icl import IntegralWindow, window_batch
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.estimators import DEFAULT_ESTIMATOR
from rassor_pin.estimation.log import estimate_log
from rassor_pin.estimation.plausibility import gravity_torque
from rassor_pin.io.log_format import LogWarning
from rassor_pin.io.log_reading import read_log
from rassor_pin.io.log_writing import write_log, write_log_arrays
from rassor_pin.model.loading import load_model
from rassor_pin.model.variant import write_variant
from rassor_pin.sim.scenario import load_scenario
from rassor_pin.sim.scenario_parse import parse_scenario
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import simulate

MASS_TOL_EQ17_NOISE_FREE_KG = 1e-4
"""Eq. (17) on the paper's noise-free stack [kg] (measured 9.5e-6 kg: it divides by p̂2)."""
MASS_TOL_SAVGOL_REL = 3e-5
"""Noise-free round trip with q̇ from Savitzky–Golay, relative to the mass (old measured 1.6e-5
kg of the paper's 3 kg; ≤ 3e-6 on the others: their velocity-free windows)."""
RTOL_THETA_NOISE_FREE = 1e-5
"""θ̂ of the paper's noise-free round trip, relative (measured 1.2e-6)."""
NOISY = SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01, seed=7)
"""Sensor noise of the noisy round trip."""
NOISY_SIGMAS = 4.0
"""A noisy estimate (and every θ̂ entry) must lie within this many of its own σ ..."""
NOISY_MAX_STD_KG = {"rassor": 0.02, "rassor_full": 0.06, "excavator_3dof": 1.2}
"""... and σ must be informative [kg] (measured 18 g on the paper's 3 kg, 27 g on rassor_full's,
0.65 kg on the excavator's 60 kg)."""
NAIVE_FACTOR = 50.0
"""The naive (independent-window) variances are at least this much smaller than the honest
ones (windows overlap 200-fold)."""
RTOL_WINDOW = 1e-9
"""Vectorized window integrals vs IntegralWindow (cumulative sums vs running sums)."""
BIAS_PER_EFFORT = (0.05 / 80, 0.02 / 80)
"""Torque-sensor offsets of the offset round trip per effort limit, alternating over the
joints (the paper's arm: 0.05 and 0.02 N·m)."""
STACK_CHECK_S = 3.0
"""Duration of the stack comparison with the simulated controller [s]."""
RTOL_STACK = 1e-10
"""Replayed stack vs the controller's (measured 2e-13 relative)."""
VARIANT = {"arm_length": 0.35, "regolith_mass": 2.0, "com_offset": 0.1, "drum_mass": 6.0}
"""The variant of the shipped robot whose log is estimated with --urdf."""
OTHER_MASSES = {
    "rassor_full": {"front_regolith": 2.5, "rear_regolith": 1.5},
    "excavator_3dof": {"payload": 150.0},
}
"""Payload masses other than the URDF's, named on the command line with --payload-link."""
EXCITE_TOL_REL = 5e-5
"""Final online mass of a noise-free run of an excite-designed scenario, and the mass estimated
from its log.csv, relative (measured ≤ 1.3e-5, the paper's arm; ≤ 6.2e-6 the others)."""
EXCITE_NOISY_SIGMAS = 3.0
"""The same scenario, 4 s with noisy sensors: the masses within this many σ ..."""
EXCITE_NOISY_STD_REL = 0.01
"""... and σ below this fraction of the mass (measured 0.5 % on the paper's arm, whose design
keeps §V's arm band; 0.34 % on rassor_full)."""
EXCITE_SAMPLING_TOL = 1e-5
"""The design checks its limits on its own grid; the 20001-point check here finds speeds above
them by at most this fraction (measured 4.4e-7)."""
CLI_TOL_SAVGOL_REL = 3e-4
"""Relative error of a log without rate columns, through the CLI (measured 3e-5)."""

robots = pytest.mark.parametrize("name", rl.NAMES)


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Path]]:
    d = tmp_path_factory.mktemp("logs")
    out: dict[str, dict[str, Path]] = {}
    for name in rl.NAMES:
        out[name] = {}
        for kind, sensors, velocity in (
            ("clean", SensorModel(), True),
            ("clean_q_only", SensorModel(), False),
            ("noisy", NOISY, True),
        ):
            path = d / f"{name}_{kind}.csv"
            path.write_text(rl.log_text(name, sensors, velocity), encoding="utf-8")
            out[name][kind] = path
    return out


@pytest.fixture(scope="module")
def clean_estimates(logs):  # type: ignore[no-untyped-def]
    return {n: estimate_log(read_log(logs[n]["clean"], rl.robot(n)), rl.robot(n)) for n in logs}


def truth(name: str) -> dict[str, float]:
    return rl.robot(name).payload_masses()


def run_cli(capsys, argv):  # type: ignore[no-untyped-def]
    status = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return status, out, err


# --- the window integrals ---------------------------------------------------------------------


@robots
def test_vectorized_windows_equal_integral_window(logs, name: str) -> None:
    robot = rl.robot(name)
    log = read_log(logs[name]["noisy"], robot)  # noisy rates: many sign changes to integrate
    n, h, m = 200, log.dt, 1500
    q, dq, tau = log.q[:m], np.array(log.dq[:m]), np.array(log.tau[:m])
    reg = Regressor(robot)
    cols = reg.param.coulomb_columns
    P, Y4 = reg.momentum_y4_batch(q, dq)
    calY, calT, rev = window_batch(P, Y4, dq, tau[:-1], n, h, coulomb_columns=cols)
    window = IntegralWindow(n * h, h, robot.nv, reg.p, cols)
    for k in range(m):
        tau_prev = tau[k - 1] if k else tau[0]
        out = window.push(reg.momentum(q[k], dq[k]), reg.Y4(q[k], dq[k]), dq[k], tau_prev)
        if k <= n:
            assert out is None, f"{k=}"
            continue
        Y_ref, T_ref = out
        j = k - n - 1
        np.testing.assert_allclose(calY[j], Y_ref, rtol=0, atol=RTOL_WINDOW * np.abs(Y_ref).max())
        np.testing.assert_allclose(calT[j], T_ref, rtol=RTOL_WINDOW, atol=1e-14)
        assert tuple(rev[j]) == window.reversals_per_joint, f"{k=}"


# --- round trips ------------------------------------------------------------------------------


@robots
def test_noise_free_round_trip_recovers_the_masses(clean_estimates, name: str) -> None:
    e, robot, spec = clean_estimates[name], rl.robot(name), rl.ROBOTS[name]
    assert e.identifiable and e.default_estimator == DEFAULT_ESTIMATOR
    assert set(e.payloads) == set(robot.payload_links)
    for link, m in truth(name).items():
        est, icl = e.payloads[link], e.payloads_icl[link]
        assert est.identifiable and abs(est.kg - m) < spec.noise_free_kg, f"{link=} {est=}"
        assert abs(est.kg - m) < NOISY_SIGMAS * est.std_kg, f"{link=} {est=}"
        assert icl.identifiable and abs(icl.kg - m) < spec.noise_free_kg, f"{link=} {icl=}"
    assert e.excitation_time is not None and 0 < e.excitation_time < spec.duration
    assert e.lambda_min >= e.gains.policy.lambda_stop
    assert e.condition_number < 1e3 and e.advice == ""
    assert e.samples_used == round(spec.duration * 1000)  # n − 1 rows of the run
    if robot.paper is not None:
        m = truth(name)["regolith"]
        for est in ("g1", "physical_nooffset"):
            assert abs(e.estimators[est].kg - m) < spec.noise_free_kg, est
        assert abs(e.estimators["eq17"].kg - m) < MASS_TOL_EQ17_NOISE_FREE_KG
        theta = e.param.theta_of(robot)
        np.testing.assert_allclose(e.theta_ls, theta, rtol=RTOL_THETA_NOISE_FREE, atol=0)


@robots
def test_replay_stack_equals_the_simulated_controllers(name: str, tmp_path: Path) -> None:
    """A log of a run one period longer holds exactly the samples (and windows) of the shorter
    run, whose controller built its own stack online."""
    robot = rl.robot(name)
    short = rl.run(name, duration=STACK_CHECK_S)
    longer = rl.run(name, duration=STACK_CHECK_S + 1e-3)
    e = estimate_log(read_log(write_log(longer, tmp_path / "log.csv"), robot), robot)
    w, p = e.gains.policy.data_gain * e.dt, short.S.shape[0]
    assert e.windows_used == short.stack_points
    S_max, b_max = np.abs(short.S).max(), np.abs(short.b).max()
    assert np.abs(w * e.windows.S[:p, :p] - short.S).max() <= RTOL_STACK * S_max
    assert np.abs(w * e.windows.b[:p] - short.b).max() <= RTOL_STACK * b_max


@robots
def test_noise_free_round_trip_with_estimated_rates(logs, name: str) -> None:
    robot = rl.robot(name)
    log = read_log(logs[name]["clean_q_only"], robot)
    assert log.velocity_source == "savgol"
    e = estimate_log(log, robot, run_icl=False)
    assert e.identifiable and e.theta_icl is None and e.payloads_icl == {}
    for link, m in truth(name).items():
        assert abs(e.payloads[link].kg - m) < MASS_TOL_SAVGOL_REL * m, f"{link=} {e.payloads=}"


@robots
def test_noisy_round_trip_is_within_its_uncertainty(logs, name: str) -> None:
    robot = rl.robot(name)
    e = estimate_log(read_log(logs[name]["noisy"], robot), robot)
    assert e.identifiable
    for link, m in truth(name).items():
        est = e.payloads[link]
        assert est.identifiable and 0 < est.std_kg < NOISY_MAX_STD_KG[name], f"{link=} {est=}"
        assert abs(est.kg - m) < NOISY_SIGMAS * est.std_kg, f"{link=} {est=}"
    z = (e.theta_ls - e.param.theta_of(robot)) / e.theta_std
    assert np.all(np.abs(z) < NOISY_SIGMAS), dict(zip(e.param.names, z.round(2), strict=True))
    # the naive covariance would claim far more precision than the data have
    assert np.all(np.diag(e.theta_cov_naive) < np.diag(e.theta_cov) / NAIVE_FACTOR)


@robots
def test_a_torque_sensor_offset_is_estimated_not_weighed(name: str, tmp_path: Path) -> None:
    robot = rl.robot(name)
    effort = robot.effort_limit
    bias = tuple(effort[j] * BIAS_PER_EFFORT[j % 2] for j in range(robot.nv))
    run = rl.run(name, SensorModel(tau_bias=bias))
    log = read_log(write_log(run, tmp_path / "bias.csv"), robot)
    e = estimate_log(log, robot, run_icl=False)
    for link, m in truth(name).items():
        est = e.payloads[link]
        assert abs(est.kg - m) < rl.ROBOTS[name].noise_free_kg, f"{link=} {est=}"
    d = e.mass.details
    for j in range(robot.nv):
        got = d[f"tau_offset{j + 1}_Nm"]
        assert got == pytest.approx(bias[j], abs=rl.ROBOTS[name].offset_Nm), f"{j=}"
    if robot.paper is not None:
        plain = estimate_log(log, robot, run_icl=False, tau_offsets=False)
        # without offset columns the offset makes θ_LS unphysical (p2 = 0.0011 for 0.068 kg·m²):
        # no mass rather than a wrong one (the physical estimator would read ~170 g too much)
        # or fits this robot far worse than a free fit (the consistency verdict)
        why = ("not a physical", "cannot come from this robot")
        assert not plain.mass.identifiable and any(w in plain.advice for w in why), plain.advice


@robots
def test_a_gap_splits_but_the_estimate_holds(name: str, tmp_path: Path) -> None:
    robot, res = rl.robot(name), rl.run(name)
    n = len(res.t)
    keep = np.ones(n - 1, dtype=bool)
    keep[4000:4500] = False  # 0.5 s of lost samples
    p = write_log_arrays(
        tmp_path / "gap.csv",
        res.t[: n - 1][keep],
        res.q_meas[: n - 1][keep],
        res.tau_meas[1:][keep],
        res.dq_meas[: n - 1][keep],
        joint_units=robot.joint_units,
    )
    log = read_log(p, robot)
    assert len(log.segments) == 2
    e = estimate_log(log, robot, run_icl=False)
    for link, m in truth(name).items():
        assert abs(e.payloads[link].kg - m) < rl.ROBOTS[name].noise_free_kg, link


@robots
def test_too_short_a_log_is_not_identifiable(name: str, tmp_path: Path) -> None:
    robot, res = rl.robot(name), rl.run(name)
    p = write_log_arrays(
        tmp_path / "short.csv",
        res.t[:150],
        res.q_meas[:150],
        res.tau_meas[1:151],
        res.dq_meas[:150],
    )
    e = estimate_log(read_log(p, robot), robot)
    assert not e.identifiable and e.windows_used == 0
    assert "no complete window" in e.advice
    motion = "paper's trajectory" if robot.paper is not None else "rassor-pin excite"
    assert motion in e.advice, e.advice
    assert all(math.isnan(m.kg) and not m.identifiable for m in e.payloads.values())
    d = e.to_dict()
    assert d["identifiable"] is False
    assert all(p["mass_kg"] is None for p in d["payloads"].values())
    assert ("m_reg_hat_kg" in d) == (len(d["payloads"]) == 1)


@robots
def test_a_robot_at_rest_is_not_identifiable(name: str, tmp_path: Path) -> None:
    robot = rl.robot(name)
    lo, hi = robot.position_limits
    q = np.tile(0.5 * (lo + hi), (3000, 1))
    tau = gravity_torque(q[:1], robot).repeat(3000, axis=0)
    p = write_log_arrays(tmp_path / "rest.csv", np.arange(3000) * 1e-3, q, tau, np.zeros_like(q))
    e = estimate_log(read_log(p, robot), robot, run_icl=False)
    assert not e.identifiable
    assert "not identifiable" in e.advice
    words = ("accelerate", "range", "speeds", "directions", "excite")
    assert any(s in e.advice for s in words), e.advice


def test_variant_round_trip_through_the_cli(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    urdf = tmp_path / "variant.urdf"
    variant = write_variant(urdf, **VARIANT)
    robot = load_model(urdf, with_geometry=False)
    assert robot.payload_masses() == {"regolith": pytest.approx(VARIANT["regolith_mass"])}
    run = simulate(robot, rl.trajectory(robot), duration=rl.ROBOTS["rassor"].duration)
    log = write_log(run, tmp_path / "variant.csv")
    status, out, err = run_cli(
        capsys, ["estimate", str(log), "--urdf", str(urdf), "--json", "--quiet", "--no-icl"]
    )
    assert status == 0, err
    obj = json.loads(out)
    assert abs(obj["m_reg_hat_kg"] - VARIANT["regolith_mass"]) < rl.ROBOTS["rassor"].noise_free_kg
    assert obj["urdf"] == str(urdf)
    # the shipped model on the variant's log is wrong, and the estimate says something else
    status, out, _ = run_cli(capsys, ["estimate", str(log), "--json", "--quiet", "--no-icl"])
    wrong = json.loads(out)["m_reg_hat_kg"]
    assert wrong is None or abs(wrong - VARIANT["regolith_mass"]) > 0.05
    assert variant.robot.require_paper().constants.a1 == pytest.approx(VARIANT["arm_length"])


# --- the command line ---------------------------------------------------------------------


def _robot_args(name: str) -> list[str]:
    """The paper's arm by default (lunar g assumed); the others named with --urdf --gravity."""
    return [] if name == "rassor" else rl.urdf_args(name)


@robots
def test_cli_json_is_one_object_with_the_documented_keys(logs, capsys, name: str) -> None:  # type: ignore[no-untyped-def]
    # no --quiet: the progress bar goes to stderr, and only to a terminal
    argv = ["estimate", str(logs[name]["clean"]), *_robot_args(name), "--json"]
    status, out, err = run_cli(capsys, argv)
    assert status == 0, err
    obj = json.loads(out)
    assert "it/s" not in err and "sample/s" not in err
    keys = ("payloads", "theta_hat", "theta_std", "lambda_min", "samples_used", "estimators")
    keys += ("notes", "excitation_time_s", "condition_number", "theta_hat_icl", "joints")
    for key in keys:
        assert key in obj, key
    robot = rl.robot(name)
    assert obj["joints"] == list(robot.joint_names)
    assert list(obj["theta_hat"]) == list(Regressor(robot).param.names)
    for link, m in truth(name).items():
        p = obj["payloads"][link]
        assert set(p) >= {"mass_kg", "std_kg", "identifiable", "reason", "mass_icl_kg"}
        assert abs(p["mass_kg"] - m) < rl.ROBOTS[name].noise_free_kg, f"{link=} {p=}"
    one = len(robot.payload_links) == 1
    assert ("m_reg_hat_kg" in obj) == one and ("m_reg_std_kg" in obj) == one
    paper = {"eq17", DEFAULT_ESTIMATOR} if robot.paper is not None else set()
    assert set(obj["estimators"]) >= {DEFAULT_ESTIMATOR, "physical_nooffset"} | paper
    for est in obj["estimators"].values():
        assert set(est) >= {"mass_kg", "std_kg", "identifiable"}
    assert any("gradient = 0" in n for n in obj["notes"])
    assert any("lunar" in n for n in obj["notes"]) == (name == "rassor")  # g not given


@pytest.mark.parametrize("name", ["rassor", "rassor_full"])
def test_cli_text_and_out_dir(logs, capsys, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    out_dir = tmp_path / "est"
    argv = ["estimate", str(logs[name]["clean"]), *_robot_args(name), "--out", str(out_dir)]
    status, out, err = run_cli(capsys, [*argv, "--quiet", "--no-icl"])
    assert status == 0, err
    for link in truth(name):
        assert f"payload {link!r} (physical): " in out, out
    assert "files written" in out
    for file in ("estimate.json", "mass.png", "residuals.png"):
        assert (out_dir / file).stat().st_size > 0, file
    saved = json.loads((out_dir / "estimate.json").read_text())
    assert saved["identifiable"] is True and saved["theta_hat_icl"] is None


@robots
def test_cli_bad_log_is_a_clean_error(tmp_path: Path, capsys, name: str) -> None:  # type: ignore[no-untyped-def]
    n = rl.robot(name).nv
    p = tmp_path / "bad.csv"
    header = ["time", *(f"q{j + 1}_rad" for j in range(n)), *(f"tau{j + 1}_Nm" for j in range(n))]
    p.write_text(",".join(header) + "\n" + ",".join(["0"] * len(header)) + "\n")
    argv = ["estimate", str(p), *_robot_args(name), "--json", "--quiet"]
    status, out, err = run_cli(capsys, argv)
    assert status == 2 and out == ""
    assert err.startswith("rassor-pin estimate: error:") and "'t_s'" in err and "time" in err
    p.write_text("t_s,q1_rad,tau1_Nm\n0,0,0\n0.001,0,0\n")
    status, out, err = run_cli(capsys, argv)
    assert status == 2 and out == "" and f"{n}-joint robot" in err and "missing" in err, err


@robots
def test_cli_bad_window_and_missing_file(tmp_path: Path, capsys, name: str) -> None:  # type: ignore[no-untyped-def]
    argv = ["estimate", str(tmp_path / "x.csv"), *_robot_args(name), "--quiet"]
    status, _, err = run_cli(capsys, argv)
    assert status == 2 and "no such file" in err
    status, _, err = run_cli(capsys, [*argv, "--window", "0"])
    assert status == 2 and "--window" in err


@robots
def test_cli_reports_log_warnings_on_stderr(tmp_path: Path, capsys, name: str) -> None:  # type: ignore[no-untyped-def]
    robot = rl.robot(name)
    t = np.arange(3000) * 1e-3
    lo, hi = robot.position_limits
    mid = 0.5 * (lo + hi)
    q = np.degrees(mid + 0.1 * np.cos(np.outer(t, 1.0 + 0.3 * np.arange(robot.nv))))
    tau = gravity_torque(q, robot)  # what the misread angles would need: a plausible scale
    p = write_log_arrays(tmp_path / "deg.csv", t, q, tau)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)  # the CLI must not leak Python warnings
        argv = ["estimate", str(p), *_robot_args(name), "--json", "--quiet"]
        status, out, err = run_cli(capsys, argv)
    assert status == 0, err
    obj = json.loads(out)
    assert any("degrees" in w for w in obj["warnings"])
    assert "warning:" in err and "π/180" in err
    status, _, err = run_cli(capsys, [*argv, "--strict"])
    assert status == 2 and "degrees" in err


@robots
def test_estimate_json_roundtrips_through_file(clean_estimates, tmp_path: Path, name: str) -> None:
    from rassor_pin.io.results import write_estimate

    e = clean_estimates[name]
    paths = write_estimate(e, tmp_path)
    assert [p.name for p in paths] == ["estimate.json"]
    obj = json.loads(Path(paths[0]).read_text())
    assert obj["samples_used"] == e.samples_used
    for link, est in e.payloads.items():
        assert obj["payloads"][link]["std_kg"] == pytest.approx(est.std_kg)


@pytest.mark.parametrize("name", list(OTHER_MASSES))
def test_cli_estimates_named_payload_links(tmp_path: Path, capsys, name: str) -> None:  # type: ignore[no-untyped-def]
    """Masses other than the URDF's, the payload links named on the command line; the log with
    and without rate columns."""
    masses = OTHER_MASSES[name]
    res = rl.run(name, masses=tuple(masses.items()))
    links = [a for link in masses for a in ("--payload-link", link)]
    for velocity, tol in ((True, rl.ROBOTS[name].noise_free_kg), (False, None)):
        log = write_log(res, tmp_path / f"log_{velocity}.csv", velocity=velocity)
        argv = ["estimate", str(log), *rl.urdf_args(name), *links, "--json", "--quiet", "--no-icl"]
        status, out, err = run_cli(capsys, argv)
        assert status == 0, err
        obj = json.loads(out)
        assert list(obj["payloads"]) == list(masses)
        for link, m in masses.items():
            got = obj["payloads"][link]["mass_kg"]
            assert abs(got - m) < (tol or CLI_TOL_SAVGOL_REL * m), f"{link=} {obj['payloads']=}"


# --- excite → simulate → estimate, all through the command line -------------------------------


@pytest.mark.slow
@robots
def test_excite_simulate_estimate(tmp_path: Path, capsys, name: str) -> None:  # type: ignore[no-untyped-def]
    """The scenario excite writes: inside the URDF's limits (used at the design's fraction),
    read back unchanged; simulated with --out, its payloads within 1 % by 10 s; its log.csv
    estimated back."""
    robot, spec = rl.robot(name), rl.ROBOTS[name]
    scen = tmp_path / "s.toml"
    argv = ["excite", *rl.urdf_args(name), "--fast", "--quiet", "--json", "--out", str(scen)]
    status, out, err = run_cli(capsys, argv)
    assert status == 0, err
    design = json.loads(out)
    assert design["limits_ok"] and max(design["fraction_used"].values()) <= 1 + 1e-9, design
    usage = design["limits"]["usage"]
    sc = load_scenario(scen)
    assert sc.robot.gravity == spec.gravity and sc.robot.payload_links == robot.payload_links
    again = parse_scenario(tomllib.loads(sc.to_toml()), scen)
    assert again.to_dict() == sc.to_dict()
    lo, hi = robot.position_limits
    q, dq, _ = sc.trajectory.evaluate(np.linspace(0, sc.run.duration, 20001))
    assert np.all(q >= lo) and np.all(q <= hi)
    assert np.all(np.abs(dq) <= usage * robot.velocity_limit * (1 + EXCITE_SAMPLING_TOL))
    run = ["--out", str(tmp_path / "run"), "--no-figures"]
    status, out, err = run_cli(capsys, ["simulate", "--scenario", str(scen), *run, "--json"])
    assert status == 0, err
    for link, p in json.loads(out)["payloads"].items():
        assert p["time_to_1pct_s"] is not None and p["time_to_1pct_s"] < 10.0, f"{link=} {p=}"
        m = p["mass_true_kg"]
        assert abs(p["mass_hat_kg"] - m) < EXCITE_TOL_REL * m, f"{link=} {p=}"
    log = str(tmp_path / "run" / "log.csv")
    argv = ["estimate", log, *rl.urdf_args(name), "--json", "--quiet", "--no-icl"]
    status, out, err = run_cli(capsys, argv)
    assert status == 0, err
    for link, m in truth(name).items():
        got = json.loads(out)["payloads"][link]["mass_kg"]
        assert abs(got - m) < EXCITE_TOL_REL * m, f"{link=} {got=}"
    # 4 s of the scenario with noisy sensors and other masses
    data = tomllib.loads(scen.read_text())
    data["robot"]["payload_masses"] = {link: 2.0 for link in robot.payload_links}
    data["run"]["duration"] = 4.0
    data["sensors"] = {"q_noise_std": 1e-4, "dq_noise_std": 1e-3, "tau_noise_std": 0.01, "seed": 3}
    scen.write_text(tomli_w.dumps(data))
    status, out, err = run_cli(capsys, ["simulate", "--scenario", str(scen), "--json", "--quiet"])
    assert status == 0, err
    for link, p in json.loads(out)["payloads"].items():
        assert p["mass_true_kg"] == 2.0 and p["time_to_1pct_s"] < 4.0, f"{link=} {p=}"
        assert 0 < p["mass_std_kg"] < EXCITE_NOISY_STD_REL * 2.0, f"{link=} {p=}"
        assert abs(p["mass_hat_kg"] - 2.0) < EXCITE_NOISY_SIGMAS * p["mass_std_kg"], f"{p=}"
