"""Mass estimators: the paper's closed forms on exact θ (point masses and a real drum), their
not-identifiable flags and first-order σ; the physical fit on synthetic stacks (exact, with
torque offsets, dropped nuisance columns, empty); its σ with and without the stack's noise
data; series along θ̂(t)."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest
from test_crb import period_rows

from rassor_pin.control.icl import StackData
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation import crb
from rassor_pin.estimation.estimators import (
    DEFAULT_ESTIMATOR,
    ESTIMATOR_NAMES,
    estimate_all,
    series,
)
from rassor_pin.estimation.paper_estimators import (
    PAPER_ESTIMATORS,
    eq17,
    eq17_series,
    point_regolith,
    theta_covariance,
)
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.estimation.physical import physical_masses
from rassor_pin.estimation.windows import _unseen_crossings, drift_columns, offset_columns
from rassor_pin.model.loading import load_model
from rassor_pin.params import KnownConstants, theta_from_physical

TOL_EXACT_KG = 1e-9
"""Exact θ in → mass out to rounding [kg]."""
TOL_PHYSICAL_KG = 1e-8
"""The physical fit on a noise-free stack (a 7×7 solve on a conditioned S) [kg]."""
N_SIGMA = 5.0
"""A noisy estimate lies within this many of its σ."""

M1, A1, A2, M_EX, M_REG, G = 5.0, 0.3, 0.092, 5.0, 3.0, 1.65
FV, FS = (1.3, 1.1), (0.2, 0.4)
# A real arm and drum: arm first moment 0.9 kg·m, inertia 0.21 kg·m²; drum shell centred on its
# axis (0.1125 kg·m²), a lump of 3 kg at 0.1 m with its own 0.0034 kg·m².
REAL = KnownConstants(
    m1=5.0, a1=0.3, m_ex=5.0, g=1.65, m1_lc1=0.9, I1=0.21163333, drum_first_moment=0.0,
    drum_inertia=0.1125,
)  # fmt: skip
H2_REAL, I2_REAL = 3.0 * 0.10, 0.1125 + 0.0034 + 3.0 * 0.10**2


@functools.cache
def paper():  # type: ignore[no-untyped-def]
    """(robot, payload model, θ, constants) of the shipped paper arm (Table 1, 3 kg)."""
    robot = load_model(with_geometry=False)
    return robot, PayloadModel(Regressor(robot)), robot.paper.theta, robot.paper.constants


def real_theta() -> np.ndarray:
    """θ of REAL written out by hand (p1 = I1 + I2 + m2 a1², ...)."""
    m2, a1, g = REAL.m_ex + 3.0, REAL.a1, REAL.g
    return np.array(
        [REAL.I1 + I2_REAL + m2 * a1**2, I2_REAL, a1 * H2_REAL, g * (REAL.m1_lc1 + m2 * a1),
         g * H2_REAL, *FV, *FS]
    )  # fmt: skip


def test_the_shipped_arm_is_the_papers_point_masses() -> None:
    _, _, theta, _ = paper()
    np.testing.assert_allclose(theta, theta_from_physical(M1, M_EX + M_REG, A1, A2, G, FV, FS))


@pytest.mark.parametrize("name", sorted(PAPER_ESTIMATORS))
@pytest.mark.parametrize("m_reg", [0.5, 3.0, 10.0])
def test_closed_forms_exact_on_point_masses(name: str, m_reg: float) -> None:
    _, _, _, c = paper()
    theta = theta_from_physical(M1, M_EX + m_reg, A1, A2, G, FV, FS)
    est = PAPER_ESTIMATORS[name](theta, c)
    assert est.identifiable, est.reason
    assert est.kg == pytest.approx(m_reg, abs=TOL_EXACT_KG)


@pytest.mark.parametrize("name", ["g1", "inertia"])
def test_closed_forms_exact_on_a_real_drum(name: str) -> None:
    assert PAPER_ESTIMATORS[name](real_theta(), REAL).kg == pytest.approx(3.0, abs=TOL_EXACT_KG)


def test_eq17_is_wrong_on_a_real_drum() -> None:
    """p2 = I_drum + I_reg ≠ m2 a2²: eq. (17) returns negative kilograms; the point-regolith
    form reads low by a²/(a² + k²)."""
    assert eq17(real_theta(), REAL).kg == pytest.approx(H2_REAL**2 / I2_REAL - 5.0, abs=1e-9)
    assert eq17(real_theta(), REAL).kg < 0
    pr = point_regolith(real_theta(), REAL).kg
    assert pr == pytest.approx(H2_REAL**2 / (I2_REAL - 0.1125), abs=TOL_EXACT_KG) and pr < 3


@pytest.mark.parametrize("name", sorted(PAPER_ESTIMATORS))
@pytest.mark.parametrize("bad", ["zero", "nan", "p2"])
def test_closed_forms_refuse_unconverged_theta(name: str, bad: str) -> None:
    _, _, theta, c = paper()
    th = {"zero": np.zeros(9), "nan": np.full(9, np.nan), "p2": theta * [1, 0, *[1] * 7]}[bad]
    est = PAPER_ESTIMATORS[name](th, c)
    if bad == "p2" and name in ("g1", "inertia"):
        return  # they do not use p2
    assert not est.identifiable and math.isnan(est.kg) and est.reason


def test_eq17_std_from_theta_cov() -> None:
    _, _, theta, c = paper()
    est = eq17(theta, c, np.diag(np.full(9, 1e-8)))
    p2, G2 = theta[1], theta[4]
    J = np.array([-(G2**2) / (p2**2 * G**2), 2 * G2 / (p2 * G**2)])
    assert est.std_kg == pytest.approx(math.sqrt(1e-8 * J @ J), rel=1e-9)


# --- the physical fit on synthetic stacks ---------------------------------------------------


def windows(rng: np.random.Generator, x: np.ndarray, noise: float, n: int = 20):  # type: ignore[no-untyped-def]
    """Windows of n periods of random rows (test_crb.period_rows: the offset columns last)
    with 𝒯 = 𝒴a x + noise, and their noise data."""
    Ua = period_rows(rng)
    tau = Ua @ x + noise * rng.normal(size=Ua.shape[:2])
    cY = np.concatenate([np.zeros((1, *Ua.shape[1:])), np.cumsum(Ua, axis=0)])
    cT = np.concatenate([np.zeros((1, 2)), np.cumsum(tau, axis=0)])
    ends = np.arange(n, Ua.shape[0] + 1)
    Ya, T = cY[ends] - cY[ends - n], cT[ends] - cT[ends - n]
    S, b = np.einsum("kri,krj->ij", Ya, Ya), np.einsum("kri,kr->i", Ya, T)
    j = np.arange(0, Ua.shape[0], crb.STRIDE)
    noise = crb.stack_noise(Ya, T, ends, np.ones(n), 1.0, (j, Ua[j]))
    return S, b, noise, float(np.sum(T * T)), T.size


def test_physical_exact_on_a_noise_free_stack_with_offsets() -> None:
    _, model, theta, _ = paper()
    beta = np.array([0.05, -0.03])
    S, b, noise, *_ = windows(np.random.default_rng(1), np.concatenate([theta, beta]), 0.0)
    st = crb.NoisyStack(S, b, 100, offset_columns(2), noise=noise)
    est = physical_masses(model, st)["regolith"]
    assert est.identifiable and est.name == DEFAULT_ESTIMATOR
    assert est.kg == pytest.approx(M_REG, abs=TOL_PHYSICAL_KG)
    assert est.details["tau_offset1_Nm"] == pytest.approx(beta[0], abs=1e-9)
    plain = physical_masses(model, st, use_extra=False)["regolith"]
    assert abs(plain.kg - M_REG) > 1e3 * TOL_PHYSICAL_KG  # the offsets matter


def test_physical_sigma_with_noise_data_and_without() -> None:
    """On white noise the noise-data σ and the bare stack's overlap × residual σ agree (both
    model overlapping windows of white noise), and the estimate lies within N_SIGMA of it."""
    _, model, theta, _ = paper()
    x = np.concatenate([theta, [0.05, -0.03]])
    S, b, noise, tss, rows = windows(np.random.default_rng(2), x, 0.01)
    rich = physical_masses(model, crb.NoisyStack(S, b, 100, offset_columns(2), noise=noise))
    bare = physical_masses(model, StackData(S, b, 100, offset_columns(2), tss, 1.0, 20.0, rows))
    r, p = rich["regolith"], bare["regolith"]
    assert abs(r.kg - M_REG) < N_SIGMA * r.std_kg
    assert r.std_kg == pytest.approx(p.std_kg, rel=0.3)
    assert r.crb_std_kg <= r.std_kg * 1.05 and math.isnan(p.crb_std_kg)
    assert json.loads(json.dumps(r.to_dict()))["crb_std_kg"] == pytest.approx(r.crb_std_kg)


def test_physical_drops_nuisance_columns_it_cannot_separate() -> None:
    """Offset and drift columns the data cannot tell apart (here all zero) are dropped."""
    _, model, theta, _ = paper()
    S9, b9, *_ = windows(np.random.default_rng(3), np.concatenate([theta, [0, 0]]), 0.0)
    S = np.zeros((13, 13))
    S[:9, :9] = S9[:9, :9]
    b = np.concatenate([b9[:9], np.zeros(4)])
    st = StackData(S, b, 100, offset_columns(2) + drift_columns(2))
    est = physical_masses(model, st)["regolith"]
    assert est.identifiable and est.details["nuisance_columns"] == 0
    assert est.kg == pytest.approx(M_REG, abs=TOL_PHYSICAL_KG)


def test_empty_stack_is_not_identifiable() -> None:
    _, model, _, _ = paper()
    est = physical_masses(model, StackData(np.zeros((9, 9)), np.zeros(9), 0))["regolith"]
    assert not est.identifiable and "stack" in est.reason


def test_estimate_all_gives_every_estimator_with_sigma() -> None:
    _, model, theta, _ = paper()
    S, b, noise, *_ = windows(np.random.default_rng(4), np.concatenate([theta, [0, 0]]), 0.01)
    st = crb.NoisyStack(S, b, 100, offset_columns(2), noise=noise)
    theta_ls = np.linalg.solve(S, b)[:9]
    out = estimate_all(theta_ls, model, stack=st)
    assert set(out) == set(ESTIMATOR_NAMES)
    assert theta_covariance(model, st) is not None
    for name, est in out.items():
        assert est.identifiable, name
        assert abs(est.kg - M_REG) < N_SIGMA * est.std_kg, f"{name}: {est.kg=} {est.std_kg=}"


def test_series_matches_pointwise() -> None:
    _, model, theta, c = paper()
    hist = theta + np.random.default_rng(5).normal(0.0, 1e-3, (20, 9))
    hist[0] = 0.0
    for name in PAPER_ESTIMATORS:
        s = series(name, hist, model)
        assert math.isnan(s[0]), name
        if name == "eq17":
            np.testing.assert_array_equal(s, eq17_series(hist, c))
        for i in (5, 19):
            assert s[i] == pytest.approx(PAPER_ESTIMATORS[name](hist[i], c).kg, abs=1e-12)
    with pytest.raises(KeyError):
        series("nope", hist, model)


def test_a_stop_between_samples_is_found_without_a_sampled_sign_change() -> None:
    """A rate that decelerates to rest and chatters there without changing sign at the samples
    (the excavator's arm joint at t = 4.848 s: −1.4e-5, −2.7e-4, −6.2e-5 rad/s) marks every
    window over the stop; windows where |q̇| stays above its step change (3e-4) mark none."""
    chatter = [-1.79e-3, -1.49e-3, -1.19e-3, -8.9e-4, -5.9e-4, -2.9e-4, -1.4e-5, -2.7e-4, -6.2e-5]
    dq = np.concatenate([-3e-4 * np.arange(40, 6, -1), chatter, -3e-4 * np.arange(1, 41)])
    ks = np.arange(5, dq.size)
    found = _unseen_crossings(dq[:, None], ks, 5)[:, 0]
    over_stop = (ks - 5 <= 34 + 8) & (ks - 1 >= 34 + 6)  # windows holding periods 40-42
    assert np.all(found[over_stop] > 0)
    far = np.array([np.abs(dq[k - 5 : k + 1]).min() > 2 * 3e-4 for k in ks])
    assert far.sum() > 40 and np.all(found[far] == 0)
