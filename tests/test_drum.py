"""urdf/rassor_drum.urdf: a real arm, a thin-shell drum centred on its axis and a lump of
regolith. θ by hand from rigid-body formulas; eq. (17) fails there, the default estimator
does not."""

from __future__ import annotations

import math

import numpy as np
import pytest
import urdf_factory as uf

from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.estimators import DEFAULT_ESTIMATOR, estimate_all
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.estimation.windows import rebuild_stack
from rassor_pin.model.loading import load_model
from rassor_pin.model.robot import RobotModel
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import simulate

TOL_THETA = 1e-7
"""θ from Pinocchio vs by hand (the URDF's inertias have 12 significant digits) [SI]."""
TOL_CLEAN_G = 1.0
"""Default estimator on a noise-free closed-loop run of the drum URDF [g]."""
TOL_NOISE_G = 10.0
"""... with white noise σ_τ = 0.01 N·m (the short test run) [g]."""
RUN_S = 10.0
"""Closed-loop test duration [s]."""

G = 1.65
A1 = 0.3
# arm: 4 kg box rod 0.30 × 0.04 × 0.05 m at x = 0.15, + a 1 kg motor cylinder (r 0.04, L 0.08,
# axis y) on the drum axis; drum: 5 kg thin shell r 0.15, L 0.3, axis y, centred; regolith:
# 3 kg box 0.06 × 0.28 × 0.10 m at x = 0.10.
ROD_M, ROD_SIZE, ROD_X = 4.0, (0.30, 0.04, 0.05), 0.15
MOTOR_M, MOTOR_R, MOTOR_L = 1.0, 0.04, 0.08
DRUM_M, DRUM_R, DRUM_L = 5.0, 0.15, 0.3
REG_M, REG_SIZE, REG_X = 3.0, (0.06, 0.28, 0.10), 0.10
Y_AXIS = (0.0, 1.0, 0.0)


def shell_inertia(mass: float, r: float, length: float) -> np.ndarray:
    """Thin cylindrical shell about its centre, axis along y."""
    across = 0.5 * mass * r * r + mass * length * length / 12.0
    return np.diag([across, mass * r * r, across])


@pytest.fixture(scope="module")
def drum() -> RobotModel:
    return load_model("rassor_drum.urdf", G, with_geometry=False)


@pytest.fixture(scope="module")
def model(drum: RobotModel) -> PayloadModel:
    """The payload model in the paper's θ."""
    return PayloadModel(Regressor(drum))


def hand_theta(m_reg: float = REG_M) -> tuple[np.ndarray, dict[str, float]]:
    rod = uf.box_inertia(ROD_M, ROD_SIZE)
    motor = uf.cylinder_inertia(MOTOR_M, MOTOR_R, MOTOR_L, axis=1)
    I1 = uf.inertia_about_axis(ROD_M, rod, (ROD_X, 0, 0), Y_AXIS) + uf.inertia_about_axis(
        MOTOR_M, motor, (A1, 0, 0), Y_AXIS
    )
    m1_lc1 = ROD_M * ROD_X + MOTOR_M * A1
    I_drum = uf.inertia_about_axis(DRUM_M, shell_inertia(DRUM_M, DRUM_R, DRUM_L), (0, 0, 0), Y_AXIS)
    reg = uf.box_inertia(m_reg, REG_SIZE)
    I_reg = uf.inertia_about_axis(m_reg, reg, (REG_X, 0, 0), Y_AXIS)
    m2 = DRUM_M + m_reg
    h2 = m_reg * REG_X
    I2 = I_drum + I_reg
    theta = np.array(
        [I1 + I2 + m2 * A1**2, I2, A1 * h2, G * (m1_lc1 + m2 * A1), G * h2, 1.3, 1.1, 0.2, 0.4]
    )
    return theta, {"I1": I1, "m1_lc1": m1_lc1, "drum_inertia": I_drum}


