"""A 6-joint manipulator of example-robot-data (UR5) with a payload at its flange, through the
general route: base parameters, excite → simulate, the payload within 1 % by 10 s."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from rassor_pin.cli import general as cli
from rassor_pin.dynamics.base_params import load_urdf
from rassor_pin.exceptions import UrdfError
from rassor_pin.model.example_arm import arm_with_payload

FINAL_TOL = 1e-5
"""Relative error of the final noise-free estimate (measured 8e-7)."""


def test_ur5_payload_within_1pct_by_10s(tmp_path: Path) -> None:
    urdf = arm_with_payload("ur5", mass=2.0, out_dir=tmp_path)
    robot = load_urdf(urdf, 9.81)
    assert robot.nv == 6 and "payload" in robot.link_inertials
    out = tmp_path / "s.toml"
    cli.excite_result(urdf, ["payload"], out, gravity=9.81, fast=True)
    p = cli.simulate_result(out)["payloads"]["payload"]
    assert p["time_to_1pct_s"] is not None and p["time_to_1pct_s"] < 10.0, f"{p=}"
    assert abs(p["mass_hat_kg"] - 2.0) < FINAL_TOL * 2.0, f"{p=}"


def test_continuous_joints_become_revolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A copy of the UR5 with continuous joints (as other UR URDFs have) loads once converted."""
    import rassor_pin.model.example_arm as ea

    src = ea.example_robot_urdf(ea.ARMS["ur5"][0])
    root = ET.parse(src).getroot()
    for j in root.iter("joint"):
        if j.get("name") in ("shoulder_pan_joint", "wrist_3_joint"):
            j.set("type", "continuous")
            lim = j.find("limit")
            if lim is not None:
                j.remove(lim)
    cont = tmp_path / "cont.urdf"
    ET.ElementTree(root).write(cont, encoding="unicode")
    monkeypatch.setattr(ea, "example_robot_urdf", lambda rel: cont)
    robot = load_urdf(ea.arm_with_payload("ur5", out_dir=tmp_path), 9.81)
    lo, hi = robot.position_limits
    assert lo[0] == pytest.approx(-3.14159265359) and hi[5] == pytest.approx(3.14159265359)
    assert robot.velocity_limit[0] == ea.DEFAULT_VELOCITY
    with pytest.raises(UrdfError, match="unknown arm"):
        arm_with_payload("nope")
