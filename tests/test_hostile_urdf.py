"""Hostile URDFs: each class is refused by `rassor-pin theta --urdf BAD` with exit status 2, a
message on stderr that names the problem (and no traceback), and no file touched; the
file-level checks hold at load_model for every robot (the paper's, robots of other
structures, example-robot-data's UR5), and `rassor-pin base-params` refuses them too.

The bad files are made by text surgery on the shipped URDF (yourdfpy cannot write a trailing
space or an entity), one class per test; docs/hostile-inputs.md lists the classes.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import urdf_factory as uf

from rassor_pin.cli import main
from rassor_pin.exceptions import (
    AxisError,
    JointStructureError,
    NonPhysicalParameterError,
    UrdfMismatchError,
    UrdfParseError,
)
from rassor_pin.model.files import example_robot_urdf, urdf_path
from rassor_pin.model.loading import MAX_GRAVITY, load_model
from rassor_pin.model.validation import MAX_LENGTH_M, MAX_LINK_MASS_KG

SHIPPED = uf.SHIPPED_URDF.read_text(encoding="utf-8")
POINT_INERTIA = '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
REGOLITH_MASS = '<mass value="3.0"/>'


def edited(old: str, new: str, count: int = 1, text: str = SHIPPED) -> str:
    """The shipped URDF with the first ``count`` occurrences of ``old`` replaced."""
    assert old in text, old
    return text.replace(old, new, count)


def snapshot(folder: Path) -> dict[str, tuple[int, int, bytes]]:
    """Every regular file below ``folder``: (size, mtime_ns, bytes)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and not p.is_symlink():
            st = p.stat()
            out[str(p)] = (st.st_size, st.st_mtime_ns, p.read_bytes())
    return out


def refused(capfd, folder: Path, argv: list[str], *fragments: str) -> str:
    """Run the CLI; assert exit 2, no traceback, every fragment in stderr, no file changed."""
    before = snapshot(folder)
    status = main(argv)
    out, err = capfd.readouterr()
    assert status == 2, f"{argv=} exited {status}; stdout {out!r}, stderr {err!r}"
    assert "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, f"{fragment!r} not in stderr: {err}"
    assert snapshot(folder) == before, "a file changed"
    return err


def theta_refuses(capfd, tmp_path: Path, text: str, *fragments: str) -> str:
    path = tmp_path / "bad.urdf"
    path.write_text(text, encoding="utf-8")
    return refused(capfd, tmp_path, ["theta", "--urdf", str(path)], str(path), *fragments)


# --- numbers Pinocchio reads otherwise than the validator ------------------------------------


def test_trailing_space_in_a_mass(capfd, tmp_path):
    """urdfdom drops the regolith's <inertial> ("3.0 " is not a float to it): 5 kg for 8."""
    err = theta_refuses(
        capfd,
        tmp_path,
        edited(REGOLITH_MASS, '<mass value="3.0 "/>'),
        "link 'regolith'",
        "mass",
        "3.0",
        "Pinocchio",
        "no spaces inside the quotes",
    )
    assert "is not a float" in err  # the parser's own words, quoted


def entity_text(value: str, text: str = SHIPPED) -> str:
    """The shipped URDF with the regolith's mass written as an XML entity &m; = value."""
    text = edited(
        '<?xml version="1.0"?>',
        f'<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY m "{value}">]>',
        text=text,
    )
    return edited(REGOLITH_MASS, '<mass value="&m;"/>', text=text)


def test_entity_as_a_mass_is_its_value(capfd, tmp_path):
    """The XML parser expands &m; to 3.0, and Pinocchio is given the expanded text (urdfdom,
    which does not expand entities, would drop the inertial): the model uses the 3.0 kg the
    file means, never another number."""
    path = tmp_path / "entity.urdf"
    path.write_text(entity_text("3.0"), encoding="utf-8")
    robot = load_model(path, with_geometry=False)
    assert robot.payload_masses() == {"regolith": 3.0}
    assert robot.require_paper().m2 == 8.0
    assert main(["theta", "--urdf", str(path), "--json"]) == 0
    out = capfd.readouterr().out
    assert '"m_reg_kg": 3' in out and '"p1": 1.23771' in out


