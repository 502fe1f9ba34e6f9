"""Excitation along q = q_d and the trajectory designer.

* the vectorized closed-form regressors of rassor_pin.dynamics.paper equal Pinocchio's row by row;
* the stack built from them equals what rassor_pin.control.icl.IntegralWindow builds sample
  by sample;
* the paper's trajectory is (almost) not exciting along q = q_d: an independent
  re-implementation found λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} ≈ 1e-9 after 30 s, weakest direction ≈ (p1 + p2)/√2
  with a little G2 (the drum stays near vertical, so φ̈ ∝ sin φ); we find 4.5e-9 at 30 s
  (1.4e-9 at 20 s) and check the order of magnitude only;
* an optimised trajectory satisfies every constraint on a fine grid and beats the paper's
  λ_min by more than 1e4;
* ``rassor-pin excite`` writes a scenario that starts on its trajectory and really applies
  its constraint flags; bad constraints give clear errors.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from rassor_pin.cli import main
from rassor_pin.control.icl import IntegralWindow, StackPolicy
from rassor_pin.control.trajectory import CosineTrajectory, paper_trajectory
from rassor_pin.design.excitation import (
    excitation,
    integral_regressors,
    mass_error_prediction,
    mass_gradient,
    reversal_windows,
    stack_weight,
)
from rassor_pin.design.trajectory_design import (
    DesignConstraints,
    DesignSettings,
    check_constraints,
    design_trajectory,
    drum_tilt,
)
from rassor_pin.dynamics import paper
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.exceptions import NonPhysicalParameterError
from rassor_pin.params import THETA_NAMES
from rassor_pin.sim.scenario import load_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ATOL_REGRESSOR = 1e-10
"""Closed forms vs Pinocchio's regressor, entries O(1–10): both exact in float64."""

SMALL = DesignSettings(
    horizon=10.0,
    omega_grid=2,
    omega_range=(1.5, 3.0),
    starts=1,
    maxiter=50,
    grid=64,
    polish=False,
)
"""A small search (~2 s) for the tests; the default one is the benchmark's."""

FINE_RATE = 20_000.0
"""Constraint check: samples per second [Hz] (the designer samples 64 per period)."""

TARGET_FACTOR = 1e4
"""The optimised λ_min at 20 s must exceed the paper's by this factor (the design target)."""

PREDICTION_HORIZON = 20.0
"""Data [s] of the mass-error predictions (mass_error_prediction's default)."""
PREDICTION_RATE = 1000.0
"""Sample rate [Hz] of the predictions' stack."""
PREDICTION_WINDOW = 0.2
"""Δt [s] of the predictions' windows."""
RTOL_STD_PREDICTION = 0.3
"""Predicted σ of eq. (17) from torque noise, (Δt σ_τ)² ∇mᵀΣ⁻¹∇m, vs the exact linear
propagation of per-sample noise through the overlapping windows (measured: 8.7 % high on the
designed trajectory, 2.9 % on the paper's; a 600-trial Monte Carlo confirmed the exact value)."""
BIAS_DQ_NOISE_STD = 0.03
"""q̇ noise [rad/s] of the bias Monte Carlo: large enough that the errors-in-variables bias
(0.41 kg on θ's mass direction) is ~30 Monte-Carlo standard errors."""
N_MONTE_CARLO = 40
"""Trials of the bias Monte Carlo."""
Z_MAX = 4.0
"""|MC mean − predicted bias| / MC standard error, per θ component and on the mass
(measured ≤ 1.7 per component, 0.9 on the mass)."""


# --- vectorized regressors ---------------------------------------------------------------------


@pytest.mark.parametrize("name", ["robot", "inertia_robot", "double_pendulum"])
def test_batch_regressors_equal_pinocchio(request, name, rng):
    r = request.getfixturevalue(name)
    reg = Regressor(r)
    n = 25
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    dq = rng.uniform(-3, 3, (n, 2))
    ddq = rng.uniform(-5, 5, (n, 2))
    dq[0] = [0.0, -1.0]  # sgn(0) = 0 in both
    P = paper.batch_momentum_regressor(q, dq)
    Y4 = paper.batch_Y4(q, dq)
    Y1 = paper.batch_Y1(q, dq, ddq)
    for k in range(n):
        for got, want, what in (
            (P[k], reg.momentum(q[k], dq[k]), "momentum"),
            (Y4[k], reg.Y4(q[k], dq[k]), "Y4"),
            (Y1[k], reg.Y1(q[k], dq[k], ddq[k]), "Y1"),
        ):
            np.testing.assert_allclose(
                got, want, rtol=0, atol=ATOL_REGRESSOR, err_msg=f"{what} {name} sample {k}"
            )


