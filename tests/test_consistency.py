"""The consistency verdict of a log estimate on every shipped robot: data that cannot come from
the given robot (torque signs flipped, joints swapped, no torque, no motion, the wrong gravity)
are refused (the torque-scale check) or reported not identifiable with the reason, never as a
mass; a consistent noisy log is not
called a contradiction; no negative mass is listed as identifiable."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest
import robot_logs as rl

from rassor_pin.estimation.estimators import judged
from rassor_pin.estimation.log import estimate_log
from rassor_pin.estimation.log_report import CONSISTENCY_CHI2
from rassor_pin.estimation.physical import MassEstimate
from rassor_pin.exceptions import LogError
from rassor_pin.io.log_reading import read_log
from rassor_pin.sim.sensors import SensorModel

NOISY = SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01, seed=7)
WRONG_G = {"rassor": 9.81, "rassor_full": 9.81, "excavator_3dof": 1.65}
"""The gravity a log of each robot was not recorded under (Earth for the lunar arms)."""

robots = pytest.mark.parametrize("name", rl.NAMES)


@pytest.fixture(scope="module")
def tables() -> dict[str, tuple[list[str], np.ndarray]]:
    out = {}
    for name in rl.NAMES:
        rows = list(csv.reader(io.StringIO(rl.log_text(name, NOISY))))
        out[name] = (rows[0], np.array(rows[1:], dtype=float))
    return out


def _write(path: Path, head: list[str], data: np.ndarray) -> Path:
    with path.open("w", encoding="utf-8") as f:
        f.write(",".join(head) + "\n")
        for r in data:
            f.write(",".join(repr(float(x)) for x in r) + "\n")
    return path


def _columns(head: list[str], prefix: str) -> list[int]:
    return [i for i, h in enumerate(head) if h.startswith(prefix) and h[len(prefix)].isdigit()]


def _flip(head: list[str], d: np.ndarray) -> np.ndarray:
    d[:, _columns(head, "tau")] *= -1.0
    return d


def _swap(head: list[str], d: np.ndarray) -> np.ndarray:
    for prefix in ("q", "dq", "tau"):
        c = _columns(head, prefix)
        d[:, c] = d[:, c[::-1]]
    return d


def _zero(head: list[str], d: np.ndarray) -> np.ndarray:
    d[:, _columns(head, "tau")] = 0.0
    return d


def _still(head: list[str], d: np.ndarray) -> np.ndarray:
    d[:, _columns(head, "q")] = d[0, _columns(head, "q")]
    d[:, _columns(head, "dq")] = 0.0
    return d


def _estimate(name: str, path: Path, gravity: float | None = None):  # type: ignore[no-untyped-def]
    robot = rl.robot(name)
    if gravity is not None:
        robot = robot.with_gravity(gravity)
    return estimate_log(read_log(path, robot, progress=False), robot, run_icl=False)


@robots
def test_a_consistent_log_is_not_a_contradiction(tables, name: str, tmp_path: Path) -> None:
    e = _estimate(name, _write(tmp_path / "log.csv", *tables[name]))
    assert e.identifiable, e.advice
    assert e.consistency[0] < CONSISTENCY_CHI2 / 5, e.consistency
    assert all(m.identifiable and m.kg > 0 for m in e.payloads.values())


@robots
@pytest.mark.parametrize("change", [_flip, _swap, _zero, _still], ids=lambda f: f.__name__[1:])
def test_data_of_another_robot_are_not_a_mass(tables, name: str, change, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    head, data = tables[name]
    path = _write(tmp_path / "log.csv", head, change(head, data.copy()))
    try:
        e = _estimate(name, path)
    except LogError as exc:  # refused before the fit: torques not this robot's
        assert str(path) in str(exc) and "URDF" in str(exc)
        return
    assert not e.identifiable
    assert e.advice.startswith("not identifiable"), e.advice
    d = e.to_dict()
    for link, p in d["payloads"].items():
        assert p["mass_kg"] is None and p["mass_icl_kg"] is None and p["reason"], (link, p)


@robots
def test_the_wrong_gravity_is_not_a_mass(tables, name: str, tmp_path: Path) -> None:
    e = _estimate(name, _write(tmp_path / "log.csv", *tables[name]), WRONG_G[name])
    assert not e.identifiable
    assert "gravity" in e.advice or "m/s²" in e.advice, e.advice
    assert all(not m.identifiable for m in e.payloads.values())


def test_a_negative_mass_within_its_noise_is_at_the_bound() -> None:
    near = judged(MassEstimate("physical", -0.002, 0.003, True, link="x"), 10.0)
    assert near.identifiable and near.kg == 0.0 and near.details["unconstrained_kg"] == -0.002
    far = judged(MassEstimate("physical", -0.5, 0.003, True, link="x"), 10.0)
    assert not far.identifiable and "negative" in far.reason
    big = judged(MassEstimate("physical", 50.0, 0.1, True, link="x"), 10.0)
    assert not big.identifiable and "effort limits" in big.reason


def test_a_log_whose_payload_changes_is_not_one_mass(tables, tmp_path: Path) -> None:
    head, data = tables["rassor"]
    flag = ((data[:, 0] > 2.0) & (data[:, 0] < 3.0)).astype(float)[:, None]
    e = _estimate(
        "rassor", _write(tmp_path / "log.csv", [*head, "excavating"], np.hstack([data, flag]))
    )
    assert not e.identifiable and "--track" in e.advice, e.advice
    assert not e.payloads["regolith"].identifiable
