"""One route for every robot, in closed loop: the ICL controller, the plant and the payload
masses on the paper's 2-joint RASSOR, rassor_full (both drums), the 3-joint excavator under
Earth's gravity and a 6-joint UR5 with a payload at its flange."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from rassor_pin.control.controller import ICLController
from rassor_pin.control.gains import Gains
from rassor_pin.control.gains_scaling import default_gains
from rassor_pin.control.trajectory import CosineTrajectory, JointCosines, paper_trajectory
from rassor_pin.dynamics.parameterization import base_parameterization
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.exceptions import NonPhysicalParameterError, UrdfError
from rassor_pin.model.example_arm import arm_with_payload
from rassor_pin.model.loading import load_model
from rassor_pin.model.robot import RobotModel
from rassor_pin.params import PAPER_Q0
from rassor_pin.sim.excavation import PayloadSchedule
from rassor_pin.sim.simulation import SimulationResult, simulate
from rassor_pin.sim.summary import summarize

FINAL_TOL = 1e-5
"""Relative error of the final stack fit, noise-free (measured ≤ 6.7e-6 on these robots: the
paper's arm in base parameters; ≤ 3e-6 the others)."""
COVER_SIGMAS = 3.0
"""... or the fit's own σ covers the error this many times (the shorter runs' least-variance
windows: measured 1.65e-5 relative at 1.2σ on rassor_full's 6 s run)."""
RUN_S = 10.0
"""Each payload within 1 % by then, from rest."""
EARTH = 9.81


def exciting_trajectory(
    robot: RobotModel, freqs: tuple[float, float] = (0.7, 1.9)
) -> CosineTrajectory:
    """A hand-made exciting trajectory inside the limits: mid-range offsets, two cosines per
    joint at joint-specific frequencies, amplitudes within 40 % of the half range and 60 %
    of the velocity limit (at rest at t = 0: every phase is 0)."""
    lo, hi = robot.position_limits
    lo, hi = np.maximum(lo, -3.0), np.minimum(hi, 3.0)
    joints = []
    for i in range(robot.nv):
        w = (freqs[0] + 0.31 * i, freqs[1] + 0.43 * i)
        a = min(0.4 * 0.5 * (hi[i] - lo[i]), 0.6 * robot.velocity_limit[i] / sum(w), 0.6)
        joints.append(
            JointCosines(0.5 * (lo[i] + hi[i]), ((0.6 * a, w[0], 0.0), (0.4 * a, w[1], 0.0)))
        )
    return CosineTrajectory(*joints)


def ur5_with_payload_text(mass: float = 2.0) -> str:
    """example-robot-data's UR5 with a fixed link ``payload`` on its flange ``tool0`` (its
    centre of mass off the flange axis) and friction on every joint."""
    from rassor_pin.model.files import example_robot_urdf

    root = ET.parse(example_robot_urdf("ur_description/urdf/ur5_robot.urdf")).getroot()
    for j in root.iter("joint"):
        if j.get("type") in ("revolute", "continuous"):
            ET.SubElement(j, "dynamics", damping="0.5", friction="0.3")
    link = ET.SubElement(root, "link", name="payload")
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0.02 0 0.05", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=str(mass))
    i = 0.4 * mass * 0.05**2
    ET.SubElement(inertial, "inertia", ixx=str(i), iyy=str(i), izz=str(i), ixy="0", ixz="0",
                  iyz="0")  # fmt: skip
    joint = ET.SubElement(root, "joint", name="payload_joint", type="fixed")
    ET.SubElement(joint, "parent", link="tool0")
    ET.SubElement(joint, "child", link="payload")
    return ET.tostring(root, encoding="unicode")


ROBOTS = {
    "rassor": (None, 1.65),
    "rassor_full": ("rassor_full.urdf", 1.65),
    "excavator_3dof": ("excavator_3dof.urdf", EARTH),
    "ur5_payload": ("ur5", EARTH),
}
"""Name → (URDF, gravity [m/s²])."""


@pytest.fixture(scope="module")
def robots(tmp_path_factory) -> dict[str, RobotModel]:  # type: ignore[no-untyped-def]
    out = {}
    for name, (urdf, g) in ROBOTS.items():
        if urdf == "ur5":
            out[name] = load_model(
                urdf_string=ur5_with_payload_text(), gravity=g, with_geometry=False
            )
        else:
            out[name] = load_model(urdf, g, with_geometry=False)
    return out


def _trajectory(robot: RobotModel) -> CosineTrajectory:
    """The paper's §V trajectory on its robot, else :func:`exciting_trajectory`."""
    return paper_trajectory() if robot.paper is not None else exciting_trajectory(robot)


def _check_payloads(
    res: SimulationResult, masses: dict[str, float] | None = None, within_s: float = RUN_S
) -> None:
    s = summarize(res)
    assert set(s.payloads) == set(res.robot.payload_links)
    for link, out in s.payloads.items():
        m = out["mass_true_kg"]
        if masses is not None:
            assert m == masses[link], f"{link=} {out=}"
        assert out["identifiable"], f"{link=} {out=}"
        t1 = out["time_to_1pct_s"]
        assert t1 is not None and t1 < within_s, f"{link=} {out=}"
        err = abs(out["mass_hat_kg"] - m)
        assert err < FINAL_TOL * m or err < COVER_SIGMAS * out["mass_std_kg"], f"{link=} {out=}"
    assert res.excitation_time is not None


SLOW_ROBOTS = {"ur5_payload"}
"""Six joints: minutes per closed-loop run here, so in the slow system tests (`-m slow`)."""


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_ROBOTS else n for n in ROBOTS]
)
def test_every_payload_within_1pct_by_10s(robots, name: str) -> None:
    """From rest (§V's q(0) on the paper's robot, q_d(0) on the others), the robot's default
    parameterization and gains, noise-free: every payload within 1 % by 10 s."""
    robot = robots[name]
    assert robot.payload_links, robot.payload_links
    res = simulate(robot, _trajectory(robot), duration=RUN_S)
    np.testing.assert_array_equal(res.dq[0], np.zeros(robot.nv))
    if robot.paper is not None:
        np.testing.assert_array_equal(res.q[0], PAPER_Q0)
        assert res.param.kind == "paper"
    else:
        np.testing.assert_array_equal(res.q[0], res.qd[0])
        assert res.param.kind == "base"
    _check_payloads(res)