def test_batch_regressors_equal_scalar_closed_forms(rng):
    q, dq, ddq = (rng.normal(size=(8, 2)) for _ in range(3))
    for k in range(8):
        np.testing.assert_array_equal(paper.batch_Y4(q, dq)[k], paper.Y4(q[k], dq[k]))
        np.testing.assert_array_equal(paper.batch_Y1(q, dq, ddq)[k], paper.Y1(q[k], dq[k], ddq[k]))
        np.testing.assert_array_equal(
            paper.batch_momentum_regressor(q, dq)[k], paper.momentum_regressor(q[k], dq[k])
        )


# --- the stack along q_d -----------------------------------------------------------------------


def _wiggly() -> CosineTrajectory:
    """Velocity reversals of both joints at various times, for the window tests."""
    return CosineTrajectory.from_terms(
        (1.0, -2.5), [(0.1, 2.0, 0.3), (0.05, 5.0, 1.0)], [(0.2, 1.3, -0.4)]
    )


def test_integral_regressors_equal_the_online_window():
    traj = _wiggly()
    dt, window = 1e-3, 0.05
    t = np.arange(1500) * dt
    q, dq, _ = traj.evaluate(t)
    calY = integral_regressors(q, dq, dt, window)
    skip = reversal_windows(dq, dt, window)
    P, Y4 = paper.batch_momentum_regressor(q, dq), paper.batch_Y4(q, dq)
    win = IntegralWindow(window, dt)
    m = win.n
    assert calY.shape == (len(t) - m - 1, 2, 9)  # windows ending at t > Δt (eq. 19)
    assert 0 < skip.sum() < len(skip)
    for k in range(len(t)):
        out = win.push(P[k], Y4[k], dq[k], np.zeros(2))
        if k <= m:
            assert out is None, f"{k=}"
            continue
        assert out is not None
        j = k - m - 1
        np.testing.assert_allclose(calY[j], out[0], rtol=0, atol=1e-12, err_msg=f"{k=}")
        assert bool(skip[j]) == (win.reversals > 0), f"{k=}"


def test_paper_trajectory_barely_excites_along_qd():
    ex30 = excitation(paper_trajectory(), horizon=30.0)
    # the re-implementation's ~1e-9 after 30 s, to an order of magnitude
    assert 1e-10 < ex30.lambda_min_final < 1e-8, ex30.lambda_min_final
    v = ex30.weakest_direction_dict()
    assert abs(v["p1"] + v["p2"]) / math.sqrt(2) > 0.99, v
    assert 0.01 < abs(v["G2"]) < 0.2, v
    assert ex30.time_to_threshold is None
    assert ex30.condition_final > 1e10
    ex20 = excitation(paper_trajectory(), horizon=20.0)
    assert ex20.lambda_min_final < ex30.lambda_min_final  # Σ only grows
    # λ_min never decreases as points are added (up to eigvalsh's rounding, eps·λ_max)
    assert np.all(np.diff(ex20.lambda_min) >= -1e-12 * np.abs(ex20.S).max())


def test_weights_follow_the_stack_policy():
    traj = _wiggly()
    assert stack_weight(1000.0) == 1.0
    assert stack_weight(200.0) == 5.0
    assert stack_weight(1000.0, StackPolicy("paper")) == 1.0
    assert stack_weight(500.0, StackPolicy("cumulative", data_gain=1e5)) == 200.0
    a = excitation(traj, horizon=5.0, rate=1000.0)
    b = excitation(traj, horizon=5.0, rate=200.0)
    # Σ is a Riemann sum of a smooth integrand: the same to ~1 % at 200 Hz
    np.testing.assert_allclose(b.S, a.S, rtol=0, atol=0.02 * np.abs(a.S).max())
    c = excitation(traj, horizon=5.0, policy=StackPolicy("cumulative", data_gain=1e5))
    # rows of reversing joints are left out: some windows lose a row, some both
    assert c.skipped > 0 and c.points < a.points and c.points + c.skipped > a.points
    assert c.lambda_min_final <= 100 * a.lambda_min_final * (1 + 1e-9)


