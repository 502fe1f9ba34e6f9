"""The Monte Carlo sweep: grid parsing, one run, the parallel sweep, the CLI, Dask."""

from __future__ import annotations

import csv
import json
import math
import pickle
from pathlib import Path

import pytest

from rassor_pin.cli import main
from rassor_pin.estimation.estimators import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES
from rassor_pin.exceptions import ScenarioError
from rassor_pin.sim.scenario import Scenario, apply_overrides, default_scenario
from rassor_pin.sim.scenario_parse import parse_scenario
from rassor_pin.sim.sweep import (
    SweepTask,
    column_name,
    expand_grid,
    make_tasks,
    parse_set,
    run_one,
    run_sweep,
    write_csv,
)

RUN_S = 2.0
"""Duration of each test run [s] (short: the sweep's plumbing is under test)."""


@pytest.fixture(scope="module")
def short() -> Scenario:
    return apply_overrides(default_scenario(), {"run.duration": RUN_S})


def estimator_columns() -> set[str]:
    cols = set()
    for name in (*ESTIMATOR_NAMES, "static"):
        cols |= {f"{name}_kg", f"{name}_std_kg", f"{name}_identifiable", f"{name}_error_g"}
    return cols


def test_parse_set_and_grid() -> None:
    assert parse_set("sensors.tau_noise_std=0,0.01") == ("sensors.tau_noise_std", [0, 0.01])
    assert parse_set("sensors.tau_bias=[0.05,0],0.05") == (
        "sensors.tau_bias",
        [[0.05, 0], 0.05],
    )
    assert parse_set("robot.urdf=rassor_drum.urdf")[1] == ["rassor_drum.urdf"]
    assert parse_set("actuators.saturate=true")[1] == [True]
    for bad in ("sensors.tau_noise_std", "tau=1", "sensors.x=", "a.b.c=1"):
        with pytest.raises(ScenarioError):
            parse_set(bad)
    grid = expand_grid([("a.x", [1, 2]), ("b.y", [3, 4, 5])])
    assert len(grid) == 6 and grid[0] == {"a.x": 1, "b.y": 3}
    assert expand_grid([]) == [{}]
    assert column_name("sensors.tau_noise_std") == "sensors.tau_noise_std_Nm"
    assert column_name("robot.regolith_mass") == "robot.regolith_mass_kg"


def test_apply_overrides(short: Scenario) -> None:
    sc = apply_overrides(
        short,
        {"sensors.tau_bias": 0.05, "robot.regolith_mass": 1.0, "robot.urdf": "rassor_drum.urdf"},
    )
    assert sc.sensors.tau_bias == (0.05, 0.05)
    assert sc.robot.payload_masses() == {"regolith": 1.0}
    assert sc.settings.urdf is not None and sc.settings.urdf.endswith("rassor_drum.urdf")
    assert sc.robot.urdf_path is not None and sc.robot.urdf_path.name == "rassor_drum.urdf"
    assert sc.run.duration == RUN_S  # the rest is kept
    assert short.robot.urdf_path is not None and short.robot.urdf_path.name == "rassor.urdf"
    with pytest.raises(ScenarioError):
        apply_overrides(short, {"sensors.nope": 1})
    with pytest.raises(ScenarioError):
        apply_overrides(short, {"sensors.tau_noise_std": -1})


def test_run_one_row(short: Scenario) -> None:
    row = run_one(short, 4, {"sensors.tau_noise_std": 0.01, "robot.regolith_mass": 1.0})
    assert row["status"] == "ok"
    assert row["seed"] == 4
    assert row["sensors.tau_noise_std_Nm"] == 0.01
    assert row["m_reg_true_kg"] == 1.0
    assert estimator_columns() <= set(row)
    d = row[f"{DEFAULT_ESTIMATOR}_error_g"]
    assert math.isnan(d) or d == pytest.approx((row[f"{DEFAULT_ESTIMATOR}_kg"] - 1.0) * 1000)
    # 2 s of noisy data: the estimate within 4 of its own σ
    assert abs(d) < 4.0 * 1000 * row[f"{DEFAULT_ESTIMATOR}_std_kg"], row
    pickle.dumps(row)


@pytest.mark.parametrize(
    ("overrides", "error"),
    [({"run.duration": 0.1}, "ScenarioError"), ({"run.rate": 500}, "SimulationDivergedError")],
)
def test_run_one_failure_is_a_row(short: Scenario, overrides, error: str) -> None:
    """A bad value, or a run that diverges (the paper's k = 50 at 500 Hz): a row whose
    status says why, with the swept values, not an exception."""
    row = run_one(short, 0, overrides)
    assert row["status"].startswith(error), row["status"]
    assert row["seed"] == 0 and column_name(next(iter(overrides))) in row
    pickle.dumps(row)


