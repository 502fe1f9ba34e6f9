"""URDFs as robots ship them, through the robot commands: example-robot-data's UR5 and Panda
(ROS blocks ignored and listed with --verbose, a mimic finger refused unless held fixed),
package:// and relative meshes found (ROS_PACKAGE_PATH, AMENT_PREFIX_PATH, beside the file) or
the geometry skipped with a note, a non-unit axis normalized with a note, a continuous-drum
RASSOR through `theta`, `base-params` and `variant`, and absurd payload masses refused."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import urdf_factory as uf
from test_hostile_urdf import refused

from rassor_pin.cli import main
from rassor_pin.dynamics.parameterization import base_parameterization
from rassor_pin.exceptions import JointStructureError, NonPhysicalParameterError, UrdfError
from rassor_pin.model.files import example_robot_data_dir, example_robot_urdf, urdf_path
from rassor_pin.model.loading import EARTH_GRAVITY, load_model
from rassor_pin.model.robot import MAX_LINK_MASS_KG

UR5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
PANDA = example_robot_urdf("panda_description/urdf/panda.urdf")
PANDA_ARM = tuple(f"panda_joint{i}" for i in range(1, 8))
RTOL_DYNAMICS = 1e-12
"""Relative difference of two float64 evaluations of the same rigid-body dynamics."""


def run(capfd, argv: list[str]) -> tuple[str, str]:
    status = main(argv)
    out, err = capfd.readouterr()
    assert status == 0, f"{argv=} exited {status}; stderr {err!r}"
    assert "Traceback" not in err
    return out, err


# --- example-robot-data ---------------------------------------------------------------------


def test_ur5_base_params_lists_the_ignored_blocks_with_verbose(capfd):
    out, err = run(capfd, ["base-params", "--urdf", str(UR5), "--gravity", "9.81", "--json"])
    data = json.loads(out)
    assert data["joints"][0] == "shoulder_pan_joint" and len(data["joints"]) == 6
    assert err == ""  # quiet without --verbose
    argv = ["base-params", "--urdf", str(UR5), "--gravity", "9.81", "--verbose"]
    _, err = run(capfd, argv)
    lines = err.splitlines()
    assert "ignored (no dynamics): <transmission shoulder_pan_trans>" in lines
    assert "ignored (no dynamics): <gazebo>" in lines
    assert len([ln for ln in lines if "<transmission " in ln]) == 6


def test_ur5_theta_is_refused_pointing_to_base_params(capfd, tmp_path):
    err = refused(
        capfd,
        tmp_path,
        ["theta", "--urdf", str(UR5), "--gravity", "9.81"],
        "found 6 actuated joints",
        "rassor-pin base-params",
    )
    assert err.count("\n") == 1


def test_panda_mimic_finger_is_refused_with_the_way_out(capfd, tmp_path):
    err = refused(
        capfd,
        tmp_path,
        ["base-params", "--urdf", str(PANDA), "--gravity", "9.81"],
        "joint 'panda_finger_joint2' mimics joint 'panda_finger_joint1'",
        "--fix-joint panda_finger_joint2",
    )
    assert err.count("\n") == 1


def test_panda_loads_with_its_mimic_finger_fixed():
    """Held fixed at q = 0: 7 arm joints and one finger, a note saying so, the geometry found
    through example-robot-data's package folder, the dynamics Pinocchio's reading of the
    same file with that joint made fixed by hand."""
    r = load_model(PANDA, EARTH_GRAVITY, fixed_joints=["panda_finger_joint2"])
    assert r.joint_names == (*PANDA_ARM, "panda_finger_joint1")
    assert r.joint_types == ("revolute",) * 7 + ("prismatic",)
    assert r.notes == ("joint 'panda_finger_joint2' held fixed at q = 0 (as asked)",)
    assert r.fixed_joints == ("panda_finger_joint2",)
    assert r.visual_model is not None and r.visual_model.ngeoms > 0
    text = PANDA.read_text(encoding="utf-8")
    start = text.index('<joint name="panda_finger_joint2" type="prismatic">')
    end = text.index("</joint>", start)
    joint = text[start:end].replace('type="prismatic"', 'type="fixed"')
    joint = joint[: joint.index("<mimic")] + joint[joint.index("/>", joint.index("<mimic")) + 2 :]
    ref = pin.buildModelFromXML(text[:start] + joint + text[end:])
    assert ref.nv == r.nv == 8
    for j in range(1, ref.njoints):
        np.testing.assert_allclose(
            r.model.inertias[j].toDynamicParameters(),
            ref.inertias[j].toDynamicParameters(),
            rtol=RTOL_DYNAMICS,
            atol=1e-15,
        )


def test_panda_base_params_with_fix_joint(capfd):
    argv = ["base-params", "--urdf", str(PANDA), "--gravity", "9.81", "--json", "--verbose"]
    out, err = run(capfd, [*argv, "--fix-joint", "panda_finger_joint2"])
    data = json.loads(out)
    assert data["joints"] == [*PANDA_ARM, "panda_finger_joint1"]
    assert data["n_friction"] == 16 and data["n_base_rigid"] > 0
    assert "note: joint 'panda_finger_joint2' held fixed at q = 0 (as asked)" in err


def test_unknown_fixed_joint_is_refused():
    with pytest.raises(UrdfError, match=r"fixed joint 'nope': no such joint \(joints: \["):
        load_model(PANDA, EARTH_GRAVITY, fixed_joints=["nope"], with_geometry=False)


# --- meshes: package://, relative, missing --------------------------------------------------

BOX = '<geometry><box size="0.36 0.04 0.05"/></geometry>'
"""The arm's visual geometry in the shipped URDF, replaced by a mesh below."""