def test_threshold_time_is_the_first_crossing():
    ex = excitation(_wiggly(), horizon=10.0, threshold=1e-3, every=50)
    assert ex.time_to_threshold is not None
    before = excitation(_wiggly(), horizon=ex.time_to_threshold - 1e-3, threshold=1e-3)
    assert before.lambda_min_final < 1e-3 <= ex.lambda_min_at(10.0)


# --- the designer ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def design(robot):
    """The shipped robot and a small-search design for it."""
    return robot, design_trajectory(robot, settings=SMALL)


def _fine_check(traj, r, c, period):
    return check_constraints(traj, r, c, duration=max(20.0, 3 * period), rate=FINE_RATE)


def test_design_satisfies_every_constraint_on_a_fine_grid(design):
    r, res = design
    c = DesignConstraints()
    report = _fine_check(res.trajectory, r, c, res.fourier.period)
    assert report.ok, report.violations()
    q, dq, ddq = res.trajectory.evaluate(np.linspace(0, 30, 300_001))
    assert np.degrees(q[:, 0]).min() >= 52.0 and np.degrees(q[:, 0]).max() <= 63.0
    assert np.abs(np.degrees(drum_tilt(q))).max() <= 5.5
    assert np.abs(ddq).max() <= 5.0
    assert np.all(np.abs(dq).max(axis=0) <= r.velocity_limit)
    tau = paper.batch_Y1(q, dq, ddq) @ r.theta
    assert np.all(np.abs(tau).max(axis=0) <= r.effort_limit)
    # both joints at rest at t = 0: starting on the trajectory is starting from rest
    np.testing.assert_allclose(res.trajectory(0.0)[1], 0.0, atol=1e-12)


def test_design_beats_the_paper_by_the_target_factor(design):
    _, res = design
    lam_opt = excitation(res.trajectory, horizon=20.0).lambda_min_final
    lam_paper = excitation(paper_trajectory(), horizon=20.0).lambda_min_final
    assert lam_opt >= TARGET_FACTOR * lam_paper, (lam_opt, lam_paper)
    assert lam_opt > 0.1
    # and with the default (reversal-free) stack as well
    pol = StackPolicy()
    assert excitation(res.trajectory, horizon=20.0, policy=pol).lambda_min_final > (
        TARGET_FACTOR * excitation(paper_trajectory(), horizon=20.0, policy=pol).lambda_min_final
    )


def along_qd(traj):
    """q, q̇ of q = q_d on the predictions' grid, 𝒴 and the mask of reversal-free windows."""
    dt = 1.0 / PREDICTION_RATE
    t = np.arange(round(PREDICTION_HORIZON * PREDICTION_RATE) + 1) * dt
    q, dq, _ = traj.evaluate(t)
    calY = integral_regressors(q, dq, dt, PREDICTION_WINDOW)
    return q, dq, calY, ~reversal_windows(dq, dt, PREDICTION_WINDOW)


def exact_torque_noise_std(traj, r, tau_noise_std):
    """σ [kg] of ∇mᵀθ̂ for the least-squares θ̂ of the kept windows under white torque noise,
    propagated exactly: 𝒯ᵢ = h Σ_{j∈i} τⱼ, so θ̂ − θ = S⁻¹ Σⱼ h Zⱼᵀεⱼ with Zⱼ the sum of the
    kept 𝒴ᵢ whose window holds sample j."""
    h = 1.0 / PREDICTION_RATE
    m = round(PREDICTION_WINDOW * PREDICTION_RATE)
    q, _, calY, keep = along_qd(traj)
    Y = calY * keep[:, None, None]
    S = np.einsum("irk,irl->kl", Y, Y)
    C = np.zeros((len(Y) + 1, 2, 9))
    np.cumsum(Y, axis=0, out=C[1:])
    j = np.arange(len(q) - 1)
    Z = C[np.clip(j + 1, 0, len(Y))] - C[np.clip(j - m + 1, 0, len(Y))]
    S_inv = np.linalg.inv(S)
    cov = (h * tau_noise_std) ** 2 * S_inv @ np.einsum("jrk,jrl->kl", Z, Z) @ S_inv
    grad = mass_gradient(r.theta, r.constants.g)
    return math.sqrt(grad @ cov @ grad)