def test_constants_by_hand(drum: RobotModel) -> None:
    _, known = hand_theta()
    c = drum.require_paper().constants
    assert c.m1 == pytest.approx(ROD_M + MOTOR_M, abs=1e-12)
    assert c.a1 == pytest.approx(A1, abs=1e-12)
    assert c.m_ex == pytest.approx(DRUM_M, abs=1e-12)
    assert c.g == G
    assert c.m1_lc1 == pytest.approx(known["m1_lc1"], abs=TOL_THETA)
    assert c.I1 == pytest.approx(known["I1"], abs=TOL_THETA)
    assert c.drum_inertia == pytest.approx(known["drum_inertia"], abs=TOL_THETA)
    assert c.drum_first_moment == pytest.approx(0.0, abs=1e-12)  # centred ON its axis
    assert drum.paper.m_reg == pytest.approx(REG_M)
    assert drum.paper.m2 == pytest.approx(DRUM_M + REG_M)


def test_theta_by_hand(drum: RobotModel) -> None:
    theta, _ = hand_theta()
    np.testing.assert_allclose(drum.paper.theta, theta, rtol=0, atol=TOL_THETA)
    # the numbers in the URDF's header comment
    np.testing.assert_allclose(
        drum.paper.theta[:5], [1.07753333, 0.1459, 0.09, 5.445, 0.495], rtol=0, atol=1e-8
    )


@pytest.mark.parametrize("m_reg", [0.0, 1.0, 6.0])
def test_theta_with_other_regolith_mass(drum: RobotModel, m_reg: float) -> None:
    """with_payload_masses keeps the lump's centre and scales its inertia."""
    theta, _ = hand_theta(m_reg)
    other = drum.with_payload_masses({"regolith": m_reg})
    assert other.payload_masses() == {"regolith": m_reg}
    np.testing.assert_allclose(other.require_paper().theta, theta, rtol=0, atol=TOL_THETA)


def eq17_by_hand(theta: np.ndarray, drum: RobotModel) -> float:
    """m_reg of eq. (17), G2² / (p2 g²) − m_ex, and of its p3 twin, p3² / (a1² p2) − m_ex."""
    c = drum.require_paper().constants
    return float(theta[4] ** 2 / (theta[1] * c.g**2) - c.m_ex)


def refused_as_negative(estimate, kg: float) -> None:
    assert not estimate.identifiable and math.isnan(estimate.kg)
    assert "is negative" in estimate.reason and f"{kg:.4g}" in estimate.reason, estimate.reason


def test_estimators_on_exact_theta(drum: RobotModel, model: PayloadModel) -> None:
    out = estimate_all(drum.paper.theta, model)
    kg = eq17_by_hand(drum.paper.theta, drum)
    assert kg < 0  # eq. (17) assumes p2 = m2 a2²: nonsense here, and refused as such
    refused_as_negative(out["eq17"], kg)
    refused_as_negative(out["eq17_p3"], kg)  # p3 = a1 G2 / g for this θ: the same number
    for name in ("g1", "inertia", "physical"):
        assert out[name].kg == pytest.approx(REG_M, abs=1e-9), name
    assert DEFAULT_ESTIMATOR in ("g1", "inertia", "physical")


@pytest.mark.parametrize(
    ("sensors", "tol_g"),
    [(SensorModel(), TOL_CLEAN_G), (SensorModel(tau_noise_std=0.01, seed=3), TOL_NOISE_G)],
    ids=["clean", "tau-noise"],
)
def test_closed_loop_recovers_mass(
    drum: RobotModel, model: PayloadModel, sensors: SensorModel, tol_g: float
) -> None:
    res = simulate(drum, paper_trajectory(), duration=RUN_S, sensors=sensors)
    stack = rebuild_stack(res, offsets=True, drift=True)
    out = estimate_all(res.theta_hat[-1], model, stack=stack)
    default = out[DEFAULT_ESTIMATOR]
    assert default.identifiable
    assert abs(default.kg - REG_M) * 1000 < tol_g
    assert math.isfinite(default.std_kg)
    kg = eq17_by_hand(res.theta_hat[-1], drum)
    assert abs(kg - REG_M) > 1.0 and not out["eq17"].identifiable  # eq. (17): kilograms off
