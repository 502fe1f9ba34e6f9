"""``variant``: URDF variants with yourdfpy, validated by load_model; never overwriting."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import urdf_factory as uf

from rassor_pin.cli import build_parser, main
from rassor_pin.exceptions import (
    JointStructureError,
    MissingInertiaError,
    NonPhysicalParameterError,
    OutputExistsError,
)
from rassor_pin.model.files import urdf_path
from rassor_pin.model.loading import LUNAR_GRAVITY, load_model
from rassor_pin.model.variant import VariantSettings, build_variant, make_variant, write_variant
from rassor_pin.params import theta_from_physical

RTOL = 1e-10
"""θ of a variant vs the point-mass formulas (numbers are written with 12 digits)."""
SHIPPED = {"m1": 5.0, "m_ex": 5.0, "m_reg": 3.0, "a1": 0.3, "a2": 0.092}
FV, FS = (1.3, 1.1), (0.2, 0.4)
G = LUNAR_GRAVITY


def expected_theta(**over: float) -> np.ndarray:
    p = {**SHIPPED, **over}
    fv = over.get("fv", FV)
    fs = over.get("fs", FS)
    return theta_from_physical(p["m1"], p["m_ex"] + p["m_reg"], p["a1"], p["a2"], G, fv=fv, fs=fs)


def no_regolith_urdf() -> str:
    u = uf.shipped()
    u.robot.links = [lk for lk in u.robot.links if lk.name != "regolith"]
    u.robot.joints = [j for j in u.robot.joints if j.name != "regolith_joint"]
    return uf.to_string(u)


# --- what each setting does ---------------------------------------------------------------


def test_no_change_is_a_normalized_copy():
    v = build_variant()
    np.testing.assert_allclose(v.robot.paper.theta, expected_theta(), rtol=RTOL)
    assert any("normalized copy" in n for n in v.notes)
    assert v.robot.paper.regolith_link == "regolith"


@pytest.mark.parametrize(
    ("kwargs", "physical"),
    [
        ({"arm_length": 0.45}, {"a1": 0.45}),
        ({"arm_mass": 7.5}, {"m1": 7.5}),
        ({"drum_mass": 2.0}, {"m_ex": 2.0}),
        ({"regolith_mass": 1.25}, {"m_reg": 1.25}),
        ({"regolith_mass": 0.0}, {"m_reg": 0.0}),
        ({"com_offset": 0.05}, {"a2": 0.05}),
        (
            {
                "arm_length": 0.5,
                "arm_mass": 6,
                "drum_mass": 4,
                "regolith_mass": 1,
                "com_offset": 0.07,
            },
            {"a1": 0.5, "m1": 6, "m_ex": 4, "m_reg": 1, "a2": 0.07},
        ),
    ],
)
def test_settings_give_the_point_mass_theta(kwargs, physical):
    v = build_variant(**kwargs)
    np.testing.assert_allclose(
        v.robot.paper.theta, expected_theta(**physical), rtol=RTOL, atol=1e-15
    )
    c = v.robot.paper.constants
    p = {**SHIPPED, **physical}
    assert c.a1 == pytest.approx(p["a1"], rel=RTOL)
    assert c.m1 == pytest.approx(p["m1"], rel=RTOL)
    assert c.m_ex == pytest.approx(p["m_ex"], rel=RTOL)
    assert v.robot.paper.m_reg == pytest.approx(p["m_reg"], rel=RTOL, abs=1e-15)
    assert v.robot.paper.m2 == pytest.approx(p["m_ex"] + p["m_reg"], rel=RTOL)
    assert c.m1_lc1 == pytest.approx(p["m1"] * p["a1"], rel=RTOL)  # the arm's mass at its tip
    if p["m_reg"] > 0:
        assert v.a2 == pytest.approx(p["a2"], rel=RTOL)


def test_friction_and_damping():
    v = build_variant(damping=(0.5, 0.25), friction=(0.0, 0.125))
    np.testing.assert_allclose(v.robot.paper.theta[5:], [0.5, 0.25, 0.0, 0.125])
    np.testing.assert_allclose(v.robot.paper.theta[:5], expected_theta()[:5], rtol=RTOL)


def test_arm_length_scales_the_arm_visuals():
    v = build_variant(arm_length=0.6)  # twice the shipped 0.3 m
    root = ET.fromstring(v.text.encode())
    arm = next(lk for lk in root.iter("link") if lk.get("name") == "arm")
    box = arm.find("visual/geometry/box")
    origin = arm.find("visual/origin")
    assert [float(x) for x in box.get("size").split()] == pytest.approx([0.72, 0.04, 0.05])
    assert [float(x) for x in origin.get("xyz").split()] == pytest.approx([0.3, 0.2, 0.0])
    drum_joint = next(j for j in root.iter("joint") if j.get("name") == "drum_joint")
    assert drum_joint.find("origin").get("xyz").split()[0] == "0.6"


def test_header_comment_records_the_changes_and_theta():
    text = make_variant(regolith_mass=2.0)
    assert text.startswith("<?xml")
    assert "regolith_mass = 2.0" in text and "theta at g = 1.65" in text
    assert "m_reg = 2 kg" in text


def test_settings_dataclass_and_keywords_combine():
    s = VariantSettings(arm_length=0.4)
    v = build_variant(None, s, regolith_mass=1.0)
    assert v.settings == VariantSettings(arm_length=0.4, regolith_mass=1.0)
    assert v.robot.paper.constants.a1 == pytest.approx(0.4)


# --- other sources ------------------------------------------------------------------------


def test_real_inertias_and_a_motor():
    src = uf.inertia_variant()
    iv = uf.InertiaVariant()
    base = load_model(urdf_string=src, with_geometry=False)
    v = build_variant(source_text=src, arm_mass=7.0, drum_mass=2.0, regolith_mass=1.0)
    c = v.robot.paper.constants
    assert c.m1 == pytest.approx(7.0)  # arm link + motor
    assert c.m_ex == pytest.approx(2.0) and v.robot.paper.m_reg == pytest.approx(1.0)
    # the drum keeps its centre of mass, its inertia scales with its mass
    assert c.drum_first_moment == pytest.approx(2.0 * iv.c_drum, rel=1e-9)
    assert c.drum_inertia == pytest.approx(
        base.paper.constants.drum_inertia * 2.0 / iv.m_drum, rel=1e-9
    )
    with pytest.raises(NonPhysicalParameterError, match=r"less than the 1\.5 kg") as info:
        build_variant(source_text=src, arm_mass=1.0)
    assert info.value.name == "arm_mass"
    w = build_variant(source_text=src, arm_length=0.5, com_offset=0.06)
    assert w.robot.paper.constants.a1 == pytest.approx(0.5)
    assert w.a2 == pytest.approx(0.06, rel=1e-9)  # drum and regolith both at 0.06 m


def test_a_source_without_a_regolith_link_gets_one():
    src = no_regolith_urdf()
    assert load_model(urdf_string=src, with_geometry=False).paper.regolith_link is None
    v = build_variant(source_text=src, regolith_mass=1.5)
    assert v.robot.paper.regolith_link == "regolith" and v.robot.paper.m_reg == pytest.approx(1.5)
    assert v.a2 == pytest.approx(SHIPPED["a2"])  # at the drum's centre of mass
    assert any("added a point mass" in n for n in v.notes)
    np.testing.assert_allclose(v.robot.paper.theta, expected_theta(m_ex=5.0, m_reg=1.5), rtol=RTOL)


def test_double_pendulum_with_q_offset():
    off = (math.pi / 2, 0.0)
    v = build_variant(uf.DOUBLE_PENDULUM_URDF, gravity=9.81, q_offset=off, arm_length=0.3)
    assert v.robot.paper.constants.a1 == pytest.approx(0.3)
    base = load_model(uf.DOUBLE_PENDULUM_URDF, 9.81, q_offset=off, with_geometry=False)
    w = build_variant(uf.DOUBLE_PENDULUM_URDF, gravity=9.81, q_offset=off, com_offset=0.05)
    # G2 = g m2 a2 with the drum's centre of mass moved to a2 = 0.05 m
    assert w.robot.paper.theta[4] == pytest.approx(9.81 * base.paper.m2 * 0.05, rel=1e-9)


# --- bad values ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"arm_mass": -1.0}, "arm_mass"),
        ({"drum_mass": -0.1}, "drum_mass"),
        ({"regolith_mass": -3.0}, "regolith_mass"),
        ({"regolith_mass": math.nan}, "regolith_mass"),
        ({"arm_length": 0.0}, "arm_length"),
        ({"arm_length": -0.3}, "arm_length"),
        ({"com_offset": 0.0}, "com_offset"),
        ({"com_offset": math.inf}, "com_offset"),
        ({"damping": (1.0, -1.0)}, "damping"),
        ({"friction": (0.1,)}, "friction"),
    ],
)
def test_non_physical_settings(kwargs, name):
    with pytest.raises(NonPhysicalParameterError) as info:
        VariantSettings(**kwargs)
    assert info.value.name == name
    with pytest.raises(NonPhysicalParameterError):
        make_variant(**kwargs)


def test_com_offset_zero_explains_identifiability():
    with pytest.raises(NonPhysicalParameterError, match="cannot be identified"):
        VariantSettings(com_offset=0.0)


def test_zero_drum_and_regolith_mass_is_refused_by_the_model():
    """The shipped drum is a point mass: without it the drum joint moves nothing (M(q)
    singular), which load_model refuses for any robot."""
    with pytest.raises(MissingInertiaError, match="no mass") as info:
        build_variant(drum_mass=0.0, regolith_mass=0.0)
    assert "'drum_joint'" in str(info.value)


# --- files --------------------------------------------------------------------------------


def test_write_never_overwrites_without_force(tmp_path):
    out = tmp_path / "sub" / "v.urdf"
    write_variant(out, arm_length=0.4)
    first = out.read_bytes()
    with pytest.raises(OutputExistsError, match=r"already exists.*--force"):
        write_variant(out, arm_length=0.5)
    assert out.read_bytes() == first
    write_variant(out, arm_length=0.5, force=True)
    assert load_model(out, with_geometry=False).paper.constants.a1 == pytest.approx(0.5)
    assert not list(out.parent.glob(".*tmp*"))  # no temporary files left


def test_write_never_touches_the_source(tmp_path):
    src = tmp_path / "src.urdf"
    src.write_text(urdf_path().read_text())
    before = src.read_bytes()
    with pytest.raises(OutputExistsError, match="is the source"):
        write_variant(src, src, arm_length=0.4, force=True)
    with pytest.raises(OutputExistsError, match="is the source"):
        write_variant(urdf_path(), arm_length=0.4, force=True)
    write_variant(tmp_path / "out.urdf", src, arm_length=0.4)
    assert src.read_bytes() == before


# --- the command line ---------------------------------------------------------------------


def test_cli_json(tmp_path, capsys):
    out = tmp_path / "v.urdf"
    status = main(["variant", "--arm-length", "0.4", "--regolith-mass", "2", "--out", str(out),
                   "--json"])  # fmt: skip
    stdout, err = capsys.readouterr()
    assert status == 0 and err == ""
    obj = json.loads(stdout)
    np.testing.assert_allclose(
        list(obj["theta"].values()), expected_theta(a1=0.4, m_reg=2.0), rtol=RTOL
    )
    assert obj["out"] == str(out) and obj["m_reg_kg"] == pytest.approx(2.0)
    assert obj["a2_m"] == pytest.approx(SHIPPED["a2"])
    assert load_model(out, with_geometry=False).paper.m_reg == pytest.approx(2.0)


def test_cli_text_from_and_errors(tmp_path, capsys):
    a = tmp_path / "a.urdf"
    assert main(["variant", "--friction", "0.1", "0.2", "--out", str(a)]) == 0
    stdout, _ = capsys.readouterr()
    assert f"wrote {a}" in stdout and "fs2  = 0.2" in stdout
    status = main(["variant", "--from", str(a), "--drum-mass", "4", "--out", str(a)])
    _, err = capsys.readouterr()
    assert status == 2 and "never overwrites its source" in err and "Traceback" not in err
    status = main(["variant", "--arm-mass", "-2", "--out", str(tmp_path / "b.urdf")])
    _, err = capsys.readouterr()
    assert status == 2 and "arm_mass = -2.0 kg" in err and "Traceback" not in err
    assert not (tmp_path / "b.urdf").exists()
    status = main(["variant", "--from", str(tmp_path / "none.urdf"), "--out", str(a), "--force"])
    _, err = capsys.readouterr()
    assert status == 2 and "no such file" in err


def test_cli_help_states_units():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    variant = sub.choices["variant"]
    helps = {a.dest: a.help or "" for a in variant._actions}
    for dest, unit in (
        ("arm_length", "[m]"),
        ("arm_mass", "[kg]"),
        ("drum_mass", "[kg]"),
        ("regolith_mass", "[kg]"),
        ("com_offset", "[m]"),
        ("damping", "[N·m·s/rad]"),
        ("friction", "[N·m]"),
        ("gravity", "[m/s²]"),
        ("q_offset", "[rad]"),
    ):
        assert unit in helps[dest], dest


def test_a_source_of_another_structure_is_refused():
    """rassor_full.urdf loads (four joints), but a variant needs the paper's arm + drum."""
    with pytest.raises(JointStructureError, match="found 4 actuated joints"):
        build_variant(urdf_path("rassor_full.urdf"))


def test_the_variant_names_its_regolith_payload():
    v = build_variant(regolith_mass=1.0)
    assert v.robot.payload_links == ("regolith",)
    assert v.robot.payload_masses() == pytest.approx({"regolith": 1.0})
    assert load_model(urdf_string=v.text, with_geometry=False).payload_links == ("regolith",)