@pytest.fixture
def mesh_tree(tmp_path: Path) -> Path:
    """A UR5 mesh copied beside a robot file, into a ROS workspace and into an ament prefix."""
    mesh = example_robot_data_dir() / "example-robot-data/robots/ur_description/meshes"
    mesh = mesh / "ur5/visual/base.dae"
    for folder in ("robot/meshes", "ws/src/mypkg/meshes", "prefix/share/mypkg/meshes"):
        (tmp_path / folder).mkdir(parents=True)
        shutil.copy(mesh, tmp_path / folder / "m.dae")
    return tmp_path


def with_mesh(tree: Path, filename: str) -> Path:
    path = tree / "robot" / "r.urdf"
    text = urdf_path().read_text(encoding="utf-8")
    path.write_text(text.replace(BOX, f'<geometry><mesh filename="{filename}"/></geometry>'))
    return path


@pytest.mark.parametrize(
    ("filename", "variable", "folder"),
    [
        ("meshes/m.dae", None, None),
        ("package://mypkg/meshes/m.dae", "ROS_PACKAGE_PATH", "ws/src"),
        ("package://mypkg/meshes/m.dae", "AMENT_PREFIX_PATH", "prefix"),
    ],
)
def test_meshes_are_found(mesh_tree, monkeypatch, filename, variable, folder):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    if variable is not None:
        monkeypatch.setenv(variable, str(mesh_tree / folder))
    r = load_model(with_mesh(mesh_tree, filename))
    assert r.notes == ()
    assert r.visual_model is not None
    meshes = [g.meshPath for g in r.visual_model.geometryObjects if g.meshPath.endswith(".dae")]
    assert len(meshes) == 1 and Path(meshes[0]).is_file() and mesh_tree in Path(meshes[0]).parents


@pytest.mark.parametrize("filename", ["package://mypkg/meshes/m.dae", "meshes/nope.dae"])
def test_missing_mesh_skips_the_geometry_with_a_note(mesh_tree, monkeypatch, filename):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    r = load_model(with_mesh(mesh_tree, filename))
    assert r.visual_model is None and r.collision_model is None
    assert len(r.notes) == 1 and r.notes[0].startswith(f"geometry skipped: Mesh {filename}")
    assert "ROS_PACKAGE_PATH" in r.notes[0]
    np.testing.assert_array_equal(r.pi, load_model(with_geometry=False).pi)


# --- axes, continuous joints, masses ------------------------------------------------------------


