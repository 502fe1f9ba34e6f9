"""Round trips: simulate → write_log → estimate, through the API and ``rassor-pin estimate``."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import urdf_factory as uf

from rassor_pin.cli import main
from rassor_pin.control.icl import IntegralWindow, window_batch
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.dynamics.regressor import Regressor, RegressorBlocks
from rassor_pin.dynamics.regressor import batch_regressors as regressors
from rassor_pin.estimation.log import estimate_log
from rassor_pin.estimation.payload import DEFAULT_ESTIMATOR
from rassor_pin.io.datalog import LogWarning, read_log, write_log, write_log_arrays
from rassor_pin.model.loading import load_model
from rassor_pin.model.variant import write_variant
from rassor_pin.params import THETA_NAMES
from rassor_pin.sim.simulation import SensorModel, simulate

DURATION_S = 10.0
"""Simulated time of the round trips [s]: the paper's trajectory excites θ by ~7.5 s."""
MASS_TOL_NOISE_FREE_KG = 1e-5
"""Noise-free round trip, rates logged: the default estimator's regolith mass [kg] (measured
1.2e-6 kg on the paper's 10 s run, also with a gap, a torque offset, a variant, via the CLI;
2.4e-8 kg from the replayed ICL θ̂; g1 and physical_nooffset 5e-8 kg)."""
MASS_TOL_EQ17_NOISE_FREE_KG = 1e-4
"""Eq. (17) on the same stack [kg] (measured 9.5e-6 kg: it divides by the small p̂2)."""
MASS_TOL_SAVGOL_KG = 1e-4
"""Noise-free round trip with q̇ from Savitzky–Golay [kg] (measured 1.6e-5 kg)."""
RTOL_THETA_NOISE_FREE = 1e-5
"""θ̂ of the noise-free round trip, relative (measured 1.2e-6)."""
ATOL_TAU_OFFSET_NM = 3e-6
"""Estimated torque-sensor offsets [N·m] (measured 2.9e-7 N·m on joint 1, 5.6e-8 on joint 2)."""
NOISY = SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01, seed=7)
"""Sensor noise of the noisy round trip."""
NOISY_SIGMAS = 4.0
"""The noisy estimate must lie within this many of its own standard deviations ..."""
NOISY_MAX_STD_KG = 0.02
"""... and the standard deviation must be informative (measured: ~6 g)."""
RTOL_WINDOW = 1e-9
"""Vectorized window integrals vs IntegralWindow (cumulative sums vs running sums)."""
RTOL_BLOCKS = 1e-10
"""Trigonometric form of the regressor blocks vs Pinocchio."""
TAU_BIAS = (0.05, 0.02)
"""Torque-sensor offsets of the offset round trip [N·m]."""
STACK_CHECK_S = 3.0
"""Duration of the stack comparison with the simulated controller [s]."""
RTOL_STACK = 1e-10
"""Replayed stack vs the controller's (measured 2e-13 relative)."""
VARIANT = {"arm_length": 0.35, "regolith_mass": 2.0, "com_offset": 0.1, "drum_mass": 6.0}
"""The variant of the shipped robot whose log is estimated with --urdf."""


@pytest.fixture(scope="module")
def ship():
    return load_model(with_geometry=False)


@pytest.fixture(scope="module")
def clean_run(ship):
    return simulate(ship, paper_trajectory(), duration=DURATION_S)


@pytest.fixture(scope="module")
def noisy_run(ship):
    return simulate(ship, paper_trajectory(), duration=DURATION_S, sensors=NOISY)


