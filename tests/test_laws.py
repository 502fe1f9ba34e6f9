"""The online update laws: each converges on the paper's simulation; DREM's finite-time
estimate is exact once the extended regressor is excited; a bad law name is refused."""

from __future__ import annotations

import numpy as np
import pytest

from rassor_pin.control.gains import Gains
from rassor_pin.control.icl import ICLEstimator, StackPolicy
from rassor_pin.control.laws import LAW_NAMES, make_law
from rassor_pin.control.laws.drem import FT_MU, DREMLaw
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.estimators import physical_series
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.model.loading import load_model
from rassor_pin.sim.simulation import simulate

DURATION_S = 10.0
CONVERGED_G = {"icl": 0.05, "drem": 0.05, "rls": 0.05, "kalman": 0.05}
"""|m̂ − m| after 10 s of the paper's noise-free simulation [g]: measured on 20 s runs 7e-5
(ICL), 6e-5 (DREM), 6e-5 (RLS), 2e-5 g (Kalman); at 10 s ICL is the slowest (its time to 1 %
is 3.5 s, the others' 0.3–1 s), so the bound allows the early phase of convergence."""
FT_EXACT = 1e-9
"""DREM's finite-time estimate on noise-free data, relative to |θ| (rounding of a 4×4 solve)."""


@pytest.mark.parametrize("law", LAW_NAMES)
def test_each_law_converges_on_the_paper_simulation(law: str) -> None:
    robot = load_model(with_geometry=False)
    res = simulate(robot, paper_trajectory(), Gains(law=law), duration=DURATION_S)
    model = PayloadModel(Regressor(robot))
    m = physical_series(model, res.theta_hat[-1:], np.asarray(res.S))[0, 0]
    assert abs(m - 3.0) * 1e3 < CONVERGED_G[law], f"{law}: {1e3 * (m - 3.0):.4g} g"


def _regression(rng: np.random.Generator, n: int, theta: np.ndarray):  # type: ignore[no-untyped-def]
    """Windows 𝒴 (2 × 4) with 𝒯 = 𝒴 θ exactly, excited only from point n // 2 on (before it the
    regressor has rank 1: interval excitation, not persistent)."""
    Y = rng.normal(size=(n, 2, theta.size))
    Y[: n // 2] = Y[: n // 2, :, :1] * np.ones(theta.size)
    return Y, Y @ theta


def _estimator(policy: StackPolicy) -> ICLEstimator:
    """An estimator of 4 parameters over 2 rows, its stack fed by hand."""
    return ICLEstimator(
        np.eye(4), 0.05, 0.01, 0.01, policy, np.zeros(4), n_joints=2, coulomb_columns=[-1, -1]
    )


def test_drem_is_exact_in_finite_time() -> None:
    rng = np.random.default_rng(3)
    theta = np.array([1.5, -0.7, 0.3, 2.0])
    est = _estimator(StackPolicy(lambda_stop=1.0))
    law = make_law("drem", est, np.eye(4))
    assert isinstance(law, DREMLaw)
    Y, T = _regression(rng, 400, theta)
    exact_from = None
    for k in range(Y.shape[0]):
        est.stack.add(Y[k], T[k], 0.01 * k)
        law.step(np.zeros(4))
        err = np.abs(est.theta_hat - theta).max() / np.abs(theta).max()
        if k < Y.shape[0] // 2:
            assert not np.allclose(est.theta_hat, theta, atol=1e-3)  # not excited: not found
        elif 1.0 - law.w >= FT_MU and exact_from is None:
            exact_from, w_then = k, law.w
        if exact_from is not None:
            assert err < FT_EXACT, (k, err)
            # the plain DREM estimate is still off by the same factor w on every parameter
            np.testing.assert_allclose(law.plain - theta, -law.w * theta, rtol=1e-6)
    # exact while the plain estimate was still off by w >= 1 − μ − (one step's decay)
    assert exact_from is not None and w_then > 0.25, (exact_from, w_then)


@pytest.mark.parametrize("law", ["rls", "kalman"])
def test_statistical_laws_solve_a_noise_free_regression(law: str) -> None:
    rng = np.random.default_rng(4)
    theta = np.array([1.5, -0.7, 0.3, 2.0])
    est = _estimator(StackPolicy())
    obj = make_law(law, est, 50 * np.eye(4))
    assert obj is not None
    Y, T = _regression(rng, 400, theta)
    for k in range(Y.shape[0]):
        est.stack.add(Y[k], T[k], 0.01 * k)
        est.ws.view("candY", 2, 4)[...] = Y[k]
        est.ws.view("candT", 2)[...] = T[k]
        obj.step(np.zeros(4))
    np.testing.assert_allclose(est.theta_hat, theta, rtol=1e-4)


def test_a_bad_law_is_refused() -> None:
    with pytest.raises(ValueError, match="law = 'nope' must be one of"):
        Gains(law="nope")
    assert "law" not in Gains().to_dict() and Gains(law="rls").to_dict()["law"] == "rls"
