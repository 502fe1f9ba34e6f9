"""The paper's own simulation ([run] sampling = "continuous", rassor_pin.sim.continuous).

Fast checks, at 2 kHz over 0.6 s, against independent references: the closed loop
before the first window is the paper's ODE (eq. 1 with the controller (15) and the gradient
law, solved by scipy from the hand-written closed forms), and every stack point is eq. (25)
with exact integrals (Y3 + ∫Y4 by Simpson's rule on the recorded samples, ∫τ). The slow
reproduction of the independent re-implementation's figure — eq. (17) with the paper's stack
policy, 5.95 g RMS after 7 s at 5.5 kHz of stack data (the paper's 4.9 g is near 5.65 kHz) —
is marked ``slow`` (≈ 2 min)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.dynamics import paper
from rassor_pin.exceptions import ScenarioError
from rassor_pin.params import PAPER_Q0
from rassor_pin.sim.scenario import run_scenario
from rassor_pin.sim.scenario_parse import parse_scenario
from rassor_pin.sim.summary import summarize

PAPER_RATE_HZ = 5500.0
EQ17_RMS_G = 5.95
"""The independent re-implementation's eq. (17) RMS after 7 s at 5.5 kHz [g]."""
EQ17_TOL_G = 0.05
"""Two implementations of the same ODE with RK4 at the data rate; measured 5.949 g here."""
FAST_RATE_HZ = 2000.0
"""Rate of the fast checks [Hz]: RK4's step, and the stack's data rate (the drum's r-loop has
a time constant M₂₂/k ≈ 1.4 ms: at 1 kHz RK4 resolves it only to 3e-5 rad/s)."""
FAST_S = 0.6
"""Duration of the fast run [s]: Δt and 0.4 s of stack points."""
DQ0 = (-1.0, 1.2)
"""q̇(0) [rad/s] of the ODE check: with q(0) = §V's, neither joint reverses before Δt (the
Coulomb sign stays fixed, so RK4 keeps its order)."""
ATOL_ODE = {"q": 5e-9, "dq": 5e-6, "theta_hat": 3e-7}
"""RK4 at h = 0.5 ms against DOP853 at rtol 1e-12 over 0.2 s, on q [rad], q̇ [rad/s] and θ̂
(SI units of θ): measured 1.2e-9, 1.1e-6, 7e-8 (16 to 24 times less than at h = 1 ms)."""
MIN_ORDER_RATIO = 8.0
"""Error at h = 1 ms over the error at 0.5 ms, at least: RK4's order 4 gives 16 (measured
16-24); a first-order slip (a stage at the wrong time, a stale sign) gives 2."""
RTOL_STACK = 1e-8
"""Σ 𝒴ᵀ𝒴 and Σ 𝒴ᵀ𝒯 against eq. (25) from the recorded samples, relative to their largest
entry: RK4's ∫Y4 and Simpson's rule on the samples agree to O(h⁴) (measured 2.2e-9 and
5.6e-10; 4.6e-8 and 1.1e-8 at 1 kHz)."""


def _continuous(duration: float, rate: float, **sections) -> dict:  # type: ignore[no-untyped-def]
    run = {"sampling": "continuous", "rate": rate, "duration": duration}
    return {"gains": {"policy": "paper"}, "run": run, **sections}


@pytest.fixture(scope="module")
def fast_run():
    """0.6 s at 2 kHz, the paper's policy, from §V's q(0) at q̇(0) = :data:`DQ0`."""
    return _run(FAST_S, FAST_RATE_HZ)


def _run(duration: float, rate: float):  # type: ignore[no-untyped-def]
    return run_scenario(parse_scenario(_continuous(duration, rate, initial={"dq": list(DQ0)})))


def test_every_sample_after_the_window_is_a_point(fast_run):
    """Eq. (19): the first point is the window ending one period after Δt, every sample after;
    the paper's policy takes them all (λ_min stays below 20: no freezing so early)."""
    r = fast_run
    n = round(r.t[-1] * FAST_RATE_HZ) + 1
    assert r.excitation_time is None
    assert r.stack_points == n - round(0.2 * FAST_RATE_HZ) - 1
    assert r.param.kind == "paper" and r.gains.policy.name == "paper"
    np.testing.assert_array_equal(r.q[0], PAPER_Q0)
    np.testing.assert_array_equal(r.dq[0], DQ0)
    assert np.all(np.isfinite(r.theta_hat)) and np.any(r.theta_hat[-1] != 0)


def _paper_ode(robot, gains):  # type: ignore[no-untyped-def]
    """The paper's closed loop before any stack data: x = [q, q̇, θ̂],
    M q̈ + V_m q̇ + G + F = τ, τ = Y2 θ̂ + e + k r, θ̂̇ = Γ Y2ᵀ r (hand-written eqs 1-15)."""
    theta = robot.paper.theta
    traj = paper_trajectory()
    k, alpha, G = gains.k_vector(2), gains.alpha, gains.gamma_matrix(9)

    def f(t, x):  # type: ignore[no-untyped-def]
        q, dq, th = x[:2], x[2:4], x[4:]
        qd, dqd, ddqd = traj(t)
        e = qd - q
        r = (dqd - dq) + alpha * e
        Y2 = paper.Y2(q, dq, qd, dqd, ddqd, alpha)
        tau = Y2 @ th + e + k * r
        return np.concatenate([dq, paper.forward_dynamics(theta, q, dq, tau), G @ (Y2.T @ r)])

    return f