def test_entity_holding_a_trailing_space(capfd, tmp_path):
    """&m; = "3.0 ": the expanded number has a trailing space that urdfdom drops."""
    theta_refuses(
        capfd, tmp_path, entity_text("3.0 "), "link 'regolith'", "mass", "no XML entities"
    )


def test_trailing_space_in_an_inertia_entry(capfd, tmp_path):
    """A real inertia whose iyy has a trailing space: urdfdom keeps the mass, zeroes the
    tensor; the comparison names the rotational inertia."""
    real = '<inertia ixx="0.02" ixy="0" ixz="0" iyy="{}" iyz="0" izz="0.02"/>'
    text = SHIPPED.replace(POINT_INERTIA, real.format("0.03"), 1)  # the arm's
    load_model(urdf_string=text, with_geometry=False)  # the same numbers written plainly load
    text = SHIPPED.replace(POINT_INERTIA, real.format("0.03 "), 1)
    theta_refuses(capfd, tmp_path, text, "link 'arm'", "rotational inertia", "Pinocchio")


def test_text_as_an_inertia_entry(capfd, tmp_path):
    theta_refuses(
        capfd,
        tmp_path,
        edited(POINT_INERTIA, POINT_INERTIA.replace('ixx="0"', 'ixx="abc"')),
        "link 'arm'",
        "ixx='abc'",
        "is not a finite number",
    )


@pytest.mark.parametrize(
    ("old", "new", "what"),
    [
        ('effort="80"', 'effort="80 "', "effort value (80 )"),
        ('damping="1.3"', 'damping="1.3 "', "damping value (1.3 )"),
    ],
)
def test_trailing_space_in_a_joint_number(capfd, tmp_path, old, new, what):
    theta_refuses(capfd, tmp_path, edited(old, new), what, "write every number plainly")


@pytest.mark.parametrize("value", ["nan", "inf", "1e999"])
def test_non_finite_mass(capfd, tmp_path, value):
    theta_refuses(
        capfd,
        tmp_path,
        edited('<mass value="5.0"/>', f'<mass value="{value}"/>'),
        "link 'arm'",
        "is not a finite number",
    )


# --- non-physical or absurd robots -----------------------------------------------------------


def test_inertia_breaking_the_triangle_inequality(capfd, tmp_path):
    text = edited(POINT_INERTIA, '<inertia ixx="1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>')
    theta_refuses(capfd, tmp_path, text, "link 'arm'", "triangle inequality", "fix ixx..izz")


def test_huge_mass(capfd, tmp_path):
    theta_refuses(
        capfd,
        tmp_path,
        edited(REGOLITH_MASS, '<mass value="1e300"/>'),
        "link 'regolith'",
        "1e+300 kg",
        f"at most {MAX_LINK_MASS_KG:g} kg",
    )


@pytest.mark.parametrize(
    ("old", "where"),
    [
        ('<origin xyz="0.3 0 0" rpy="0 0 0"/>', "link 'arm' <inertial>"),
        ('xyz="0 0 0.45"', "joint 'arm_joint'"),
    ],
)
def test_huge_origin(capfd, tmp_path, old, where):
    new = old.replace("0.3 0 0", "1e300 0 0").replace("0 0 0.45", "0 0 1e300")
    theta_refuses(capfd, tmp_path, edited(old, new), where, f"more than {MAX_LENGTH_M:g} m")


def test_zero_axis(capfd, tmp_path):
    theta_refuses(
        capfd,
        tmp_path,
        edited('<axis xyz="0 -1 0"/>', '<axis xyz="0 0 0"/>'),
        "joint 'arm_joint'",
        "zero length",
    )


# --- the file-level checks hold for every robot, at load_model ------------------------------

UR5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
ROBOTS = {
    # name: (file, a moving link, its joint, gravity)
    "rassor": (uf.SHIPPED_URDF, "arm", "arm_joint", 1.65),
    "rassor_full": (urdf_path("rassor_full.urdf"), "front_drum", "front_drum_joint", 1.65),
    "excavator_3dof": (urdf_path("excavator_3dof.urdf"), "stick", "stick_joint", 9.81),
    "ur5": (UR5, "forearm_link", "elbow_joint", 9.81),
}
MASS = re.compile(r'<mass value="([^"]*)"\s*/>')
INERTIA = re.compile(r"<inertia\s[^>]*/>")
AXIS = re.compile(r'<axis xyz="[^"]*"\s*/>')