@pytest.fixture(scope="module")
def logs(clean_run, noisy_run, tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    return {
        "clean": write_log(clean_run, d / "clean.csv"),
        "clean_q_only": write_log(clean_run, d / "clean_q.csv", velocity=False),
        "noisy": write_log(noisy_run, d / "noisy.csv"),
    }


@pytest.fixture(scope="module")
def clean_estimate(logs, ship):
    return estimate_log(read_log(logs["clean"]), ship)


def run_cli(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return status, out, err


# --- the maths ----------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["shipped", "inertia_variant", "double_pendulum"])
def test_trig_regressor_blocks_equal_pinocchio(which, rng):
    robot = {
        "shipped": lambda: load_model(with_geometry=False),
        "inertia_variant": lambda: load_model(
            urdf_string=uf.inertia_variant(), with_geometry=False
        ),
        "double_pendulum": lambda: load_model(
            uf.DOUBLE_PENDULUM_URDF, 9.81, q_offset=(math.pi / 2, 0.0), with_geometry=False
        ),
    }[which]()
    blocks = RegressorBlocks(robot)
    assert blocks.vectorized, blocks.fit_error
    q = rng.uniform(-4, 4, (50, 2))
    dq = rng.uniform(-2, 2, (50, 2))
    inertial, gravity = blocks(q)
    P, Y4 = regressors(inertial, gravity, dq)
    reg = Regressor(robot)
    for k in range(q.shape[0]):
        b = reg.basis(q[k])
        scale = np.abs(b.inertial).max() + np.abs(b.gravity).max()
        np.testing.assert_allclose(inertial[k], b.inertial, rtol=0, atol=RTOL_BLOCKS * scale)
        np.testing.assert_allclose(gravity[k], b.gravity, rtol=0, atol=RTOL_BLOCKS * scale)
        np.testing.assert_allclose(P[k], b.momentum(dq[k]), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(Y4[k], b.Y4(dq[k]), rtol=1e-9, atol=1e-12)


def test_vectorized_windows_equal_integral_window(logs, ship):
    log = read_log(logs["noisy"])  # noisy rates: many sign changes to integrate
    n, h = 200, log.dt
    m = 1500
    q, dq, tau = log.q[:m], np.array(log.dq[:m]), np.array(log.tau[:m])
    inertial, gravity = RegressorBlocks(ship)(q)
    P, Y4 = regressors(inertial, gravity, dq)
    calY, calT, rev = window_batch(P, Y4, dq, tau[:-1], n, h)  # windows ending at t > Δt
    window = IntegralWindow(n * h, h)
    reg = Regressor(ship)
    for k in range(m):
        b = reg.basis(q[k])
        out = window.push(b.momentum(dq[k]), b.Y4(dq[k]), dq[k], tau[k - 1] if k else tau[0])
        if k <= n:
            assert out is None, f"{k=}"
            continue
        Y_ref, T_ref = out
        scale = np.abs(Y_ref).max()
        j = k - n - 1
        np.testing.assert_allclose(calY[j], Y_ref, rtol=0, atol=RTOL_WINDOW * scale)
        np.testing.assert_allclose(calT[j], T_ref, rtol=RTOL_WINDOW, atol=1e-14)
        assert tuple(rev[j]) == window.reversals_per_joint, f"{k=}"


# --- round trips --------------------------------------------------------------------------


def test_noise_free_round_trip_recovers_the_mass(clean_estimate, ship):
    e = clean_estimate
    assert e.identifiable and e.default_estimator == DEFAULT_ESTIMATOR
    assert abs(e.mass.kg - ship.m_reg) < MASS_TOL_NOISE_FREE_KG
    icl = e.masses_icl[DEFAULT_ESTIMATOR]
    assert icl.identifiable and abs(icl.kg - ship.m_reg) < MASS_TOL_NOISE_FREE_KG
    for name in ("g1", "physical_nooffset"):
        assert abs(e.masses[name].kg - ship.m_reg) < MASS_TOL_NOISE_FREE_KG, name
    eq17 = e.masses["eq17"].kg
    assert abs(eq17 - ship.m_reg) < MASS_TOL_EQ17_NOISE_FREE_KG, f"{eq17=}"
    np.testing.assert_allclose(e.theta_ls, ship.theta, rtol=RTOL_THETA_NOISE_FREE, atol=0)
    assert e.excitation_time is not None and 0 < e.excitation_time < DURATION_S
    assert e.lambda_min >= e.gains.policy.lambda_stop
    assert e.condition_number < 1e3 and e.advice == ""
    assert e.samples_used == int(DURATION_S * 1000)  # n − 1 rows of a 10 s run


def test_replay_stack_equals_the_simulated_controllers(ship, tmp_path):
    # A log of a run one period longer holds exactly the samples (and windows) of the shorter
    # run, whose controller built its own stack online.
    short = simulate(ship, paper_trajectory(), duration=STACK_CHECK_S)
    longer = simulate(ship, paper_trajectory(), duration=STACK_CHECK_S + 1e-3)
    e = estimate_log(read_log(write_log(longer, tmp_path / "log.csv")), ship)
    w = e.gains.policy.data_gain * e.dt
    assert e.windows_used == short.stack_points
    np.testing.assert_allclose(w * e.stack.S[:9, :9], short.S, rtol=0, atol=RTOL_STACK * 1e3)
    scale_b = np.abs(short.b).max()
    np.testing.assert_allclose(w * e.stack.b[:9], short.b, rtol=0, atol=RTOL_STACK * scale_b)
    S_max = np.abs(short.S).max()
    assert np.abs(w * e.stack.S[:9, :9] - short.S).max() <= RTOL_STACK * S_max


def test_noise_free_round_trip_with_estimated_rates(logs, ship):
    log = read_log(logs["clean_q_only"])
    assert log.velocity_source == "savgol"
    e = estimate_log(log, ship, run_icl=False)
    assert e.identifiable
    assert abs(e.mass.kg - ship.m_reg) < MASS_TOL_SAVGOL_KG, f"{e.mass.kg=}"
    assert e.theta_icl is None and e.masses_icl == {}


def test_noisy_round_trip_is_within_its_uncertainty(logs, ship):
    e = estimate_log(read_log(logs["noisy"]), ship)
    m = e.mass
    assert e.identifiable and m.identifiable
    assert 0 < m.std_kg < NOISY_MAX_STD_KG
    assert abs(m.kg - ship.m_reg) < NOISY_SIGMAS * m.std_kg
    z = (e.theta_ls - ship.theta) / e.theta_std
    assert np.all(np.abs(z) < NOISY_SIGMAS), dict(zip(THETA_NAMES, z.round(2), strict=True))
    # the naive covariance would claim far more precision than the data have
    assert np.all(np.diag(e.theta_cov_naive) < np.diag(e.theta_cov) / 50)


def test_a_torque_sensor_offset_is_estimated_not_weighed(ship, tmp_path):
    run = simulate(
        ship, paper_trajectory(), duration=DURATION_S, sensors=SensorModel(tau_bias=TAU_BIAS)
    )
    log = read_log(write_log(run, tmp_path / "bias.csv"))
    e = estimate_log(log, ship, run_icl=False)
    assert abs(e.mass.kg - ship.m_reg) < MASS_TOL_NOISE_FREE_KG
    d = e.mass.details
    assert d["tau_offset1_Nm"] == pytest.approx(TAU_BIAS[0], abs=ATOL_TAU_OFFSET_NM)
    assert d["tau_offset2_Nm"] == pytest.approx(TAU_BIAS[1], abs=ATOL_TAU_OFFSET_NM)
    plain = estimate_log(log, ship, run_icl=False, tau_offsets=False)
    assert abs(plain.mass.kg - ship.m_reg) > 0.1  # the offset read as ~170 g of regolith


def test_a_gap_splits_but_the_estimate_holds(clean_run, ship, tmp_path):
    n = len(clean_run.t)
    t = clean_run.t[: n - 1].copy()
    keep = np.ones(n - 1, dtype=bool)
    keep[4000:4500] = False  # 0.5 s of lost samples
    p = write_log_arrays(
        tmp_path / "gap.csv",
        t[keep],
        clean_run.q_meas[: n - 1][keep],
        clean_run.tau_meas[1:][keep],
        clean_run.dq_meas[: n - 1][keep],
    )
    log = read_log(p)
    assert len(log.segments) == 2
    e = estimate_log(log, ship, run_icl=False)
    assert abs(e.mass.kg - ship.m_reg) < MASS_TOL_NOISE_FREE_KG


def test_too_short_a_log_is_not_identifiable(clean_run, ship, tmp_path):
    p = write_log_arrays(
        tmp_path / "short.csv",
        clean_run.t[:150],
        clean_run.q_meas[:150],
        clean_run.tau_meas[1:151],
        clean_run.dq_meas[:150],
    )
    e = estimate_log(read_log(p), ship)
    assert not e.identifiable and e.windows_used == 0
    assert "no complete window" in e.advice and "paper's trajectory" in e.advice
    assert math.isnan(e.mass.kg) and not e.mass.identifiable
    d = e.to_dict()
    assert d["m_reg_hat_kg"] is None and d["identifiable"] is False


def test_a_robot_at_rest_is_not_identifiable(ship, tmp_path):
    t = np.arange(3000) * 1e-3
    q = np.tile([0.5, -2.0], (t.size, 1))
    tau = np.tile([5.0, 0.1], (t.size, 1))
    p = write_log_arrays(tmp_path / "rest.csv", t, q, tau, np.zeros_like(q))
    e = estimate_log(read_log(p), ship, run_icl=False)
    assert not e.identifiable
    assert "not identifiable" in e.advice
    assert any(s in e.advice for s in ("accelerate", "range", "speeds", "directions"))


def test_variant_round_trip_through_the_cli(tmp_path, capsys):
    urdf = tmp_path / "variant.urdf"
    variant = write_variant(urdf, **VARIANT)
    robot = load_model(urdf, with_geometry=False)
    assert robot.m_reg == pytest.approx(VARIANT["regolith_mass"])
    run = simulate(robot, paper_trajectory(), duration=DURATION_S)
    log = write_log(run, tmp_path / "variant.csv")
    status, out, err = run_cli(
        capsys, ["estimate", str(log), "--urdf", str(urdf), "--json", "--quiet", "--no-icl"]
    )
    assert status == 0, err
    obj = json.loads(out)
    assert abs(obj["m_reg_hat_kg"] - VARIANT["regolith_mass"]) < MASS_TOL_NOISE_FREE_KG
    assert obj["urdf"] == str(urdf)
    # the shipped model on the variant's log is wrong, and the estimate says something else
    status, out, _ = run_cli(capsys, ["estimate", str(log), "--json", "--quiet", "--no-icl"])
    wrong = json.loads(out)["m_reg_hat_kg"]
    assert wrong is None or abs(wrong - VARIANT["regolith_mass"]) > 0.05
    assert variant.robot.constants.a1 == pytest.approx(VARIANT["arm_length"])


# --- the command line ---------------------------------------------------------------------


def test_cli_json_is_one_object_with_the_documented_keys(logs, capsys, ship):
    # no --quiet: the progress bar goes to stderr, and only to a terminal
    status, out, err = run_cli(capsys, ["estimate", str(logs["clean"]), "--json"])
    assert status == 0, err
    obj = json.loads(out)
    assert "it/s" not in err and "sample/s" not in err
    for key in (
        "m_reg_hat_kg",
        "m_reg_std_kg",
        "theta_hat",
        "lambda_min",
        "samples_used",
        "estimators",
        "notes",
        "excitation_time_s",
        "condition_number",
        "theta_hat_icl",
    ):
        assert key in obj, key
    assert list(obj["theta_hat"]) == list(THETA_NAMES)
    assert abs(obj["m_reg_hat_kg"] - ship.m_reg) < MASS_TOL_NOISE_FREE_KG
    assert set(obj["estimators"]) >= {"eq17", DEFAULT_ESTIMATOR}
    for est in obj["estimators"].values():
        assert set(est) >= {"kg", "std_kg", "identifiable"}
    assert any("gradient = 0" in n for n in obj["notes"])
    assert any("lunar" in n for n in obj["notes"])  # g was not given


def test_cli_text_and_out_dir(logs, capsys, tmp_path):
    out_dir = tmp_path / "est"
    status, out, err = run_cli(
        capsys, ["estimate", str(logs["clean"]), "--out", str(out_dir), "--quiet", "--no-icl"]
    )
    assert status == 0, err
    assert "regolith mass" in out and "files written" in out
    for name in ("estimate.json", "mass.png", "residuals.png"):
        assert (out_dir / name).stat().st_size > 0, name
    saved = json.loads((out_dir / "estimate.json").read_text())
    assert saved["identifiable"] is True and saved["theta_hat_icl"] is None


def test_cli_bad_log_is_a_clean_error(tmp_path, capsys):
    p = tmp_path / "bad.csv"
    p.write_text("time,q1_rad,q2_rad,tau1_Nm,tau2_Nm\n0,1,2,3,4\n")
    status, out, err = run_cli(capsys, ["estimate", str(p), "--json", "--quiet"])
    assert status == 2 and out == ""
    assert err.startswith("rassor-pin estimate: error:") and "'t_s'" in err and "time" in err


def test_cli_bad_window_and_missing_file(tmp_path, capsys):
    status, _, err = run_cli(capsys, ["estimate", str(tmp_path / "x.csv"), "--quiet"])
    assert status == 2 and "no such file" in err
    status, _, err = run_cli(capsys, ["estimate", "x.csv", "--window", "0", "--quiet"])
    assert status == 2 and "--window" in err


def test_cli_reports_log_warnings_on_stderr(tmp_path, capsys):
    t = np.arange(3000) * 1e-3
    q = np.column_stack([57.3 + 5.7 * np.cos(t), -140 + 5.7 * np.cos(0.3 * t)])  # degrees
    p = write_log_arrays(tmp_path / "deg.csv", t, q, np.ones_like(q))
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)  # the CLI must not leak Python warnings
        status, out, err = run_cli(capsys, ["estimate", str(p), "--json", "--quiet"])
    assert status == 0
    obj = json.loads(out)
    assert any("degrees" in w for w in obj["warnings"])
    assert "warning:" in err and "π/180" in err
    status, _, err = run_cli(capsys, ["estimate", str(p), "--json", "--quiet", "--strict"])
    assert status == 2 and "degrees" in err


def test_estimate_json_roundtrips_through_file(clean_estimate, tmp_path):
    from rassor_pin.io.results import write_estimate

    paths = write_estimate(clean_estimate, tmp_path, figures=False)
    assert [p.name for p in paths] == ["estimate.json"]
    obj = json.loads(Path(paths[0]).read_text())
    assert obj["samples_used"] == clean_estimate.samples_used
    assert obj["m_reg_std_kg"] == pytest.approx(clean_estimate.mass.std_kg)