def test_design_predicts_a_small_mass_error(design):
    r, res = design
    pred = res.prediction
    assert abs(pred.bias_kg) < 0.01 * r.m_reg and pred.std_kg < 0.02 * r.m_reg, pred
    paper_pred = mass_error_prediction(paper_trajectory(), r.theta, r.constants.g)
    assert paper_pred.rms_kg > 100 * pred.rms_kg
    for traj in (res.trajectory, paper_trajectory()):
        tau_only = mass_error_prediction(traj, r.theta, r.constants.g, dq_noise_std=0.0)
        assert tau_only.bias_kg == 0.0, tau_only
        exact = exact_torque_noise_std(traj, r, 0.01)
        assert tau_only.std_kg == pytest.approx(exact, rel=RTOL_STD_PREDICTION), f"{exact=}"


def test_predicted_bias_matches_a_monte_carlo(design):
    """Noise on q̇ in the momentum regressor (the part the prediction models) biases θ̂ by
    b = −(Σ + N)⁻¹ N θ on average: a seeded Monte Carlo of the least squares agrees."""
    r, res = design
    pred = mass_error_prediction(
        res.trajectory, r.theta, r.constants.g, dq_noise_std=BIAS_DQ_NOISE_STD, tau_noise_std=0.0
    )
    q, dq, calY, keep = along_qd(res.trajectory)
    m = round(PREDICTION_WINDOW * PREDICTION_RATE)
    P0 = paper.batch_momentum_regressor(q, dq)
    T = (calY @ r.theta)[keep].reshape(-1)
    rng = np.random.default_rng(11)
    err = np.empty((N_MONTE_CARLO, 9))
    for i in range(N_MONTE_CARLO):
        dP = paper.batch_momentum_regressor(q, dq + rng.normal(0.0, BIAS_DQ_NOISE_STD, dq.shape))
        # windows end at t_{m+1} … (t > Δt, eq. 19) and start m periods earlier
        Y = (calY + (dP - P0)[m + 1 :] - (dP - P0)[1:-m])[keep].reshape(-1, 9)
        err[i] = np.linalg.solve(Y.T @ Y, Y.T @ T) - r.theta
    mean, sem = err.mean(axis=0), err.std(axis=0, ddof=1) / math.sqrt(N_MONTE_CARLO)
    z = (mean - pred.theta_bias) / sem
    assert np.all(np.abs(z) < Z_MAX), dict(zip(THETA_NAMES, z.round(2), strict=True))
    grad = mass_gradient(r.theta, r.constants.g)
    mass_err = err @ grad
    mass_sem = mass_err.std(ddof=1) / math.sqrt(N_MONTE_CARLO)
    assert abs(pred.bias_kg) > 10 * mass_sem, f"{pred.bias_kg=} {mass_sem=}"
    assert abs(mass_err.mean() - pred.bias_kg) < Z_MAX * mass_sem, f"{mass_err.mean()=} {pred=}"


def test_design_is_deterministic(design):
    r, res = design
    again = design_trajectory(r, settings=SMALL)
    assert again.fourier == res.fourier


@pytest.mark.parametrize("objective", ["lambda_min", "mass"])
def test_objective_gradient_is_exact(robot, objective):
    from rassor_pin.design.trajectory_design import _initial, _Problem

    st = DesignSettings(horizon=3.0, objective=objective)
    rng = np.random.default_rng(3)
    prob = _Problem(robot, DesignConstraints(), st, 2.5, -1.0)
    x = _initial(prob, rng) + rng.normal(0.0, 0.02, 2 * prob.nc)  # reversals anywhere
    _, g = prob.objective_and_gradient(x)
    h = 1e-6
    fd = np.array(
        [(prob.objective(x + h * e) - prob.objective(x - h * e)) / (2 * h) for e in np.eye(x.size)]
    )
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-5 * np.abs(fd).max())


