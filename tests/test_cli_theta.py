"""``rassor-pin theta``: θ and the known constants on stdout, clean errors on stderr."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import urdf_factory as uf

from rassor_pin.cli import main
from rassor_pin.model.loading import load_model
from rassor_pin.params import THETA_NAMES

RTOL_JSON = 1e-9
"""θ through JSON (repr of float64) and back; exact in practice."""

TABLE_1 = uf.TABLE_1

SUBPROCESS_TIMEOUT_S = 60


def run_json(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 0, f"{argv=} {status=} {err=}"
    obj = json.loads(out)  # exactly one JSON document, nothing else on stdout
    assert isinstance(obj, dict), out
    return obj, err


def assert_table_1(theta: dict, scale_G: float = 1.0) -> None:
    assert list(theta) == list(THETA_NAMES)
    for name, value in TABLE_1.items():
        expected = value * scale_G if name in ("G1", "G2") else value
        assert theta[name] == pytest.approx(expected, rel=RTOL_JSON), f"θ[{name}]"


def test_theta_json_is_table_1(capsys):
    obj, err = run_json(capsys, ["theta", "--json"])
    assert err == ""
    assert_table_1(obj["theta"])
    assert obj["gravity_m_s2"] == 1.65
    assert obj["q_offset_rad"] == [0.0, 0.0]
    assert obj["joints"] == ["arm_joint", "drum_joint"]
    assert obj["m2_kg"] == pytest.approx(8.0) and obj["m_reg_kg"] == pytest.approx(3.0)
    c = obj["constants"]
    assert c["m1"] == pytest.approx(5.0) and c["a1"] == pytest.approx(0.3)
    assert c["m_ex"] == pytest.approx(5.0) and c["g"] == 1.65
    assert obj["urdf"].endswith("rassor.urdf")


def test_theta_json_mars_gravity(capsys):
    obj, _ = run_json(capsys, ["theta", "--json", "--gravity", "3.721"])
    assert_table_1(obj["theta"], scale_G=3.721 / 1.65)
    assert obj["constants"]["g"] == 3.721


def test_theta_text_output(capsys):
    assert main(["theta"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    for name in THETA_NAMES:
        assert f"  {name:4s} = " in out, out
    assert "m1 = 5 kg" in out and "a1 = 0.3 m" in out


def test_theta_json_double_pendulum_with_offset(capsys):
    obj, _ = run_json(
        capsys,
        [
            "theta",
            "--json",
            "--urdf",
            str(uf.DOUBLE_PENDULUM_URDF),
            "--gravity",
            "9.81",
            "--q-offset",
            repr(math.pi / 2),
            "0",
        ],
    )
    assert obj["joints"] == ["joint1", "joint2"]
    assert obj["q_offset_rad"] == [pytest.approx(math.pi / 2), 0.0]
    assert obj["theta"]["fv1"] == pytest.approx(0.05)


def test_theta_json_variant_file(capsys, write_urdf, inertia_robot):
    path = write_urdf(uf.inertia_variant(), "variant.urdf")
    obj, _ = run_json(capsys, ["theta", "--json", "--urdf", str(path)])
    assert obj["urdf"] == str(path)
    for name, value in zip(THETA_NAMES, inertia_robot.paper.theta, strict=True):
        assert obj["theta"][name] == pytest.approx(value, rel=RTOL_JSON), name


@pytest.mark.parametrize(
    "case, fragment",
    [
        ("truncated", "not well-formed XML"),
        ("missing", "no such file"),
        ("plus_y", "reverse both joint axes"),
    ],
)
def test_bad_urdf_exits_2(capsys, write_urdf, tmp_path, case, fragment):
    if case == "truncated":
        path = write_urdf(uf.truncated())
    elif case == "missing":
        path = tmp_path / "missing.urdf"
    else:
        u = uf.shipped()
        uf.set_joint(u, "arm_joint", axis=(0, 1, 0))
        uf.set_joint(u, "drum_joint", axis=(0, 1, 0))
        path = write_urdf(uf.to_string(u))
    status = main(["theta", "--json", "--urdf", str(path)])
    out, err = capsys.readouterr()
    assert status == 2, f"{case=} {status=} {err=}"
    assert out == ""
    assert err.startswith("rassor-pin theta: error: "), err
    assert fragment in err and str(path) in err, err
    assert "Traceback" not in err
    assert err.count("\n") == 1, err  # one line


def test_double_pendulum_without_offset_exits_2(capsys):
    status = main(["theta", "--urdf", str(uf.DOUBLE_PENDULUM_URDF), "--gravity", "9.81"])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    assert "q_offset" in err and "Traceback" not in err


def test_bad_gravity_exits_2(capsys):
    status = main(["theta", "--gravity", "-1"])
    _, err = capsys.readouterr()
    assert status == 2
    assert "gravity" in err and "positive" in err and "Traceback" not in err


CONSOLE_SCRIPT = Path(sys.executable).parent / "rassor-pin"


@pytest.mark.parametrize("how", ["module", "console_script"])
def test_installed_command_subprocess(how):
    """``python -m rassor_pin theta --json`` / ``rassor-pin theta --json``, fresh interpreter."""
    if how == "module":
        cmd = [sys.executable, "-m", "rassor_pin"]
    else:
        if not CONSOLE_SCRIPT.is_file():
            pytest.skip(f"no console script at {CONSOLE_SCRIPT}")
        cmd = [str(CONSOLE_SCRIPT)]
    proc = subprocess.run(
        [*cmd, "theta", "--json"],
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_TIMEOUT_S,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    obj = json.loads(proc.stdout)
    assert_table_1(obj["theta"])
    assert "Traceback" not in proc.stderr


def test_subprocess_bad_urdf(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(uf.truncated(), encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, "-m", "rassor_pin", "theta", "--urdf", str(path)],
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_TIMEOUT_S,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "not well-formed XML" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        ("rassor_full.urdf", "found 4 actuated joints"),
        ("excavator_3dof.urdf", "found 3 actuated joints"),
    ],
)
def test_other_structures_exit_2_pointing_to_base_params(capsys, name, fragment):
    """Robots that load but are not of the paper's structure: the reason, on one line, and
    where their parameters are."""
    status = main(["theta", "--json", "--urdf", name, "--gravity", "9.81"])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    assert err.startswith("rassor-pin theta: error: "), err
    assert fragment in err and "rassor-pin base-params" in err and name in err, err
    assert "Traceback" not in err and err.count("\n") == 1, err


def test_bare_shipped_name_and_payload_link(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    obj, _ = run_json(capsys, ["theta", "--json", "--urdf", "rassor_drum.urdf"])
    assert obj["urdf"] == str(uf.urdf_path("rassor_drum.urdf"))
    drum = load_model(uf.urdf_path("rassor_drum.urdf"), with_geometry=False).paper.theta
    for name, value in zip(THETA_NAMES, drum, strict=True):
        assert obj["theta"][name] == pytest.approx(value, rel=RTOL_JSON), name
    obj, _ = run_json(capsys, ["theta", "--json", "--payload-link", "regolith"])
    assert obj["m_reg_kg"] == pytest.approx(3.0)
    assert_table_1(obj["theta"])
    status = main(["theta", "--payload-link", "drum"])
    _, err = capsys.readouterr()
    assert status == 2 and "'drum' is the child of a moving joint" in err
