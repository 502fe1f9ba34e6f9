"""Mass estimators: analytic cases (exact θ in → exact mass out), the not-identifiable flags,
the constrained least squares on synthetic stacks, series."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rassor_pin.estimation import payload
from rassor_pin.model.loading import KnownConstants
from rassor_pin.params import N_THETA, theta_from_physical

TOL_EXACT_KG = 1e-9
"""Exact θ in → mass out to rounding [kg]."""
TOL_PHYSICAL_KG = 1e-8
"""The constrained LS on a noise-free stack (a 7×7 solve on a conditioned S) [kg]."""

# Paper Table 1 (point masses): m1 = 5 kg at a1 = 0.3 m, m_ex = 5 kg, m_reg = 3 kg at a2.
M1, A1, A2, M_EX, M_REG, G = 5.0, 0.3, 0.092, 5.0, 3.0, 1.65
FV, FS = (1.3, 1.1), (0.2, 0.4)
POINT = KnownConstants(
    m1=M1,
    a1=A1,
    m_ex=M_EX,
    g=G,
    m1_lc1=M1 * A1,
    I1=M1 * A1**2,
    drum_first_moment=M_EX * A2,
    drum_inertia=M_EX * A2**2,
)
THETA_POINT = theta_from_physical(M1, M_EX + M_REG, A1, A2, G, FV, FS)

# A real arm and drum: arm first moment 0.9 kg·m, inertia 0.21 kg·m²; drum shell centred
# on its axis (0.1125 kg·m²), a lump of 3 kg at 0.1 m with its own 0.0034 kg·m².
REAL = KnownConstants(
    m1=5.0, a1=0.3, m_ex=5.0, g=1.65, m1_lc1=0.9, I1=0.21163333, drum_first_moment=0.0,
    drum_inertia=0.1125,
)  # fmt: skip
H2_REAL = 3.0 * 0.10
I2_REAL = 0.1125 + 0.0034 + 3.0 * 0.10**2


def real_theta(m_reg: float = 3.0) -> np.ndarray:
    """θ = A φ + c for REAL, written out by hand (p1 = I1 + I2 + m2 a1², ...)."""
    m2 = REAL.m_ex + m_reg
    a1, g = REAL.a1, REAL.g
    return np.array(
        [REAL.I1 + I2_REAL + m2 * a1**2, I2_REAL, a1 * H2_REAL, g * (REAL.m1_lc1 + m2 * a1),
         g * H2_REAL, *FV, *FS]
    )  # fmt: skip


ALL_POINT_EXACT = ("eq17", "eq17_p3", "point_regolith", "g1", "inertia", "physical")


@pytest.mark.parametrize("name", ALL_POINT_EXACT)
def test_exact_theta_point_mass(name: str) -> None:
    est = payload.ESTIMATORS[name](THETA_POINT, POINT)
    assert est.identifiable, est.reason
    assert est.kg == pytest.approx(M_REG, abs=TOL_EXACT_KG)
    assert est.name == name


@pytest.mark.parametrize("m_reg", [0.5, 3.0, 10.0])
def test_exact_theta_any_mass(m_reg: float) -> None:
    theta = theta_from_physical(M1, M_EX + m_reg, A1, A2, G, FV, FS)
    for name in ALL_POINT_EXACT:
        assert payload.ESTIMATORS[name](theta, POINT).kg == pytest.approx(m_reg, abs=1e-9)


@pytest.mark.parametrize("name", ["g1", "inertia", "physical"])
def test_exact_theta_real_drum(name: str) -> None:
    est = payload.ESTIMATORS[name](real_theta(), REAL)
    assert est.identifiable
    assert est.kg == pytest.approx(3.0, abs=TOL_EXACT_KG)


def test_eq17_is_wrong_on_a_real_drum() -> None:
    """p2 = I_drum + I_reg ≠ m2 a2²: eq. (17) returns negative kilograms."""
    est = payload.eq17(real_theta(), REAL)
    expected = H2_REAL**2 / I2_REAL - REAL.m_ex  # G2²/(p2 g²) − m_ex
    assert est.kg == pytest.approx(expected, abs=TOL_EXACT_KG)
    assert est.kg < 0
    # the point-mass-regolith estimator reads low by a²/(a² + k²) for the lump
    pr = payload.point_regolith(real_theta(), REAL)
    assert pr.kg == pytest.approx(H2_REAL**2 / (I2_REAL - 0.1125), abs=TOL_EXACT_KG)
    assert pr.kg < 3.0


@pytest.mark.parametrize("p2", [0.0, -0.01, 1e-14])
@pytest.mark.parametrize("name", ["eq17", "eq17_p3", "point_regolith"])
def test_p2_not_positive_is_not_identifiable(p2: float, name: str) -> None:
    theta = THETA_POINT.copy()
    theta[1] = p2
    est = payload.ESTIMATORS[name](theta, POINT)
    assert not est.identifiable
    assert math.isnan(est.kg) and math.isnan(est.std_kg)
    assert est.reason


@pytest.mark.parametrize("name", sorted(payload.ESTIMATORS))
def test_zero_theta_is_not_identifiable(name: str) -> None:
    """θ̂(0) = 0: no estimator reports a mass (no ±1e6 kg)."""
    est = payload.ESTIMATORS[name](np.zeros(9), POINT)
    assert not est.identifiable
    assert math.isnan(est.kg)


@pytest.mark.parametrize("name", sorted(payload.ESTIMATORS))
def test_non_finite_theta(name: str) -> None:
    theta = THETA_POINT.copy()
    theta[:5] = np.nan
    est = payload.ESTIMATORS[name](theta, POINT)
    assert not est.identifiable


def test_registry_and_default() -> None:
    assert payload.DEFAULT_ESTIMATOR in payload.ESTIMATORS
    assert "eq17" in payload.ESTIMATORS
    out = payload.estimate_all(THETA_POINT, POINT)
    assert set(out) == set(payload.ESTIMATORS)
    json.dumps({k: v.to_dict() for k, v in out.items()}, allow_nan=False)  # NaN → None
    assert out["eq17"].to_dict()["std_kg"] is None


def test_eq17_std_from_theta_cov() -> None:
    cov = np.diag(np.full(9, 1e-8))
    est = payload.eq17(THETA_POINT, POINT, cov)
    p2, G2 = THETA_POINT[1], THETA_POINT[4]
    J1 = -(G2**2) / (p2**2 * G**2)
    J4 = 2 * G2 / (p2 * G**2)
    assert est.std_kg == pytest.approx(math.sqrt(1e-8 * (J1**2 + J4**2)), rel=1e-9)


def test_physical_map_reproduces_theta() -> None:
    A, c = payload.physical_map(REAL)
    phi = np.array([8.0, H2_REAL, I2_REAL, *FV, *FS])
    np.testing.assert_allclose(A @ phi + c, real_theta(), rtol=0, atol=1e-12)


# --- synthetic stacks ----------------------------------------------------------------------

N_WINDOWS = 400
SIGMA_T = 1e-3
"""White noise on each 𝒯ᵢ entry [N·m·s] of the synthetic stacks."""
STD_RATIO_BOUNDS = (0.5, 2.0)
"""Reported σ / σ from the known noise SIGMA_T, on one seeded stack (measured 0.88 for every
estimator, 0.83 with offset columns; s² comes from a χ²(2) constraint violation, so σ
scatters by ~±50 % from seed to seed)."""
N_SIGMA = 5.0
"""A noisy estimate lies within this many of its own (bounded) σ."""
TOL_SERIES_KG = 1e-13
"""``series("physical")`` vs a weighted least squares written out here (measured 7e-15 kg)."""
H_GRADIENT = 1e-7
"""Step of the central differences of an estimator in θ, for its σ by the delta method."""


def synthetic_rows(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random 𝒴ᵢ (n, 2, 9) with a paper-like sparsity (p1 only on row 1, G on both...)."""
    Y = rng.normal(size=(n, 2, 9)) * np.array([0.05, 0.05, 0.05, 0.1, 0.1, 0.02, 0.02, 0.2, 0.2])
    Y[:, 1, 0] = 0.0  # p1 only in joint 1's row
    Y[:, 1, 3] = 0.0  # G1 only in joint 1's row
    Y[:, 0, 6] = Y[:, 0, 8] = 0.0  # joint 2's friction only in its row
    Y[:, 1, 5] = Y[:, 1, 7] = 0.0
    return Y


