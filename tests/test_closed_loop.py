"""The closed loop: the controller on the exact model tracks and identifies θ; eq. (17) is
guarded; divergence is reported, not a page of NaN."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rassor_pin.control.controller import Gains, ICLController
from rassor_pin.control.icl import StackPolicy, mask_reversals
from rassor_pin.control.trajectory import CosineTrajectory, paper_trajectory
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.paper_estimators import eq17, eq17_series
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.exceptions import SimulationDivergedError
from rassor_pin.sim.simulation import simulate
from rassor_pin.sim.summary import settle_time, summarize

RTOL_THETA = 1e-4
"""θ̂ after 10 s of the paper's run with the default (cumulative) stack, relative."""
ENVELOPE_FACTOR = 1.5
"""Once r ≈ 0, ė = −α e (eq. 11): ‖e(t)‖ ≤ factor·‖e(0)‖·exp(−α t) from 3 s on."""
ATOL_TRACKING_END = 1e-4
"""Tracking error ‖e‖ [rad] at 10 s."""
ATOL_MASS_G = 1e-3
"""Regolith-mass error [g] of the default estimator after 10 s of the paper's run, final and
RMS after 7 s (measured: 2.4e-5 g final, 8.5e-5 g RMS; 6.5e-5 g with the drum held still)."""
EQ17_MAX_KG = 250.0
"""Largest |eq. (17)| [kg] where its guard lets it through in the paper's run (measured:
106 kg at t ≈ 1.05 s, the first sample with p̂2 past the guard; ±1e6 kg without one)."""
EQ17_GUARD_CHECK_STRIDE = 10
"""Every this many samples, eq17_series is compared with the pointwise eq17 guard."""


@pytest.fixture(scope="module")
def paper_run(robot):
    return simulate(robot, paper_trajectory(), Gains(), duration=10.0)


def test_tracks_and_identifies_theta(paper_run):
    r = paper_run
    theta_hat = r.theta_hat[-1]
    rel = np.abs(theta_hat - r.theta) / np.abs(r.theta)
    assert rel.max() <= RTOL_THETA, f"{theta_hat - r.theta=}"
    e = np.linalg.norm(r.e, axis=1)
    late = r.t >= 3.0
    envelope = ENVELOPE_FACTOR * e[0] * np.exp(-r.gains.alpha * r.t[late])
    assert np.all(e[late] <= envelope), f"{(e[late] / envelope).max()=}"
    assert e[-1] <= ATOL_TRACKING_END, f"{e[-1]=}"
    assert np.all(np.isfinite(r.tau))


def test_mass_estimate_converges(paper_run, robot):
    s = summarize(paper_run)
    assert s.payload_links == ["regolith"] and s.headline is s.payloads["regolith"]
    h = s.payloads["regolith"]
    assert h["mass_true_kg"] == pytest.approx(3.0)
    assert h["error_final_g"] is not None, s
    assert h["error_final_g"] <= ATOL_MASS_G, f"{h['error_final_g']=}"
    assert h["rms_after_7s_g"] is not None, s
    assert h["rms_after_7s_g"] <= ATOL_MASS_G, f"{h['rms_after_7s_g']=}"
    assert h["time_to_1pct_s"] is not None and h["time_to_1pct_s"] < 7.0, f"{h=}"
    # the one-payload robot keeps the paper route's top-level names
    d = s.to_dict()
    assert d["m_reg_true_kg"] == h["mass_true_kg"]
    assert d["mass_abs_error_final_g"] == h["error_final_g"]
    m = eq17_series(paper_run.theta_hat, robot.paper.constants)
    # before the window has any data θ̂ = 0: eq. (17) is flagged, never ±1e6 kg
    assert np.isnan(m[0])
    for i in range(0, len(m), EQ17_GUARD_CHECK_STRIDE):
        est = eq17(paper_run.theta_hat[i], robot.paper.constants)
        assert est.identifiable == np.isfinite(m[i]), f"{i=} {m[i]=} {est.reason=}"
    assert np.isfinite(m[-1]) and np.nanmax(np.abs(m)) < EQ17_MAX_KG, f"{np.nanmax(np.abs(m))=}"