@pytest.mark.parametrize(
    ("name", "masses", "duration"),
    [
        ("rassor_full", {"front_regolith": 1.2, "rear_regolith": 4.5}, 6.0),
        ("excavator_3dof", {"payload": 150.0}, RUN_S),
        pytest.param("ur5_payload", {"payload": 0.7}, 6.0, marks=pytest.mark.slow),
    ],
)
def test_payload_masses_other_than_the_urdf(
    robots, name: str, masses: dict[str, float], duration: float
) -> None:
    robot = robots[name].with_payload_masses(masses)
    assert robot.payload_masses() == masses
    res = simulate(robot, _trajectory(robot), duration=duration)
    _check_payloads(res, masses, duration)


@pytest.mark.parametrize("kind", ["base", "split"])
def test_same_mass_as_the_papers_theta(robots, kind: str) -> None:
    """The paper's robot, its §V trajectory and initial state, 10 s: the mass from base
    parameters (the route of every other robot) and from the paper's θ agree within twice
    their combined σ, or within the noise-free fit's own tolerance (FINAL_TOL each: the
    controllers' gains differ, so their data and discretization errors differ too, and on
    noise-free data σ does not cover the discretization error; measured 6.7e-6 relative)."""
    robot = robots["rassor"]
    paper = summarize(simulate(robot, paper_trajectory(), duration=RUN_S)).payloads["regolith"]
    param = base_parameterization(robot, split=kind == "split")
    assert param.kind == kind
    res = simulate(robot, paper_trajectory(), parameterization=param, duration=RUN_S)
    assert res.param is param and res.gains != Gains()  # the scaled gains, not Table 1
    out = summarize(res).payloads["regolith"]
    tol = max(2.0 * math.hypot(paper["mass_std_kg"], out["mass_std_kg"]), 2 * FINAL_TOL * 3.0)
    assert abs(out["mass_hat_kg"] - paper["mass_hat_kg"]) < tol, f"{out=} {paper=} {tol=}"
    assert abs(paper["mass_hat_kg"] - 3.0) < FINAL_TOL * 3.0, paper
    assert abs(out["mass_hat_kg"] - 3.0) < FINAL_TOL * 3.0, out
    assert out["time_to_1pct_s"] is not None and out["time_to_1pct_s"] < RUN_S


def test_default_gains_scale_with_the_robot(robots) -> None:
    """k on RASSOR's arm joint is the paper's 50 (the calibration); the 1-tonne excavator's
    boom gets the effort-limited 9000 / 0.5; the drum's k is capped by its smallest effective
    inertia (0.018 kg·m²) at 1 kHz. In the paper's θ the defaults are Table 1."""
    robot = robots["rassor"]
    assert default_gains(Regressor(robot)) == Gains()
    base = Regressor(robot, base_parameterization(robot))
    k = default_gains(base).k_vector(2)
    assert k[0] == pytest.approx(50.0, rel=1e-5)
    assert k[1] == pytest.approx(0.5 * 0.018153 / 1e-3, rel=1e-3)
    exc = default_gains(Regressor(robots["excavator_3dof"]))
    assert exc.k_vector(3)[0] == pytest.approx(9000 / 0.5)
    slow = default_gains(base, rate=250.0)
    assert slow.k_vector(2)[1] == pytest.approx(k[1] / 4, rel=1e-6)