def _in_link(text: str, link: str, pattern: re.Pattern, repl) -> str:
    start, end = uf.link_block(text, link)
    block, n = pattern.subn(repl, text[start:end], count=1)
    assert n == 1, (link, pattern.pattern)
    return text[:start] + block + text[end:]


def _in_joint(text: str, joint: str, pattern: re.Pattern, repl: str) -> str:
    start, end = uf.joint_block(text, joint)
    block, n = pattern.subn(repl, text[start:end], count=1)
    assert n == 1, (joint, pattern.pattern)
    return text[:start] + block + text[end:]


def _entity(text: str, link: str) -> str:
    text = re.sub(r"<robot\b", '<!DOCTYPE robot [<!ENTITY m "1.5 ">]>\n<robot', text, count=1)
    return _in_link(text, link, MASS, '<mass value="&m;"/>')


HOSTILE = {
    # name: (edit(text, link, joint), error, fragments of the message ({link}, {joint}))
    "truncated": (
        lambda t, lk, j: t[: int(0.6 * len(t))],
        UrdfParseError,
        ("not well-formed XML at line",),
    ),
    "trailing_space_mass": (
        lambda t, lk, j: _in_link(t, lk, MASS, r'<mass value="\1 "/>'),
        UrdfMismatchError,
        ("link '{link}'", "mass", "Pinocchio"),
    ),
    "entity_mass": (
        lambda t, lk, j: _entity(t, lk),
        UrdfMismatchError,
        ("link '{link}'", "mass", "no XML entities"),
    ),
    "negative_mass": (
        lambda t, lk, j: _in_link(t, lk, MASS, r'<mass value="-\1"/>'),
        NonPhysicalParameterError,
        ("link '{link}': mass -", "must be >= 0"),
    ),
    "huge_mass": (
        lambda t, lk, j: _in_link(t, lk, MASS, '<mass value="1e300"/>'),
        NonPhysicalParameterError,
        ("link '{link}'", "1e+300 kg"),
    ),
    "triangle": (
        lambda t, lk, j: _in_link(
            t, lk, INERTIA, '<inertia ixx="1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>'
        ),
        NonPhysicalParameterError,
        ("link '{link}'", "triangle inequality"),
    ),
    "nan_inertia": (
        lambda t, lk, j: _in_link(
            t, lk, INERTIA, '<inertia ixx="nan" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
        ),
        UrdfParseError,
        ("link '{link}'", "ixx='nan'", "is not a finite number"),
    ),
    "zero_axis": (
        lambda t, lk, j: _in_joint(t, j, AXIS, '<axis xyz="0 0 0"/>'),
        AxisError,
        ("joint '{joint}'", "zero length"),
    ),
    "negative_inertia": (
        lambda t, lk, j: _in_link(
            t, lk, INERTIA, '<inertia ixx="-1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
        ),
        NonPhysicalParameterError,
        ("link '{link}'", "eigenvalue -1 kg·m² < 0"),
    ),
    "mimic": (
        lambda t, lk, j: _in_joint(t, j, AXIS, r'\g<0><mimic joint="other" multiplier="2"/>'),
        JointStructureError,
        ("joint '{joint}' mimics joint 'other'", "not supported", "--fix-joint {joint}"),
    ),
}


@pytest.mark.parametrize("hostile", list(HOSTILE))
@pytest.mark.parametrize("name", list(ROBOTS))
def test_file_level_checks_hold_for_every_robot(name, hostile, tmp_path):
    """The same bad number (or a truncated file) is refused by load_model for the paper's
    robot, robots of other structures and a third-party URDF, naming the link or joint."""
    path, link, joint, g = ROBOTS[name]
    text = path.read_text(encoding="utf-8")
    load_model(urdf_string=text, gravity=g, with_geometry=False)  # the file as it is loads
    edit, error, fragments = HOSTILE[hostile]
    bad = tmp_path / "bad.urdf"
    bad.write_text(edit(text, link, joint), encoding="utf-8")
    with pytest.raises(error) as info:
        load_model(bad, g, with_geometry=False)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    for fragment in (str(bad), *fragments):
        fragment = fragment.format(link=link, joint=joint)
        assert fragment in message, f"{fragment!r} not in: {message}"