def test_non_unit_axis_is_normalized_with_a_note(capfd, tmp_path):
    """A URDF axis is a direction (the specification normalizes it, as Pinocchio does): the
    same dynamics as the unit axis, and a note listed by --verbose."""
    text = urdf_path("excavator_3dof.urdf").read_text(encoding="utf-8")
    start, end = uf.joint_block(text, "stick_joint")
    block = text[start:end].replace('<axis xyz="0 -1 0"/>', '<axis xyz="0 -2 0"/>')
    path = tmp_path / "axis.urdf"
    path.write_text(text[:start] + block + text[end:], encoding="utf-8")
    r = load_model(path, EARTH_GRAVITY, with_geometry=False)
    unit = load_model(urdf_string=text, gravity=EARTH_GRAVITY, with_geometry=False)
    assert r.notes == ("joint 'stick_joint': <axis> of length 2 normalized to [0.0, -1.0, 0.0]",)
    q, dq, ddq = np.array([0.3, -0.7, 0.2]), np.array([0.5, -1.0, 2.0]), np.array([1.0, 0, -1])
    tau = [pin.rnea(x.model, x.model.createData(), x.config(q), dq, ddq) for x in (r, unit)]
    np.testing.assert_allclose(tau[0], tau[1], rtol=RTOL_DYNAMICS)
    _, err = run(capfd, ["base-params", "--urdf", str(path), "--gravity", "9.81", "--verbose"])
    assert "note: joint 'stick_joint': <axis> of length 2 normalized" in err


@pytest.fixture
def continuous_drum(tmp_path: Path) -> Path:
    path = tmp_path / "rassor_continuous.urdf"
    path.write_text(uf.continuous_drum(), encoding="utf-8")
    return path


def test_continuous_drum_through_theta_and_base_params(capfd, continuous_drum):
    """A drum that turns without end has the revolute drum's θ and base parameters."""
    shipped, _ = run(capfd, ["theta", "--json"])
    out, _ = run(capfd, ["theta", "--urdf", str(continuous_drum), "--json"])
    assert json.loads(out)["theta"] == json.loads(shipped)["theta"]
    out, _ = run(capfd, ["base-params", "--urdf", str(continuous_drum), "--json"])
    cont = load_model(continuous_drum, with_geometry=False)
    revolute = base_parameterization(load_model(with_geometry=False))
    assert [c["name"] for c in json.loads(out)["base_parameters"]] == list(revolute.names)
    np.testing.assert_allclose(base_parameterization(cont).K, revolute.K, rtol=0, atol=1e-12)


def test_continuous_drum_variant(capfd, continuous_drum, tmp_path):
    out_path = tmp_path / "v.urdf"
    argv = ["variant", "--from", str(continuous_drum), "--arm-length", "0.4", "--out"]
    out, _ = run(capfd, [*argv, str(out_path), "--json"])
    v = load_model(out_path, with_geometry=False)
    assert v.joint_types == ("revolute", "continuous")
    assert v.require_paper().constants.a1 == pytest.approx(0.4, rel=1e-12)
    assert json.loads(out)["theta"] == pytest.approx(v.require_paper().theta_dict(), rel=1e-12)


@pytest.mark.parametrize("m", [1e300, 2 * MAX_LINK_MASS_KG])
def test_absurd_payload_mass_is_refused(robot, m):
    with pytest.raises(NonPhysicalParameterError, match="payload mass of 'regolith'") as info:
        robot.with_payload_masses({"regolith": m})
    assert f"at most {MAX_LINK_MASS_KG:g}" in str(info.value)
    assert not math.isnan(robot.with_payload_masses({"regolith": MAX_LINK_MASS_KG}).pi.sum())


def test_mimic_joint_is_refused_at_load():
    text = urdf_path().read_text(encoding="utf-8")
    bad = text.replace('<axis xyz="0 -1 0"/>', '<axis xyz="0 -1 0"/><mimic joint="arm_joint"/>', 2)
    bad = bad.replace('<mimic joint="arm_joint"/>', "", 1)  # only the drum joint mimics
    with pytest.raises(JointStructureError, match="joint 'drum_joint' mimics joint 'arm_joint'"):
        load_model(urdf_string=bad, with_geometry=False)
    fixed = load_model(urdf_string=bad, with_geometry=False, fixed_joints=["drum_joint"])
    assert fixed.joint_names == ("arm_joint",)


def test_continuous_drum_simulates_as_the_revolute_drum():
    """The paper's θ, controller and plant on a continuous drum: the same run, bit for bit
    (Pinocchio's (cos, sin) of the drum angle gives the same dynamics as its angle)."""
    from rassor_pin.control.trajectory import paper_trajectory
    from rassor_pin.sim.simulation import simulate

    cont = load_model(urdf_string=uf.continuous_drum(), with_geometry=False)
    runs = [simulate(r, paper_trajectory(), duration=1.0) for r in (cont, load_model())]
    assert runs[0].param.kind == runs[1].param.kind == "paper"
    np.testing.assert_array_equal(runs[0].theta_hat, runs[1].theta_hat)
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