def known_noise_std(
    name: str, constants: KnownConstants, stack: payload.StackData, theta: np.ndarray
) -> float:
    """σ [kg] of an estimator on ``stack`` from the known noise SIGMA_T on 𝒯: the physical
    fit's from (Aₐᵀ S Aₐ)⁻¹ (nuisance columns free), the others' by the delta method on
    Cov θ̂ = SIGMA_T² (S⁻¹)_θθ with a central-difference gradient at ``theta``."""
    k = len(stack.extra)
    n = N_THETA
    if name.startswith("physical"):
        A, _ = payload.physical_map(constants)
        Aa = np.zeros((n + k, A.shape[1] + k))
        Aa[:n, : A.shape[1]] = A
        Aa[n:, A.shape[1] :] = np.eye(k)
        return SIGMA_T * math.sqrt(np.linalg.inv(Aa.T @ stack.S @ Aa)[0, 0])
    f = payload.ESTIMATORS[name]
    h = H_GRADIENT
    grad = np.array(
        [
            (f(theta + h * u, constants).kg - f(theta - h * u, constants).kg) / (2 * h)
            for u in np.eye(n)
        ]
    )
    return SIGMA_T * math.sqrt(grad @ np.linalg.inv(stack.S)[:n, :n] @ grad)


def assert_std_bounded(name: str, std: float, expected: float) -> None:
    ratio = std / expected
    lo, hi = STD_RATIO_BOUNDS
    assert lo < ratio < hi, f"{name}: {std=} {expected=} {ratio=}"