def test_run_one_on_a_robot_with_two_payloads() -> None:
    """rassor_full: the first link's columns, every link's ``physical@<link>`` and true mass;
    no static weighing (the paper's structure only)."""
    traj = {f"q{i + 1}": {"offset": 0.5, "cos": [[0.2, 1.0 + 0.4 * i, 0.0]]} for i in range(4)}
    sc = parse_scenario(
        {
            "robot": {"urdf": "rassor_full.urdf", "payload_masses": {"rear_regolith": 2.0}},
            "trajectory": traj,
            "run": {"duration": RUN_S},
        }
    )
    row = run_one(sc, 1, {"sensors.tau_noise_std": 0.0})
    assert row["status"] == "ok", row["status"]
    assert row["m_reg_true_kg"] == 3.0  # the first payload link's
    assert row["m_front_regolith_true_kg"] == 3.0 and row["m_rear_regolith_true_kg"] == 2.0
    for link, m in (("front_regolith", 3.0), ("rear_regolith", 2.0)):
        name = f"{DEFAULT_ESTIMATOR}@{link}"
        assert row[f"{name}_identifiable"], row
        assert row[f"{name}_error_g"] == pytest.approx((row[f"{name}_kg"] - m) * 1000)
        assert abs(row[f"{name}_error_g"]) < 1.0, row  # noise-free: within 1 g
    assert row[f"{DEFAULT_ESTIMATOR}_kg"] == row[f"{DEFAULT_ESTIMATOR}@front_regolith_kg"]
    assert "static_kg" not in row and "eq17_kg" not in row
    assert {f"tau_peak{j}_Nm" for j in range(1, 5)} <= set(row)


def test_sweep_writes_csv(short: Scenario, tmp_path: Path) -> None:
    tasks = make_tasks(short, [("sensors.tau_noise_std", [0.0, 0.01])], [1])
    assert len(tasks) == 2
    pickle.dumps(tasks)
    rows = run_sweep(tasks, jobs=2, progress=False)
    assert [r["sensors.tau_noise_std_Nm"] for r in rows] == [0.0, 0.01]
    path = write_csv(rows, tmp_path / "runs.csv")
    with path.open() as fh:
        reader = csv.DictReader(fh)
        got = list(reader)
        header = set(reader.fieldnames or ())
    assert len(got) == 2
    assert {"seed", "sensors.tau_noise_std_Nm", "status", "m_reg_true_kg"} <= header
    assert estimator_columns() <= header
    assert all(r["status"] == "ok" for r in got)


def test_cli_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sw"
    status = main(
        [
            "sweep", "--seeds", "1", "--set", "sensors.tau_noise_std=0,0.01",
            "--duration", str(RUN_S), "--jobs", "2", "--out", str(out), "--json", "--quiet",
        ]
    )  # fmt: skip
    assert status == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs"] == 2 and summary["failed"] == 0
    assert DEFAULT_ESTIMATOR in summary["estimators"]
    groups = summary["by_setting"]  # the table split by the swept value
    col = "sensors.tau_noise_std_Nm"
    assert [g["setting"] for g in groups] == [{col: 0}, {col: 0.01}], groups
    assert [g["label"] for g in groups] == ["tau_noise_std = 0 N·m", "tau_noise_std = 0.01 N·m"]
    assert all(g["runs"] == 1 and DEFAULT_ESTIMATOR in g["estimators"] for g in groups)
    assert (out / "runs.csv").is_file()
    assert (out / "errors.png").stat().st_size > 1000


def test_cli_sweep_bad_set(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["sweep", "--set", "sensors.bogus=1", "--out", str(tmp_path), "--quiet"])
    assert status == 2
    assert "sensors.bogus" in capsys.readouterr().err


def test_dask_local_cluster(short: Scenario) -> None:
    pytest.importorskip("dask.distributed")
    tasks = [SweepTask(short.to_dict(), short.source, s) for s in (1, 2)]
    rows = run_sweep(tasks, jobs=2, dask="local", progress=False)
    assert [r["seed"] for r in rows] == [1, 2]
    assert all(r["status"] == "ok" for r in rows)


def test_the_error_table_is_split_by_the_swept_value() -> None:
    """Per grid setting: its runs, and each estimator's mean, mean |e| and worst |e| of them."""
    from rassor_pin.cli.sweep import _by_setting

    col = "sensors.tau_noise_std_Nm"
    runs = [(0, 1.0), (0, -3.0), (0.01, 5.0)]
    rows = [{col: v, "seed": i, "physical_error_g": e} for i, (v, e) in enumerate(runs)]
    groups = _by_setting(rows)
    assert [(g["setting"], g["runs"]) for g in groups] == [({col: 0}, 2), ({col: 0.01}, 1)]
    first, second = (g["estimators"]["physical"] for g in groups)
    assert (first["mean_error_g"], first["mean_abs_error_g"]) == (-1.0, 2.0)
    assert first["worst_abs_error_g"] == 3.0 and second["worst_abs_error_g"] == 5.0