def test_no_reversal(fast_run):
    """The premise of the tight checks below: the Coulomb signs never change."""
    assert np.all(np.sign(fast_run.dq) == np.sign(DQ0))


def _ode_errors(r, robot) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Largest |run − the paper's ODE| of q, q̇ and θ̂ up to Δt."""
    upto = r.t <= 0.2
    x0 = np.concatenate([PAPER_Q0, DQ0, np.zeros(9)])
    ref = solve_ivp(
        _paper_ode(robot, r.gains), (0.0, 0.2), x0, method="DOP853", t_eval=r.t[upto],
        rtol=1e-12, atol=1e-13,
    )  # fmt: skip
    assert ref.success
    assert np.abs(ref.y[4:, -1]).max() > 1e-3  # θ̂ moved: the check sees the adaptation
    return {
        "q": float(np.abs(r.q[upto] - ref.y[:2].T).max()),
        "dq": float(np.abs(r.dq[upto] - ref.y[2:4].T).max()),
        "theta_hat": float(np.abs(r.theta_hat[upto] - ref.y[4:].T).max()),
    }


def test_before_the_window_it_is_the_papers_ode(fast_run, robot):
    """Up to Δt (no stack data yet) the run is the paper's ODE from the same state, to
    RK4's accuracy and with its order."""
    fine = _ode_errors(fast_run, robot)
    for name, err in fine.items():
        assert err <= ATOL_ODE[name], f"{name}: {err=}"
    coarse = _ode_errors(_run(0.25, FAST_RATE_HZ / 2), robot)
    for name, err in fine.items():
        assert coarse[name] >= MIN_ORDER_RATIO * err, f"{name}: {coarse[name]=} {err=}"


def test_stack_points_are_eq25(fast_run):
    """The stack (Σ 𝒴ᵢᵀ𝒴ᵢ at its 10 Hz snapshots and at the end, Σ 𝒴ᵢᵀ𝒯ᵢ at the end)
    against 𝒴 = Y3 + ∫Y4 (Simpson's rule on the samples) and 𝒯 = ∫τ (the recorded mean
    torques), from the hand-written regressors (weight 1: the paper's policy)."""
    r = fast_run
    h, n = 1.0 / FAST_RATE_HZ, round(0.2 * FAST_RATE_HZ)
    Y4 = paper.batch_Y4(r.q, r.dq)
    P = paper.batch_momentum_regressor(r.q, r.dq)
    S, b = np.zeros((9, 9)), np.zeros(9)
    snapshots, every = {}, round(0.1 * FAST_RATE_HZ)
    for k in range(n + 1, r.t.size):
        calY = P[k] - P[k - n] + simpson(Y4[k - n : k + 1], dx=h, axis=0)
        calT = h * r.tau_meas[k - n + 1 : k + 1].sum(axis=0)
        S += calY.T @ calY
        b += calY.T @ calT
        if k % every == 0:
            snapshots[k] = S.copy()
    assert np.all(np.abs(S[np.diag_indices(9)]) > 0)  # every column excited
    np.testing.assert_allclose(r.S, S, rtol=0, atol=RTOL_STACK * np.abs(S).max())
    np.testing.assert_allclose(r.b, b, rtol=0, atol=RTOL_STACK * np.abs(b).max())
    assert len(snapshots) == 4
    for k, Sk in snapshots.items():
        (j,) = np.flatnonzero(np.isclose(r.t_stack, k * h))
        np.testing.assert_allclose(r.S_hist[j], Sk, rtol=0, atol=RTOL_STACK * np.abs(Sk).max())


def test_continuous_refuses_what_it_does_not_model():
    sc = parse_scenario({"run": {"sampling": "continuous"}, "sensors": {"tau_noise_std": 0.01}})
    with pytest.raises(ScenarioError, match="perfect sensors"):
        run_scenario(sc)
    sched = {"payload": {"schedule": [[0.0, 3.0], [1.0, 2.0]]}}
    with pytest.raises(ScenarioError, match="constant payloads") as info:
        run_scenario(parse_scenario(_continuous(2.0, FAST_RATE_HZ, **sched)))
    assert info.value.key == "run.sampling"


@pytest.mark.slow
def test_continuous_paper_policy_reproduces_the_reimplementation():
    r = run_scenario(parse_scenario(_continuous(20.0, PAPER_RATE_HZ)))
    s = summarize(r)
    assert s.eq17_rms_after_7s_g is not None
    assert abs(s.eq17_rms_after_7s_g - EQ17_RMS_G) < EQ17_TOL_G, f"{s.eq17_rms_after_7s_g=}"
    # eq. (19): the first point is the window ending one period after Δt, every sample after
    n = round(r.t[-1] * PAPER_RATE_HZ) + 1
    assert r.stack_points == n - round(0.2 * PAPER_RATE_HZ) - 1
