"""The Cramér–Rao bound of the masses against a Monte Carlo of the exact linear-Gaussian case
(per-period torques τ = Ū θ + β + ε with white noise: the least squares is efficient there),
the Schur-complement algebra, and the rate-noise level against a known one."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation import crb
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.estimation.physical import physical_masses
from rassor_pin.estimation.windows import offset_columns
from rassor_pin.model.loading import load_model

TRIALS = 300
PERIODS = 2000
SIGMA = np.array([0.01, 0.02])
"""Torque noise per joint [N·m]."""
BETA = np.array([0.05, -0.03])
"""Torque-sensor offsets [N·m] (estimated alongside: nuisance)."""
MC_STD_TOL = 0.15
"""|std(m̂ − m) / CRB − 1| over TRIALS: a sample σ of 300 Gaussians scatters by 1/√600 = 4 %;
3.5 of those."""
NOISE_LEVEL_TOL = 0.10
"""Reported σ and bound vs the exact bound (medians): Λ from ~2000 joint-batches (3 %), the
bound's information summed over every STRIDE-th period of random rows (√(1/500) = 4.5 %)."""


@functools.cache
def model() -> PayloadModel:
    return PayloadModel(Regressor(load_model(with_geometry=False)))


def period_rows(rng: np.random.Generator) -> np.ndarray:
    """Ūa = [Ū | I] (PERIODS, 2, 11): random rows of the paper's sparsity (p1, G1 and joint
    1's friction only on row 1; joint 2's friction only on row 2) and the offset columns."""
    Y = rng.normal(size=(PERIODS, 2, 9)) * np.array([0.5, 0.5, 0.5, 1, 1, 0.2, 0.2, 1, 1])
    Y[:, 1, [0, 3, 5, 7]] = 0.0
    Y[:, 0, [6, 8]] = 0.0
    return np.concatenate([Y, np.broadcast_to(np.eye(2), (PERIODS, 2, 2))], axis=2)


def exact_bound(m: PayloadModel, Ua: np.ndarray) -> float:
    """√(J F⁻¹ Jᵀ) with F = Σ Aaᵀ Ūaᵀ Σ⁻¹ Ūa Aa over x = [z; β], written out."""
    p, nz = m.param.n, m.n_unknowns
    Aa = np.zeros((p + 2, nz + 2))
    Aa[:p, :nz], Aa[p:, nz:] = m.A, np.eye(2)
    W = Ua / SIGMA[None, :, None]
    F = Aa.T @ np.einsum("jri,jrk->ik", W, W) @ Aa
    J = np.zeros(nz + 2)
    J[:nz] = m.mass_rows()[0]
    return math.sqrt(J @ np.linalg.solve(F, J))


def test_the_bound_is_attained_by_the_least_squares_of_the_exact_linear_gaussian_case() -> None:
    rng = np.random.default_rng(11)
    m = model()
    Ua = period_rows(rng)
    x = np.concatenate([m.theta(m.coordinates_of(m.robot)), BETA])
    ends = np.arange(1, PERIODS + 1)
    j = np.arange(0, PERIODS, crb.STRIDE)
    S = np.einsum("jri,jrk->ik", Ua, Ua)
    err, std, bound = (np.empty(TRIALS) for _ in range(3))
    truth = float(m.robot.payload_masses()["regolith"])
    for i in range(TRIALS):
        T = Ua @ x + rng.normal(size=(PERIODS, 2)) * SIGMA
        noise = crb.stack_noise(Ua, T, ends, np.ones(1), 1.0, (j, Ua[j]))
        stack = crb.NoisyStack(
            S, np.einsum("jri,jr->i", Ua, T), PERIODS, offset_columns(2), noise=noise
        )
        est = physical_masses(m, stack)["regolith"]
        err[i], std[i], bound[i] = est.kg - truth, est.std_kg, est.crb_std_kg
    ref = exact_bound(m, Ua)
    assert abs(err.std() / ref - 1) < MC_STD_TOL, (err.std(), ref)
    assert abs(err.mean()) < 3.5 * ref / math.sqrt(TRIALS)
    assert abs(np.median(std) / ref - 1) < NOISE_LEVEL_TOL, (np.median(std), ref)
    assert abs(np.median(bound) / ref - 1) < NOISE_LEVEL_TOL, (np.median(bound), ref)


def test_the_bound_is_the_inverse_schur_complement() -> None:
    """J F⁻¹ Jᵀ for J = e_0 is 1 / (F_00 − F_0ν F_νν⁻¹ F_ν0): the nuisances cost exactly the
    information they share with the mass."""
    rng = np.random.default_rng(2)
    X = rng.normal(size=(50, 6))
    F = X.T @ X
    schur = F[0, 0] - F[0, 1:] @ np.linalg.solve(F[1:, 1:], F[1:, 0])
    got = crb.mass_bounds(np.eye(6)[:1], F)[0]
    assert got == pytest.approx(1 / math.sqrt(schur), rel=1e-10)
    assert got >= 1 / math.sqrt(F[0, 0])  # never below the bound with the nuisances known


def test_rate_noise_from_second_differences() -> None:
    rng = np.random.default_rng(5)
    t = np.arange(20000) * 1e-3
    dq = np.stack([0.1 * np.sin(t), 0.3 * np.cos(0.3 * t)], axis=1)
    noisy = dq + rng.normal(size=dq.shape) * [1e-3, 3e-4]
    np.testing.assert_allclose(crb.rate_noise(noisy), [1e-3, 3e-4], rtol=0.03)
    assert np.all(crb.rate_noise(dq) < 1e-6)  # a smooth rate: only h² q⃛ ≈ 1e-7 rad/s
