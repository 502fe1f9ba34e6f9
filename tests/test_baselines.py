"""Baselines (static weighing, gradient-only adaptation) and the offline stack rebuild."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rassor_pin.control.gains import Gains
from rassor_pin.control.icl import StackPolicy
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.estimators import DEFAULT_ESTIMATOR
from rassor_pin.estimation.paper_estimators import PAPER_ESTIMATORS
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.estimation.physical import physical_masses
from rassor_pin.estimation.windows import drift_columns, offset_columns, rebuild_stack
from rassor_pin.exceptions import JointStructureError
from rassor_pin.model.loading import load_model
from rassor_pin.model.robot import RobotModel
from rassor_pin.sim.baselines import (
    GRADIENT_ONLY_K_ICL,
    gradient_only,
    gravity_torque,
    static_weighing,
)
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import simulate

TOL_EXACT_KG = 1e-9
"""Static weighing with perfect sensors, or a pure bias (it cancels) [kg]."""
TOL_STACK_REL = 1e-9
"""Rebuilt stack vs the controller's, relative to max |S| (summation order only)."""
RUN_S = 8.0
"""Closed-loop test duration [s]."""


def test_gravity_torque_is_G(robot: RobotModel) -> None:
    q = np.array([0.7, -2.0])
    th = robot.paper.theta
    G1 = th[3] * math.cos(q[0]) + th[4] * math.cos(q[0] + q[1])
    G2 = th[4] * math.cos(q[0] + q[1])
    np.testing.assert_allclose(gravity_torque(robot, q), [G1, G2], atol=1e-12)


@pytest.mark.parametrize("method", ["arm", "both"])
def test_static_exact_and_bias_cancels(robot: RobotModel, method: str) -> None:
    for sensors in (SensorModel(), SensorModel(tau_bias=(0.05, -0.02))):
        w = static_weighing(robot, sensors, method=method)
        assert w.estimate.kg == pytest.approx(robot.paper.m_reg, abs=TOL_EXACT_KG)
        assert w.estimate.identifiable


def test_static_drift_error_is_analytic(robot: RobotModel) -> None:
    d, gap = (0.002, 0.001), 30.0
    w = static_weighing(robot, SensorModel(tau_drift=d), gap_s=gap)
    c = robot.paper.constants
    lever = c.g * c.a1 * math.cos(1.0)
    m_reg = robot.paper.m_reg
    assert w.estimate.kg - m_reg == pytest.approx(d[0] * gap / lever, abs=TOL_EXACT_KG)
    both = static_weighing(robot, SensorModel(tau_drift=d), gap_s=gap, method="both")
    assert both.estimate.kg - m_reg == pytest.approx((d[0] - d[1]) * gap / lever, abs=TOL_EXACT_KG)


def test_static_noise_within_its_std(robot: RobotModel) -> None:
    errs = []
    for seed in range(20):
        w = static_weighing(robot, SensorModel(tau_noise_std=0.01, seed=seed))
        errs.append((w.estimate.kg - robot.paper.m_reg) / w.estimate.std_kg)
    z = np.asarray(errs)
    assert np.all(np.abs(z) < 4.0)
    assert 0.4 < z.std() < 1.6


def test_static_bad_pose(robot: RobotModel) -> None:
    with pytest.raises(ValueError, match="below its axis"):
        static_weighing(robot, pose=(1.0, -1.0))
    with pytest.raises(ValueError, match="vertical"):
        static_weighing(robot, pose=(math.pi / 2, -math.pi), method="both")
    w = static_weighing(robot, pose=(0.5, -1.0), method="both")
    assert w.estimate.kg == pytest.approx(robot.paper.m_reg, abs=TOL_EXACT_KG)


def test_static_weighing_needs_the_papers_structure() -> None:
    """Its lever arm is the paper's a1: a robot of another structure is refused."""
    with pytest.raises(JointStructureError, match="4 actuated joints"):
        static_weighing(load_model("rassor_full.urdf", with_geometry=False))


def test_gradient_only(robot: RobotModel) -> None:
    gr = gradient_only(robot, paper_trajectory(), duration=RUN_S)
    assert gr.result.gains.k_icl == GRADIENT_ONLY_K_ICL
    # every estimator that works on θ̂ alone (no history stack: the gradient law has none)
    assert set(gr.estimates) == {"physical", *PAPER_ESTIMATORS}
    assert gr.estimate.name == DEFAULT_ESTIMATOR
    icl = simulate(robot, paper_trajectory(), duration=RUN_S)
    # without the ICL term θ̂ stays far from θ; with it, it converges
    err_grad = np.linalg.norm(gr.result.theta_hat[-1] - robot.paper.theta)
    err_icl = np.linalg.norm(icl.theta_hat[-1] - robot.paper.theta)
    assert err_grad > 100 * err_icl


@pytest.mark.parametrize("policy", ["cumulative", "paper"])
def test_rebuilt_stack_equals_controllers(robot: RobotModel, policy: str) -> None:
    sens = SensorModel(1e-4, 1e-3, 0.01, tau_bias=(0.05, 0.05), seed=2)
    res = simulate(
        robot, paper_trajectory(), Gains(policy=StackPolicy(name=policy)), duration=RUN_S,
        sensors=sens,
    )  # fmt: skip
    st = rebuild_stack(res, offsets=True, drift=True)
    assert st.extra == offset_columns(2) + drift_columns(2)
    assert st.extra == ("tau_offset1_Nm", "tau_offset2_Nm",
                        "tau_drift1_Nm_per_s", "tau_drift2_Nm_per_s")  # fmt: skip
    assert st.points == res.stack_points
    scale = np.abs(res.S).max()
    np.testing.assert_allclose(st.S[:9, :9], res.S, rtol=0, atol=TOL_STACK_REL * scale)
    np.testing.assert_allclose(st.b[:9], res.b, rtol=0, atol=TOL_STACK_REL * np.abs(res.b).max())


def test_offset_columns_remove_a_torque_bias(robot: RobotModel) -> None:
    """A pure 0.05 N·m bias: the plain estimators are hundreds of grams off, the
    offset-augmented constrained LS recovers the mass and the offset."""
    bias = (0.05, 0.05)
    res = simulate(robot, paper_trajectory(), duration=RUN_S, sensors=SensorModel(tau_bias=bias))
    st = rebuild_stack(res, offsets=True)
    model = PayloadModel(Regressor(robot))
    est = physical_masses(model, st)["regolith"]
    assert abs(est.kg - robot.paper.m_reg) < 1e-3  # 1 g
    assert est.details["tau_offset1_Nm"] == pytest.approx(bias[0], abs=1e-3)
    assert est.details["tau_offset2_Nm"] == pytest.approx(bias[1], abs=1e-3)
    plain = physical_masses(model, st, use_extra=False, name="physical_nooffset")["regolith"]
    assert plain.name == "physical_nooffset"
    assert abs(plain.kg - robot.paper.m_reg) > 0.05