def test_tighter_constraints_are_respected(robot):
    c = DesignConstraints.from_degrees((55.0, 60.0), 3.0, max_accel=2.0)
    res = design_trajectory(robot, c, SMALL)
    report = _fine_check(res.trajectory, robot, c, res.fourier.period)
    assert report.ok, report.violations()
    assert math.degrees(report.extremes["q1_min"]) >= 55.0  # type: ignore[arg-type]
    assert math.degrees(report.extremes["tilt_max"]) <= 3.0  # type: ignore[arg-type]
    assert max(report.extremes["accel"]) <= 2.0  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"q1_range_deg": (63.0, 52.0)}, "q1_range"),
        ({"q1_range_deg": (52.0, 52.0)}, "q1_range"),
        ({"drum_tilt_deg": -1.0}, "drum_tilt"),
        ({"drum_tilt_deg": 0.0}, "drum_tilt"),
        ({"max_accel": -5.0}, "max_accel"),
        ({"max_accel": 0.0}, "max_accel"),
    ],
)
def test_bad_constraints_raise_clear_errors(kwargs, name):
    with pytest.raises(NonPhysicalParameterError) as info:
        DesignConstraints.from_degrees(**kwargs)
    assert info.value.name == name
    assert isinstance(info.value, ValueError)


def test_impossible_constraints_raise(robot):
    # holding the arm up takes ~3.5 N·m: a 1 N·m motor cannot follow any trajectory
    c = DesignConstraints(max_torque=(1.0, 20.0))
    with pytest.raises(NonPhysicalParameterError, match="no trajectory"):
        design_trajectory(robot, c, DesignSettings(omega_grid=1, starts=1, maxiter=5))


# --- the command line ------------------------------------------------------------------------


def test_cli_writes_a_scenario_that_starts_on_its_trajectory(robot, tmp_path, capsys):
    out = tmp_path / "excite.toml"
    png = tmp_path / "excite.png"
    status = main(
        [
            "excite",
            "--fast",
            "--horizon",
            "6",
            "--q1-range",
            "54",
            "61",
            "--drum-tilt",
            "4",
            "--max-accel",
            "3",
            "--out",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert status == 0
    text = capsys.readouterr().out
    assert "λ_min{Σ} at 6 s" in text and "optimiser:" in text
    data = tomllib.loads(out.read_text())
    assert set(data) == {"initial", "trajectory", "run"}
    sc = load_scenario(out)
    q0, dq0, _ = sc.trajectory(0.0)
    np.testing.assert_array_equal(np.asarray(data["initial"]["q"]), q0)
    np.testing.assert_array_equal(np.asarray(data["initial"]["dq"]), dq0)
    np.testing.assert_allclose(dq0, 0.0, atol=1e-12)
    c = DesignConstraints.from_degrees((54.0, 61.0), 4.0, max_accel=3.0)
    report = check_constraints(sc.trajectory, robot, c, duration=30.0, rate=FINE_RATE)
    assert report.ok, report.violations()
    assert png.stat().st_size > 10_000


def test_cli_json(capsys, tmp_path):
    import json

    assert main(["excite", "--fast", "--horizon", "4", "--json", "--seed", "1"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["optimised"]["constraints_ok"] is True
    assert data["paper"]["constraints_ok"] is False  # 51.57°–63.03°, tilt 5.73°
    assert data["optimised"]["excitation"]["lambda_min"] > data["paper"]["excitation"]["lambda_min"]
    assert set(data["optimised"]["excitation"]["weakest_direction"]) == set(THETA_NAMES)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--q1-range", "63", "52"], "q1_range"),
        (["--drum-tilt", "-2"], "drum_tilt"),
        (["--max-accel", "0"], "max_accel"),
        (["--horizon", "-1"], "--horizon"),
    ],
)
def test_cli_bad_constraints(args, needle, capsys):
    assert main(["excite", *args]) == 2
    err = capsys.readouterr().err
    assert "rassor-pin excite: error:" in err and needle in err
