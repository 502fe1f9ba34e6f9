"""The general route in closed loop: ICL controller, ABA plant and payload masses on
rassor_full (both drums), excavator_3dof (Earth gravity) and the paper's 2-joint RASSOR."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rassor_pin.control.gains_scaling import GeneralGains, default_gains
from rassor_pin.control.general_controller import GeneralICLController
from rassor_pin.control.general_trajectory import MultiCosineTrajectory
from rassor_pin.control.trajectory import JointCosines, paper_trajectory
from rassor_pin.dynamics.base_params import base_parameters, load_urdf
from rassor_pin.exceptions import NonPhysicalParameterError, UrdfError
from rassor_pin.model.loading import urdf_path
from rassor_pin.sim.general import plant_with_payloads, simulate_general

FINAL_TOL = 1e-5
"""Relative error of the final stack fit, noise-free (measured ≤ 3e-6 on these robots; every
payload within 1 % from 0.6–1.2 s)."""


def _trajectory(robot, freqs=(0.7, 1.9)):  # type: ignore[no-untyped-def]
    """A hand-made exciting trajectory inside the limits: mid-range offsets, two cosines per
    joint at joint-specific frequencies, amplitudes within 40 % of the half range and 60 %
    of the velocity limit."""
    lo, hi = robot.position_limits
    lo, hi = np.maximum(lo, -3.0), np.minimum(hi, 3.0)
    joints = []
    for i in range(robot.nv):
        w = (freqs[0] + 0.31 * i, freqs[1] + 0.43 * i)
        a = min(0.4 * 0.5 * (hi[i] - lo[i]), 0.6 * robot.velocity_limit[i] / sum(w), 0.6)
        joints.append(
            JointCosines(0.5 * (lo[i] + hi[i]), ((0.6 * a, w[0], 0.0), (0.4 * a, w[1], 0.0)))
        )
    return MultiCosineTrajectory(joints)


@pytest.mark.parametrize(
    ("name", "gravity", "links"),
    [
        ("rassor_full.urdf", 1.65, ["front_regolith", "rear_regolith"]),
        ("excavator_3dof.urdf", 9.80665, ["payload"]),
    ],
)
def test_every_payload_within_1pct_by_10s(name: str, gravity: float, links: list[str]) -> None:
    robot = load_urdf(urdf_path(name), gravity)
    res = simulate_general(robot, _trajectory(robot), links, duration=10.0)
    for link, out in res.payloads().items():
        t1 = out["time_to_1pct_s"]
        assert t1 is not None and t1 < 10.0, f"{link=} {out=}"
        rel = abs(out["mass_hat_kg"] - out["mass_true_kg"]) / out["mass_true_kg"]
        assert rel < FINAL_TOL, f"{link=} {rel=}"
        assert out["identifiable"]
    assert res.excitation_time is not None


def test_payload_masses_other_than_the_urdf() -> None:
    robot = load_urdf(urdf_path("rassor_full.urdf"), 1.65)
    masses = {"front_regolith": 1.2, "rear_regolith": 4.5}
    res = simulate_general(
        robot, _trajectory(robot), list(masses), payload_masses=masses, duration=6.0
    )
    for link, m in masses.items():
        out = res.payloads()[link]
        assert out["mass_true_kg"] == m
        assert abs(out["mass_hat_kg"] - m) < FINAL_TOL * m, f"{link=} {out=}"


def test_same_mass_as_the_paper_route() -> None:
    """The paper's 2-joint RASSOR, its §V trajectory and initial state, 10 s: the general
    route's mass and the paper route's agree within twice their combined σ (both fits'
    own uncertainty; measured difference 3.5e-7 kg, σ 6e-7 and 1.5e-6 kg)."""
    from rassor_pin.model.loading import load_model
    from rassor_pin.sim.simulation import simulate
    from rassor_pin.sim.summary import summarize

    q0 = np.array([math.sqrt(2) * math.pi / 2, -(1 + math.sqrt(2)) * math.pi / 2])
    paper_robot = load_model(None, 1.65, with_geometry=False)
    paper = summarize(simulate(paper_robot, paper_trajectory(), duration=10.0))
    ref = paper.estimators["physical"]
    robot = load_urdf(None, 1.65)
    traj = MultiCosineTrajectory.from_two_joint(paper_trajectory())
    res = simulate_general(robot, traj, ["regolith"], q0=q0, duration=10.0)
    out = res.payloads()["regolith"]
    tol = 2.0 * math.hypot(ref["std_kg"], out["mass_std_kg"])
    assert abs(out["mass_hat_kg"] - ref["kg"]) < tol, f"{out=} {ref=} {tol=}"
    assert out["time_to_1pct_s"] is not None and out["time_to_1pct_s"] < 10.0


def test_default_gains_scale_with_the_robot() -> None:
    """k on RASSOR's arm joint is the paper's 50 (the calibration); the 1-tonne excavator's
    boom gets the effort-limited 9000 / 0.5; the drum's k is capped by its smallest effective
    inertia (0.018 kg·m²) at 1 kHz."""
    rassor = default_gains(base_parameters(load_urdf(None, 1.65)))
    k = rassor.k_vector(2)
    assert k[0] == pytest.approx(50.0, rel=1e-5)
    assert k[1] == pytest.approx(0.5 * 0.018153 / 1e-3, rel=1e-3)
    exc = default_gains(base_parameters(load_urdf(urdf_path("excavator_3dof.urdf"), 9.81)))
    assert exc.k_vector(3)[0] == pytest.approx(9000 / 0.5)
    slow = default_gains(base_parameters(load_urdf(None, 1.65)), rate=250.0)
    assert slow.k_vector(2)[1] == pytest.approx(k[1] / 4, rel=1e-6)


def test_controller_step_reuses_its_arrays() -> None:
    robot = load_urdf(urdf_path("excavator_3dof.urdf"), 9.81)
    base = base_parameters(robot)
    ctl = GeneralICLController(base, _trajectory(robot), default_gains(base))
    q, dq = np.zeros(3), np.zeros(3)
    first = ctl.step(0.0, q, dq)
    second = ctl.step(0.001, q, dq)
    assert first is second and ctl.theta_hat is ctl.estimator.theta_hat


def test_bad_input() -> None:
    robot = load_urdf(None, 1.65)
    base = base_parameters(robot)
    three = MultiCosineTrajectory([JointCosines(0.0)] * 3)
    with pytest.raises(ValueError, match="3 joints"):
        GeneralICLController(base, three, GeneralGains())
    with pytest.raises(ValueError, match="k has 3 entries"):
        GeneralGains(k=(1.0, 2.0, 3.0)).k_vector(2)
    with pytest.raises(ValueError, match="must be > 0"):
        GeneralGains(k_icl=0.0)
    with pytest.raises(UrdfError, match="no link named"):
        plant_with_payloads(robot, {"nope": 1.0})
    with pytest.raises(NonPhysicalParameterError, match="must be >= 0"):
        plant_with_payloads(robot, {"regolith": -1.0})
    with pytest.raises(UrdfError, match="no link named"):
        simulate_general(robot, _trajectory(robot), ["nope"], duration=0.5)