@pytest.mark.parametrize("hostile", list(HOSTILE))
@pytest.mark.parametrize("name", ["excavator_3dof", "ur5"])
def test_base_params_refuses_hostile_files(capfd, tmp_path, name, hostile):
    """`rassor-pin base-params` (any robot) refuses every class too: exit 2, one line on
    stderr naming the file and the link or joint, no traceback, no file changed."""
    path, link, joint, _ = ROBOTS[name]
    bad = tmp_path / "bad.urdf"
    bad.write_text(HOSTILE[hostile][0](path.read_text(encoding="utf-8"), link, joint))
    fragments = [f.format(link=link, joint=joint) for f in HOSTILE[hostile][2]]
    argv = ["base-params", "--urdf", str(bad), "--gravity", "9.81"]
    err = refused(capfd, tmp_path, argv, str(bad), *fragments)
    assert err.count("\n") == 1 and err.startswith("rassor-pin base-params: error: "), err


def test_theta_refuses_another_structure(capfd, tmp_path):
    """A robot that loads but is not of the paper's structure: `theta` says why, and where
    its parameters are."""
    path = tmp_path / "full.urdf"
    path.write_text(urdf_path("rassor_full.urdf").read_text(encoding="utf-8"))
    err = refused(
        capfd,
        tmp_path,
        ["theta", "--urdf", str(path)],
        "found 4 actuated joints",
        "rassor-pin base-params",
    )
    assert err.count("\n") == 1


@pytest.mark.parametrize("command", ["theta", "base-params", "variant"])
@pytest.mark.parametrize("g", ["1e300", "nan", "inf", "-1.65", "0", "1e-9"])
def test_absurd_gravity(capfd, tmp_path, g, command):
    """Every robot command refuses it in one line (no NaN printed with exit 0)."""
    argv = [command, "--gravity", g]
    argv += (
        ["--out", str(tmp_path / "v.urdf"), "--arm-length", "0.4"] if command == "variant" else []
    )
    err = refused(capfd, tmp_path, argv, "gravity")
    assert "must be a positive number" in err or f"{MAX_GRAVITY:g}] m/s²" in err, err
    assert err.count("\n") == 1, err
    assert not (tmp_path / "v.urdf").exists()


# --- files that are not URDF text ------------------------------------------------------------


def test_folder_given_as_urdf(capfd, tmp_path):
    folder = tmp_path / "robot.urdf"
    folder.mkdir()
    err = refused(capfd, tmp_path, ["theta", "--urdf", str(folder)], "is a folder")
    assert "no such file" not in err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_fifo_given_as_urdf(capfd, tmp_path):
    fifo = tmp_path / "robot.urdf"
    os.mkfifo(fifo)
    err = refused(capfd, tmp_path, ["theta", "--urdf", str(fifo)], "is a FIFO")
    assert "no such file" not in err


@pytest.mark.skipif(not Path("/dev/null").exists(), reason="no /dev/null")
def test_device_given_as_urdf(capfd, tmp_path):
    err = refused(capfd, tmp_path, ["theta", "--urdf", "/dev/null"], "is a device")
    assert "no such file" not in err


def test_binary_file(capfd, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_bytes(b"\x7fELF\x02\x01\x01\x00\x00\x00" + bytes(range(256)))
    refused(capfd, tmp_path, ["theta", "--urdf", str(path)], "binary file")


def test_not_utf8(capfd, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_bytes(SHIPPED.replace("RASSOR 40 %", "RASSOR 40 \xb0").encode("latin-1"))
    refused(capfd, tmp_path, ["theta", "--urdf", str(path)], "UTF-8")


def test_byte_order_mark_is_skipped(capfd, tmp_path):
    path = tmp_path / "bom.urdf"
    path.write_bytes(b"\xef\xbb\xbf" + SHIPPED.encode("utf-8"))
    assert main(["theta", "--urdf", str(path), "--json"]) == 0
    assert '"p1": 1.23771' in capfd.readouterr().out


def test_console_script_exit_status_and_stderr(tmp_path):
    """The installed command itself: exit 2, the message, no traceback."""
    path = tmp_path / "bad.urdf"
    path.write_text(edited(REGOLITH_MASS, '<mass value="3.0 "/>'), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.run(
        [sys.executable, "-m", "rassor_pin", "theta", "--urdf", str(path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 2, proc
    assert "link 'regolith'" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