def test_the_papers_drum_has_three_payload_coordinates(robot):
    """In the paper's θ the regolith acts through three coordinates: its mass (p1, G1 via a1),
    its first moment along the arm (p3 = a1 h, G2 = g h) and its inertia about the drum axis
    (p1, p2). θ has no column for a first moment across the arm line, so no fourth direction
    may be found (a rounding-level response is not one): the physical fit's unknowns."""
    model = PayloadModel(Regressor(robot))
    (basis,) = model.bases
    assert basis.identifiable
    assert basis.r == 3, f"{basis.r=} acting directions"
    c = robot.paper.constants
    a1, g = c.a1, c.g
    # rows p1, p2, p3, G1, G2 of dθ/d(m, h, I)
    paper = np.array([[a1 * a1, 0, 1], [0, 0, 1], [0, a1, 0], [g * a1, 0, 0], [0, g, 0]])
    Q, _ = np.linalg.qr(paper)
    A = model.A[:5, : basis.r]
    residual = A - Q @ (Q.T @ A)
    assert np.abs(residual).max() <= 1e-12 * np.abs(A).max(), f"{residual=}"


def test_controller_sees_only_measurements(robot):
    """step(t, q, q̇) returns the feedback τ = Y2 θ̂ + e + k r; with θ̂ = θ and the robot on
    its trajectory the feed-forward equals the inverse dynamics."""
    reg = Regressor(robot)
    traj = paper_trajectory()
    ctrl = ICLController(robot, traj, Gains(), regressor=reg, theta_hat0=robot.paper.theta)
    qd, dqd, ddqd = traj(0.5)
    tau = ctrl.step(0.5, qd, dqd)
    expected = reg.rnea(qd, dqd, ddqd) + reg.friction(dqd)
    np.testing.assert_allclose(tau, expected, atol=1e-12)


def test_eq17_guard(robot):
    c = robot.paper.constants
    assert eq17(robot.paper.theta, c).kg == pytest.approx(3.0, abs=1e-12)
    for p2 in (0.0, -0.01, 1e-12):
        th = robot.paper.theta.copy()
        th[1] = p2
        est = eq17(th, c)
        assert not est.identifiable and math.isnan(est.kg), f"{p2=}"
        assert "converged" in est.reason


def test_settle_time():
    t = np.arange(5.0)
    assert settle_time(t, np.array([5, 0.1, 5, 0.1, 0.1]), 1.0) == 3.0
    assert settle_time(t, np.array([0.1, 0.1, 0.1, 0.1, 5]), 1.0) is None
    assert settle_time(t, np.array([np.nan, 0.1, 0.1, 0.1, 0.1]), 1.0) == 1.0


def test_divergence_is_reported(robot):
    """At 500 Hz the paper's k = 50 is too stiff for the drum (M22 = 0.068 kg·m²): the run
    must stop with SimulationDivergedError carrying the state, not return NaN."""
    with pytest.raises(SimulationDivergedError, match="diverged") as info:
        simulate(robot, paper_trajectory(), Gains(), duration=2.0, rate=500.0)
    assert info.value.t < 2.0
    assert info.value.theta_hat.shape == (9,)


def test_paper_policy_runs_and_keeps_every_sample(robot):
    r = simulate(robot, paper_trajectory(), Gains(policy=StackPolicy("paper")), duration=3.0)
    # a point every sample once the first window is full (samples 200 …), no reversal filter;
    # λ_min stays below the threshold in 3 s, so the stack never freezes
    assert r.excitation_time is None
    assert r.stack_points == len(r.t) - 201, f"{r.stack_points=}"  # windows ending at t > Δt
    assert np.all(np.isfinite(r.theta_hat))


def test_a_joint_held_still_does_not_starve_the_stack(robot):
    """The drum held fixed relative to the arm: its velocity chatters around 0, so every
    window has a drum reversal; only the drum's row is left out and the arm's row still
    identifies the mass (through G1 and G2)."""
    traj = CosineTrajectory.from_terms((1.0, -2.57), [(0.1, 1.0, 0.0)], [])
    r = simulate(robot, traj, Gains(), duration=10.0)
    windows = len(r.t) - 200
    assert r.stack_points >= 0.9 * windows, f"{r.stack_points=} of {windows}"
    h = summarize(r).payloads["regolith"]
    assert h["error_final_g"] is not None, h
    assert h["error_final_g"] <= ATOL_MASS_G, f"{h['error_final_g']=}"


def test_mask_reversals_keeps_the_other_row():
    rng = np.random.default_rng(5)
    calY = rng.normal(size=(3, 2, 9))
    calT = rng.normal(size=(3, 2))
    rev = np.array([[0, 0], [1, 0], [2, 3]])
    Y, T, rows, keep = mask_reversals(calY, calT, rev)
    np.testing.assert_array_equal(keep, [True, True, False])
    np.testing.assert_array_equal(Y[0], calY[0])
    assert np.all(Y[1, 0] == 0) and np.all(Y[1, 1] == calY[1, 1]) and T[1, 0] == 0
    assert rows.tolist() == [[True, True], [False, True], [False, False]]