def test_controller_step_reuses_its_arrays(robots) -> None:
    robot = robots["excavator_3dof"]
    ctl = ICLController(robot, exciting_trajectory(robot))
    q, dq = np.zeros(3), np.zeros(3)
    first = ctl.step(0.0, q, dq)
    second = ctl.step(0.001, q, dq)
    assert first is second and ctl.theta_hat is ctl.estimator.theta_hat


def test_bad_input(robots) -> None:
    robot = robots["rassor"]
    three = CosineTrajectory(*[JointCosines(0.0)] * 3)
    with pytest.raises(ValueError, match="3 joints"):
        ICLController(robot, three, Gains())
    with pytest.raises(ValueError, match="k has 3 entries"):
        Gains(k=(1.0, 2.0, 3.0)).k_vector(2)
    with pytest.raises(ValueError, match="must be > 0"):
        Gains(k_icl=0.0)
    with pytest.raises(UrdfError, match="no link named"):
        load_model(payload_links=["nope"], with_geometry=False)
    with pytest.raises(UrdfError, match="not a payload link"):
        robot.with_payload_masses({"nope": 1.0})
    with pytest.raises(NonPhysicalParameterError, match="must be >= 0"):
        robot.with_payload_masses({"regolith": -1.0})
    with pytest.raises(UrdfError, match="nope"):
        simulate(robot, paper_trajectory(), payloads={"nope": PayloadSchedule(((0.0, 1.0),))},
                 duration=0.5)  # fmt: skip


def test_ur5_arm_with_payload(tmp_path: Path) -> None:
    """example_arm's UR5 + payload: 6 joints, the payload link found by its name."""
    urdf = arm_with_payload("ur5", mass=2.0, out_dir=tmp_path)
    robot = load_model(urdf, EARTH, with_geometry=False)
    assert robot.nv == 6 and robot.payload_links == ("payload",)
    assert robot.payload_masses() == {"payload": 2.0}
    assert Regressor(robot).plan == "direct"
    with pytest.raises(UrdfError, match="unknown arm"):
        arm_with_payload("nope")


def _ur5_with_continuous_joints(tmp_path: Path) -> Path:
    """A copy of the UR5 whose shoulder pan and last wrist joints are continuous without a
    ``<limit>`` (as other UR URDFs have them; URDF needs no limit on a continuous joint)."""
    from rassor_pin.model.example_arm import ARMS
    from rassor_pin.model.files import example_robot_urdf

    root = ET.parse(example_robot_urdf(ARMS["ur5"][0])).getroot()
    for j in root.iter("joint"):
        if j.get("name") in ("shoulder_pan_joint", "wrist_3_joint"):
            j.set("type", "continuous")
            lim = j.find("limit")
            if lim is not None:
                j.remove(lim)
    cont = tmp_path / "cont.urdf"
    ET.ElementTree(root).write(cont, encoding="unicode")
    return cont


def test_continuous_joints_become_revolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """arm_with_payload makes continuous joints revolute within ±π."""
    import rassor_pin.model.example_arm as ea

    cont = _ur5_with_continuous_joints(tmp_path)
    monkeypatch.setattr(ea, "example_robot_urdf", lambda rel: cont)
    robot = load_model(ea.arm_with_payload("ur5", out_dir=tmp_path), EARTH, with_geometry=False)
    lo, hi = robot.position_limits
    assert lo[0] == pytest.approx(-3.14159265359) and hi[5] == pytest.approx(3.14159265359)
    assert robot.velocity_limit[0] == ea.DEFAULT_VELOCITY
    assert robot.joint_types == ("revolute",) * 6


def test_continuous_joints_load_as_they_are(tmp_path: Path) -> None:
    """The same file loaded as it is: the two joints stay continuous (unbounded, two
    configuration entries each, no effort or velocity limit)."""
    raw = load_model(_ur5_with_continuous_joints(tmp_path), EARTH, with_geometry=False)
    assert raw.joint_types[0] == raw.joint_types[5] == "continuous" and raw.model.nq == 8
    lo, hi = raw.position_limits
    assert lo[0] == -np.inf and hi[5] == np.inf