def make_stack(Y: np.ndarray, T: np.ndarray, extra: tuple[str, ...] = (), cols=None):  # type: ignore[no-untyped-def]
    Ya = Y if cols is None else np.concatenate([Y, cols], axis=2)
    S = np.einsum("pri,prj->ij", Ya, Ya)
    b = np.einsum("pri,pr->i", Ya, T)
    return payload.StackData(S, b, Y.shape[0], extra)


def test_physical_exact_on_noise_free_stack(rng: np.random.Generator) -> None:
    Y = synthetic_rows(rng, N_WINDOWS)
    stack = make_stack(Y, Y @ real_theta())
    est = payload.physical(None, REAL, stack=stack)
    assert est.identifiable
    assert est.kg == pytest.approx(3.0, abs=TOL_PHYSICAL_KG)
    assert est.details["a2_m"] == pytest.approx(H2_REAL / 8.0, rel=1e-8)
    assert est.std_kg < 1e-9  # no constraint violation, no spread


def test_physical_recovers_mass_with_known_noise() -> None:
    """Over many noisy stacks the error is unbiased and the std is calibrated: mean s²/σ² ≈ 1,
    |z| < 2 in ≈ 95 % of the trials."""
    rng = np.random.default_rng(7)
    trials = 200
    z = np.empty(trials)
    ratio = np.empty(trials)
    for i in range(trials):
        Y = synthetic_rows(rng, N_WINDOWS)
        T = Y @ real_theta() + rng.normal(0.0, SIGMA_T, (N_WINDOWS, 2))
        stack = make_stack(Y, T)
        fit = payload.fit_physical(stack, REAL)
        assert fit is not None
        A, _ = payload.physical_map(REAL)
        true_var = SIGMA_T**2 * np.linalg.inv(A.T @ stack.S @ A)[0, 0]
        est = payload.physical(None, REAL, stack=stack)
        z[i] = (est.kg - 3.0) / math.sqrt(true_var)
        ratio[i] = fit.s2 / SIGMA_T**2
    assert abs(z.mean()) < 0.3
    assert 0.9 < np.mean(np.abs(z) < 2.0) <= 1.0
    assert ratio.mean() == pytest.approx(1.0, abs=0.25)


def test_physical_with_offset_columns(rng: np.random.Generator) -> None:
    """A torque offset β enters 𝒯 as β Δt: the offset-augmented LS recovers both."""
    dt_window = 0.2
    beta = np.array([0.05, -0.03])
    Y = synthetic_rows(rng, N_WINDOWS)
    Y[:, 0, 3] += 0.1  # a non-zero mean of the G1 column (cos q1 > 0), as on the robot
    cols = np.broadcast_to(np.eye(2) * dt_window, (N_WINDOWS, 2, 2))
    T = Y @ real_theta() + dt_window * beta + rng.normal(0.0, SIGMA_T, (N_WINDOWS, 2))
    stack = make_stack(Y, T, ("tau_offset1_Nm", "tau_offset2_Nm"), cols)
    est = payload.physical(None, REAL, stack=stack)
    assert_std_bounded(
        "physical", est.std_kg, known_noise_std("physical", REAL, stack, real_theta())
    )
    assert est.kg == pytest.approx(3.0, abs=N_SIGMA * est.std_kg)
    assert est.details["tau_offset1_Nm"] == pytest.approx(beta[0], abs=0.01)
    assert est.details["tau_offset2_Nm"] == pytest.approx(beta[1], abs=0.01)
    plain = payload.physical_nooffset(None, REAL, stack=stack)
    assert abs(plain.kg - 3.0) > 10 * abs(est.kg - 3.0)


