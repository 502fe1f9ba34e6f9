"""Hostile logs: each class is refused by `rassor-pin estimate BAD.csv` (exit status 2, the
problem named on stderr, no traceback), or handled and said so (exit 0, a warning naming the
rows); no file is touched. docs/hostile-inputs.md lists the classes.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_hostile_urdf import refused, snapshot

from rassor_pin.cli import main
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.exceptions import LogError
from rassor_pin.io.datalog import (
    MAX_TORQUE_NM,
    OUTLIER_WINDOW,
    LogWarning,
    check_torque_scale,
    read_log,
    write_log,
)
from rassor_pin.model.loading import load_model
from rassor_pin.sim.simulation import simulate

DURATION_S = 10.0
"""Simulated time of the base log [s] (the paper's trajectory identifies θ by ~7.5 s)."""
M_REG_KG = 3.0
"""The shipped URDF's regolith mass [kg]."""
MASS_TOL_AFTER_OUTLIER_KG = 1e-5
"""|m̂ − 3 kg| after one torque outlier of 1e6 N·m was dropped (measured 1.2e-06 kg; with the
outlier kept the estimate is 2537 kg, "identifiable")."""
FAST = ["--no-icl", "--no-figures", "--quiet", "--json"]


@pytest.fixture(scope="module")
def robot():
    return load_model(with_geometry=False)


@pytest.fixture(scope="module")
def base_csv(robot, tmp_path_factory) -> str:
    run = simulate(robot, paper_trajectory(), duration=DURATION_S)
    path = write_log(run, tmp_path_factory.mktemp("base") / "log.csv")
    return path.read_text(encoding="utf-8")


def edit_rows(text: str, edit) -> str:
    """``text`` with ``edit(data)`` applied to its numbers (header kept, 17 digits)."""
    lines = text.splitlines()
    header = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    edit(data, header)
    body = "\n".join(",".join(f"{v:.17g}" for v in row) for row in data)
    return lines[0] + "\n" + body + "\n"


def write(tmp_path: Path, text: str, name: str = "log.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def estimate_ok(capfd, folder: Path, argv: list[str]) -> tuple[dict, str]:
    """Run `estimate`; assert exit 0, no traceback, no file changed; the JSON and stderr."""
    before = snapshot(folder)
    status = main(argv)
    out, err = capfd.readouterr()
    assert status == 0, f"{argv=} exited {status}; stderr {err!r}"
    assert "Traceback" not in err, err
    assert snapshot(folder) == before, "a file changed"
    return json.loads(out), err


# --- outliers --------------------------------------------------------------------------------


def test_one_torque_outlier_is_dropped_and_named(capfd, tmp_path, base_csv):
    row = 4000  # 0-based data row

    def spike(data, header):
        data[row, header.index("tau1_Nm")] = 1e6

    path = write(tmp_path, edit_rows(base_csv, spike))
    result, err = estimate_ok(capfd, tmp_path, ["estimate", str(path), *FAST])
    assert "1 outlier row(s)" in err and f"data rows {row + 1} (line {row + 2})" in err, err
    assert "tau1_Nm" in err and "1e+06" in err, err
    assert abs(result["m_reg_hat_kg"] - M_REG_KG) < MASS_TOL_AFTER_OUTLIER_KG, result


def test_an_angle_glitch_is_dropped(tmp_path, base_csv):
    def glitch(data, header):
        data[2500, header.index("q2_rad")] += 3.0

    path = write(tmp_path, edit_rows(base_csv, glitch))
    with pytest.warns(LogWarning, match=r"1 outlier row\(s\).*data rows 2501"):
        log = read_log(path)
    assert log.rows_read - log.n_samples == 1
    assert len(log.segments) == 2


def test_too_many_outliers_are_refused(capfd, tmp_path, base_csv):
    rng = np.random.default_rng(3)

    def spikes(data, header):
        rows = rng.choice(np.arange(10, data.shape[0] - 10), size=data.shape[0] // 20)
        data[rows, header.index("tau2_Nm")] = 500.0

    path = write(tmp_path, edit_rows(base_csv, spikes))
    refused(capfd, tmp_path, ["estimate", str(path), *FAST], "outlier row(s)", "too many")


def test_a_start_up_transient_is_not_an_outlier(tmp_path, base_csv):
    """The simulated run starts with a fast torque transient (−57 → −60 → −45 N·m)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)
        log = read_log(write(tmp_path, base_csv))
    assert log.n_samples == log.rows_read


def test_a_spike_too_short_for_the_window_is_not_tested(tmp_path, base_csv):
    """A log shorter than three running-median windows gets no outlier test."""
    lines = base_csv.splitlines()[: 3 * OUTLIER_WINDOW]
    log = read_log(write(tmp_path, "\n".join(lines) + "\n"), velocity="log")
    assert log.n_samples == len(lines) - 1


# --- unit and scale mistakes -----------------------------------------------------------------


def test_torques_times_1e300_are_refused(capfd, tmp_path, base_csv):
    def scale(data, header):
        data[:, header.index("tau1_Nm")] *= 1e300
        data[:, header.index("tau2_Nm")] *= 1e300

    path = write(tmp_path, edit_rows(base_csv, scale))
    refused(
        capfd,
        tmp_path,
        ["estimate", str(path), *FAST],
        "column 'tau1_Nm'",
        f"{MAX_TORQUE_NM:g} N·m",
        "mN·m",
    )


def test_torques_in_mNm_are_refused_against_the_effort_limits(robot, tmp_path, base_csv):
    """check_torque_scale is what the estimator calls with the URDF's effort limits."""

    def milli(data, header):
        data[:, header.index("tau1_Nm")] *= 1000
        data[:, header.index("tau2_Nm")] *= 1000

    log = read_log(write(tmp_path, edit_rows(base_csv, milli)))
    with pytest.raises(LogError, match=r"tau1_Nm.*effort limit 80 N·m.*mN·m"):
        check_torque_scale(log, robot.effort_limit)
    check_torque_scale(read_log(write(tmp_path, base_csv, "ok.csv")), robot.effort_limit)


def test_torques_in_kNm_are_refused_against_the_gravity_torque(robot, tmp_path, base_csv):
    import pinocchio as pin

    def kilo(data, header):
        data[:, header.index("tau1_Nm")] /= 1000
        data[:, header.index("tau2_Nm")] /= 1000

    def gravity_torque(log):
        data = robot.create_data()
        return np.array(
            [pin.computeGeneralizedGravity(robot.model, data, robot.to_pinocchio(q)) for q in log.q]
        )

    log = read_log(write(tmp_path, edit_rows(base_csv, kilo)))
    check_torque_scale(log, robot.effort_limit)  # small torques are within the limits
    with pytest.raises(LogError, match=r"gravity torque.*kN·m"):
        check_torque_scale(log, robot.effort_limit, gravity_torque(log))
    ok = read_log(write(tmp_path, base_csv, "ok.csv"))
    check_torque_scale(ok, robot.effort_limit, gravity_torque(ok))


def test_smoothing_window_longer_than_the_log(capfd, tmp_path, base_csv):
    lines = base_csv.splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if not h.startswith("dq")]
    text = "\n".join(",".join(ln.split(",")[i] for i in keep) for ln in lines) + "\n"
    path = write(tmp_path, text)
    refused(
        capfd,
        tmp_path,
        ["estimate", str(path), "--savgol-window", "20", *FAST],
        "Savitzky–Golay window",
        "20 s",
        f"({len(lines) - 1} samples",
    )


def test_nan_message_has_no_numpy_repr(capfd, tmp_path, base_csv):
    lines = base_csv.splitlines()
    cells = lines[100].split(",")
    cells[1] = "nan"
    lines[100] = ",".join(cells)
    path = write(tmp_path, "\n".join(lines) + "\n")
    err = refused(capfd, tmp_path, ["estimate", str(path), *FAST], "data row 100", "is nan")
    assert "np.float64" not in err


# --- files that are not CSV text -------------------------------------------------------------


def test_folder_given_as_log(capfd, tmp_path):
    folder = tmp_path / "log.csv"
    folder.mkdir()
    err = refused(capfd, tmp_path, ["estimate", str(folder), *FAST], "is a folder")
    assert "no such file" not in err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_fifo_given_as_log(capfd, tmp_path):
    fifo = tmp_path / "log.csv"
    os.mkfifo(fifo)
    err = refused(capfd, tmp_path, ["estimate", str(fifo), *FAST], "is a FIFO")
    assert "no such file" not in err


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_device_given_as_log(capfd, tmp_path):
    refused(capfd, tmp_path, ["estimate", "/dev/zero", *FAST], "is a device")


def test_binary_log(capfd, tmp_path):
    path = tmp_path / "log.csv"
    path.write_bytes(b"PK\x03\x04\x14\x00\x00\x00" + bytes(range(256)) * 4)
    refused(capfd, tmp_path, ["estimate", str(path), *FAST], "binary file", "UTF-8 CSV")


def test_log_not_utf8(capfd, tmp_path, base_csv):
    path = tmp_path / "log.csv"
    path.write_bytes(("# température\n" + base_csv).encode("latin-1"))
    refused(capfd, tmp_path, ["estimate", str(path), *FAST], "is not UTF-8")


def test_log_with_a_byte_order_mark_is_read(capfd, tmp_path, base_csv):
    path = tmp_path / "log.csv"
    path.write_bytes(b"\xef\xbb\xbf" + base_csv.encode("utf-8"))
    result, _ = estimate_ok(capfd, tmp_path, ["estimate", str(path), *FAST])
    assert result["identifiable"] is True
