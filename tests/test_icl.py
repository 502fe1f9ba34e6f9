"""The ICL pieces: integral window vs direct quadrature, stack policies, implicit update."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

from rassor_pin.control.icl import (
    HistoryStack,
    ICLEstimator,
    IntegralWindow,
    StackPolicy,
    lambda_min,
)
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.dynamics import paper
from rassor_pin.dynamics.regressor import Regressor

RTOL_WINDOW = 1e-6
"""Trapezoidal ∫Y4 over Δt = 0.2 s at h = 1 ms on the paper trajectory: O(h²) relative."""
ATOL_TAU_INTEGRAL = 1e-12
"""∫τ of a zero-order-held torque is exact."""
RATES = (1000.0, 2000.0)
"""Sample rates [Hz] of the rate-independence check."""
RATE_CHECK_S = 3.0
"""Duration [s] of the rate-independence check."""
RTOL_RATE = 1e-3
"""Σ and Σ𝒴ᵀ𝒯 at the two rates, relative to their largest entry: sums over windows every h
of a time integral differ by O(h) (measured 1.8e-4)."""
NEVER_FREEZE = 1e30
"""A λ_min threshold no 3 s stack reaches."""
RTOL_IMPLICIT_VS_EXPLICIT = 2e-3
"""Backward vs forward Euler where h·k_icl·λ_max(ΓΣ) ≪ 1: they differ by O(h) relative."""


def test_window_matches_direct_quadrature(robot):
    """𝒴 = Y3 + ∫Y4 (eq. 25) equals ∫Y1 dσ (eq. 19) along a smooth q(t), q̈ known exactly."""
    reg = Regressor(robot)
    traj = paper_trajectory()
    h, window = 1e-3, 0.2
    win = IntegralWindow(window, h)
    times = np.arange(0, 1.0 + h / 2, h)
    q, dq, _ = traj.evaluate(times)
    checked = 0
    for k, t in enumerate(times):
        out = win.push(reg.momentum(q[k], dq[k]), reg.Y4(q[k], dq[k]), dq[k], np.zeros(2))
        if out is None or k % 250:
            continue
        fine = np.linspace(t - window, t, 2001)
        qf, dqf, ddqf = traj.evaluate(fine)
        Y1 = np.array([paper.Y1(a, b_, c) for a, b_, c in zip(qf, dqf, ddqf, strict=True)])
        direct = simpson(Y1, x=fine, axis=0)
        scale = np.abs(direct).max()
        assert np.abs(out[0] - direct).max() <= RTOL_WINDOW * scale, f"{t=}"
        checked += 1
    assert checked >= 3


def test_window_torque_integral_is_exact_for_zoh():
    h = 1e-3
    win = IntegralWindow(0.01, h)  # 10 periods
    rng = np.random.default_rng(3)
    taus = rng.normal(size=(40, 2))
    z = np.zeros((2, 9))
    for k in range(40):
        out = win.push(z, z, np.ones(2), taus[k - 1] if k else np.zeros(2))
        if out is not None:
            expected = h * taus[k - 10 : k].sum(axis=0)
            assert np.abs(out[1] - expected).max() <= ATOL_TAU_INTEGRAL, f"{k=}"


def test_window_locates_friction_sign_change():
    """sgn(q̇) integrated exactly for q̇ linear between samples (not averaged to 0)."""
    h = 1e-3
    win = IntegralWindow(2 * h, h)
    z = np.zeros((2, 9))
    y4 = [np.zeros((2, 9)) for _ in range(4)]
    # the first point is the window ending at t_3 > Δt = t_2 (eq. 19): periods t_1→t_2, t_2→t_3
    dqs = [np.array([0.3, 0.1]), np.array([0.3, 0.1]), np.array([-0.1, 0.1]), np.array([-0.1, 0.1])]
    for Y, dq in zip(y4, dqs, strict=True):
        Y[0, 7], Y[1, 8] = np.sign(dq)
    out = None
    for Y, dq in zip(y4, dqs, strict=True):
        out = win.push(z, Y, dq, np.zeros(2))
    assert out is not None
    # joint 1: +1 for 3/4 of the first period, −1 after; then −1 for the second period
    assert out[0][0, 7] == pytest.approx(h * (0.75 - 0.25) - h, abs=1e-15)
    assert out[0][1, 8] == pytest.approx(2 * h, abs=1e-15)
    assert win.reversals == 1


def test_window_rejects_non_multiple():
    with pytest.raises(ValueError, match="whole number"):
        IntegralWindow(0.2, 0.003)


def test_paper_policy_freezes_at_threshold():
    stack = HistoryStack(StackPolicy("paper", lambda_stop=2.0), 1e-3)
    rng = np.random.default_rng(0)
    t = 0.0
    while not stack.frozen:
        Y = rng.normal(size=(2, 9))
        stack.add(Y, rng.normal(size=2), t)
        t += 1e-3
    assert stack.excitation_time == pytest.approx(t - 1e-3)
    assert lambda_min(stack.S) >= 2.0
    n = stack.points
    assert not stack.add(rng.normal(size=(2, 9)), np.zeros(2), t)
    assert stack.points == n


def stack_along_paper_trajectory(robot, rate: float, policy: StackPolicy) -> HistoryStack:
    """The stack of RATE_CHECK_S of the paper's trajectory sampled at ``rate`` [Hz]: q = q_d,
    τ the exact inverse dynamics, zero-order held, every full window offered."""
    reg = Regressor(robot)
    h = 1.0 / rate
    window = IntegralWindow(0.2, h)
    stack = HistoryStack(policy, h)
    t = np.arange(round(RATE_CHECK_S * rate) + 1) * h
    q, dq, ddq = paper_trajectory().evaluate(t)
    tau = np.array([paper.Y1(*x) @ robot.paper.theta for x in zip(q, dq, ddq, strict=True)])
    for k in range(len(t)):
        mom, Y4 = reg.momentum(q[k], dq[k]), reg.Y4(q[k], dq[k])
        out = window.push(mom, Y4, dq[k], tau[k - 1] if k else tau[0])
        if out is not None:
            stack.add(out[0], out[1], t[k])
    return stack


def test_cumulative_policy_is_rate_independent(robot):
    """The same 3 s of trajectory at 1 kHz and 2 kHz: twice the points, the same Σ and Σ𝒴ᵀ𝒯
    (weight data_gain·h); the paper's policy (weight 1) doubles them."""
    stacks = {
        (name, rate): stack_along_paper_trajectory(
            robot, rate, StackPolicy(name, lambda_stop=NEVER_FREEZE, data_gain=100.0)
        )
        for name in ("cumulative", "paper")
        for rate in RATES
    }
    slow, fast = stacks["cumulative", RATES[0]], stacks["cumulative", RATES[1]]
    assert fast.points == 2 * slow.points, f"{slow.points=} {fast.points=}"  # 0.2 s < t <= 3 s
    np.testing.assert_allclose(fast.S, slow.S, rtol=0, atol=RTOL_RATE * np.abs(slow.S).max())
    np.testing.assert_allclose(fast.b, slow.b, rtol=0, atol=RTOL_RATE * np.abs(slow.b).max())
    p_slow, p_fast = stacks["paper", RATES[0]], stacks["paper", RATES[1]]
    np.testing.assert_allclose(
        p_fast.S, 2 * p_slow.S, rtol=0, atol=RTOL_RATE * np.abs(p_fast.S).max()
    )
    assert not slow.frozen and not p_fast.frozen