def test_empty_stack_is_not_identifiable() -> None:
    empty = payload.StackData(np.zeros((9, 9)), np.zeros(9), 0)
    est = payload.physical(THETA_POINT, POINT, stack=empty)
    assert not est.identifiable
    assert "stack" in est.reason


def test_estimate_all_with_stack_gives_uncertainties(rng: np.random.Generator) -> None:
    Y = synthetic_rows(rng, N_WINDOWS)
    T = Y @ THETA_POINT + rng.normal(0.0, SIGMA_T, (N_WINDOWS, 2))
    stack = make_stack(Y, T)
    theta_ls = np.linalg.solve(stack.S, stack.b)
    out = payload.estimate_all(theta_ls, POINT, stack=stack)
    for name, est in out.items():
        assert est.identifiable, name
        assert_std_bounded(name, est.std_kg, known_noise_std(name, POINT, stack, theta_ls))
        assert abs(est.kg - M_REG) < N_SIGMA * est.std_kg, f"{name}: {est.kg=} {est.std_kg=}"


# --- series --------------------------------------------------------------------------------


def test_series_matches_pointwise() -> None:
    rng = np.random.default_rng(3)
    hist = THETA_POINT + rng.normal(0.0, 1e-3, (20, 9))
    hist[0] = 0.0  # not identifiable at t = 0
    for name in payload.ESTIMATORS:
        s = payload.series(name, hist, POINT)
        assert s.shape == (20,)
        assert math.isnan(s[0]), name
        if name == "eq17":
            np.testing.assert_array_equal(s, payload.eq17_series(hist, POINT))
        for i in (5, 19):
            est = payload.ESTIMATORS[name](hist[i], POINT)
            assert s[i] == pytest.approx(est.kg, abs=1e-12), name


def test_series_physical_in_stack_metric(rng: np.random.Generator) -> None:
    Y = synthetic_rows(rng, N_WINDOWS)
    stack = make_stack(Y, Y @ THETA_POINT)
    hist = np.vstack([THETA_POINT, THETA_POINT + 1e-4])
    s = payload.series("physical", hist, POINT, stack=stack)
    # φ = argmin ‖Lᵀ(A φ + c − θ)‖ with S = L Lᵀ, m_reg = φ₀ − m_ex
    A, c = payload.physical_map(POINT)
    L = np.linalg.cholesky(stack.S)
    ref = [np.linalg.lstsq(L.T @ A, L.T @ (th - c), rcond=None)[0][0] - POINT.m_ex for th in hist]
    np.testing.assert_allclose(s, ref, rtol=0, atol=TOL_SERIES_KG)
    assert s[0] == pytest.approx(M_REG, abs=TOL_SERIES_KG)
    # the metric matters: the identity metric projects the perturbed θ elsewhere (1e-5 kg)
    plain = payload.series("physical", hist, POINT)
    assert abs(plain[1] - s[1]) > 1e3 * TOL_SERIES_KG, f"{plain[1] - s[1]=}"
    with pytest.raises(KeyError):
        payload.series("nope", hist, POINT)
    with pytest.raises(ValueError):
        payload.series("eq17", np.zeros((3, 8)), POINT)


def test_physical_drops_nuisance_columns_it_cannot_separate(rng: np.random.Generator) -> None:
    """Offset and drift columns that the data cannot tell apart (here: all zero) are dropped
    instead of making the default estimator not identifiable."""
    Y = synthetic_rows(rng, N_WINDOWS)
    extra = ("tau_offset1_Nm", "tau_offset2_Nm", "tau_drift1_Nm_per_s", "tau_drift2_Nm_per_s")
    stack = make_stack(Y, Y @ real_theta(), extra, np.zeros((N_WINDOWS, 2, 4)))
    est = payload.physical(None, REAL, stack=stack)
    assert est.identifiable
    assert est.kg == pytest.approx(3.0, abs=TOL_PHYSICAL_KG)
    assert est.details["nuisance_columns"] == 0