def _run_estimator(
    implicit: bool, data_gain: float, n: int = 3000
) -> tuple[np.ndarray, np.ndarray]:
    """Drive an estimator through its window with consistent synthetic data.

    Window Δt = h (one period), Y4 = 0: 𝒴_k = P_k − P_{k−1} and 𝒯_k = h τ_{k−1}, so
    τ_{k−1} = (P_k − P_{k−1}) θ / h makes 𝒯 = 𝒴 θ exactly.
    """
    rng = np.random.default_rng(7)
    theta = rng.uniform(0.5, 2.0, 9)
    h = 1e-3
    est = ICLEstimator(
        50.0 * np.eye(9),
        0.05,
        h,
        h,
        StackPolicy("cumulative", data_gain=data_gain, skip_reversals=False),
        np.zeros(9),
        implicit=implicit,
    )
    z = np.zeros((2, 9))
    P_prev = rng.normal(size=(2, 9))
    hist = []
    with np.errstate(over="ignore", invalid="ignore"):
        est.update(0.0, P_prev, z, np.ones(2), np.zeros(2), np.zeros(9))
        for k in range(1, n):
            P = rng.normal(size=(2, 9))
            tau = (P - P_prev) @ theta / h
            hist.append(est.update(k * h, P, z, np.ones(2), tau, np.zeros(9)).copy())
            P_prev = P
    return np.array(hist), theta


def test_implicit_equals_explicit_where_both_stable():
    a, _ = _run_estimator(True, 1.0)
    b, _ = _run_estimator(False, 1.0)
    drift = np.abs(a[-1] - a[0]).max()
    assert drift > 1e-3
    assert np.abs(a[-1] - b[-1]).max() <= RTOL_IMPLICIT_VS_EXPLICIT * drift


def test_only_the_implicit_update_survives_a_stiff_stack():
    c, theta = _run_estimator(True, 1e6)
    d, _ = _run_estimator(False, 1e6)
    assert np.all(np.isfinite(c))
    assert np.abs(c[-1] - theta).max() < 1e-8, f"{c[-1] - theta=}"
    assert not np.all(np.isfinite(d[-1])) or np.abs(d[-1]).max() > 1e6
