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
from rassor_pin.estimation.log import estimate_log
from rassor_pin.estimation.plausibility import (
    MASS_STD_FRACTION,
    mass_problem,
    payload_limit,
    theta_problem,
)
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


# --- what the estimate makes of the log: plausibility against the URDF -----------------------


def test_torques_in_mNm_are_refused_by_estimate(capfd, tmp_path, base_csv):
    def milli(data, header):
        data[:, header.index("tau1_Nm")] *= 1000
        data[:, header.index("tau2_Nm")] *= 1000

    path = write(tmp_path, edit_rows(base_csv, milli))
    refused(
        capfd,
        tmp_path,
        ["estimate", str(path), *FAST],
        "column 'tau1_Nm'",
        "effort limit 80 N·m",
        "in mN·m? ÷ 1000 gives",
    )


def test_torques_in_kNm_are_refused_by_estimate(capfd, tmp_path, base_csv):
    def kilo(data, header):
        data[:, header.index("tau1_Nm")] /= 1000
        data[:, header.index("tau2_Nm")] /= 1000

    path = write(tmp_path, edit_rows(base_csv, kilo))
    refused(capfd, tmp_path, ["estimate", str(path), *FAST], "gravity torque", "in kN·m? × 1000")


@pytest.fixture(scope="module")
def earth_csv(tmp_path_factory) -> str:
    earth = load_model(gravity=EARTH_GRAVITY, with_geometry=False)
    run = simulate(earth, paper_trajectory(), duration=DURATION_S)
    path = write_log(run, tmp_path_factory.mktemp("earth") / "log.csv")
    return path.read_text(encoding="utf-8")


EARTH_GRAVITY = 9.81
"""g of the Earth-made log [m/s²]."""


@pytest.mark.parametrize(
    ("which", "given", "implied"), [("earth", None, "9.81"), ("moon", "9.81", "1.65")]
)
def test_the_wrong_gravity_is_named_and_no_mass_reported(
    capfd, tmp_path, base_csv, earth_csv, which, given, implied
):
    """A log recorded under one g, estimated with another (the default is lunar)."""
    path = write(tmp_path, earth_csv if which == "earth" else base_csv)
    extra = [] if given is None else ["--gravity", given]
    result, err = estimate_ok(capfd, tmp_path, ["estimate", str(path), *FAST, *extra])
    assert result["identifiable"] is False and result["m_reg_hat_kg"] is None, result
    given_g = "1.65" if given is None else given
    assert f"the fit implies g = a1·Ĝ2/p̂3 = {implied}" in err, err
    assert f"g = {given_g} m/s² was given: pass --gravity {implied}" in err, err
    assert "the estimators that do not use g give eq17_p3 " in err, err
    assert all(not m["identifiable"] for m in result["estimators"].values()), result["estimators"]


def test_the_wrong_gravity_text_says_not_identifiable(capfd, tmp_path, earth_csv):
    path = write(tmp_path, earth_csv)
    before = snapshot(tmp_path)
    status = main(["estimate", str(path), "--no-icl", "--no-figures", "--quiet"])
    out, err = capfd.readouterr()
    assert status == 0 and "Traceback" not in err, err
    assert "regolith mass: NOT IDENTIFIABLE (the fit contradicts the given g = 1.65" in out, out
    assert "pass --gravity 9.81" in out, out
    assert snapshot(tmp_path) == before


def test_many_spikes_kept_give_no_mass(tmp_path, robot, base_csv):
    """5 % of the rows spiked to 500 N·m and kept (outliers='keep'): θ̂ has p1 = −160."""
    rng = np.random.default_rng(3)

    def spikes(data, header):
        rows = rng.choice(np.arange(10, data.shape[0] - 10), size=data.shape[0] // 20)
        data[rows, header.index("tau2_Nm")] = 500.0

    path = write(tmp_path, edit_rows(base_csv, spikes))
    log = read_log(path, outliers="keep")
    e = estimate_log(log, robot, run_icl=False)
    assert e.theta_ls[0] < 0, e.theta_ls
    assert not e.identifiable and not e.mass.identifiable, e.mass
    assert not any(m.identifiable for m in e.masses.values()), e.masses
    assert "not a physical arm" in e.advice and "M(q) is not positive definite" in e.advice
    assert any("no mass is reported" in w for w in e.warnings), e.warnings
    assert "NOT IDENTIFIABLE" in e.text()


HEAVY_REGOLITH_KG = 200.0
"""A regolith mass beyond what the shipped URDF's 80 N·m joint 1 can hold on the Moon with the
arm horizontal (151.6 kg)."""


def test_a_mass_the_urdf_cannot_lift_is_not_reported(capfd, tmp_path, robot):
    run = simulate(
        robot.with_regolith_mass(HEAVY_REGOLITH_KG), paper_trajectory(), duration=DURATION_S
    )
    path = write_log(run, tmp_path / "heavy.csv")
    result, _ = estimate_ok(capfd, tmp_path, ["estimate", str(path), *FAST])
    assert result["m_reg_hat_kg"] is None and result["identifiable"] is False, result
    reason = result["estimators"]["physical"]["reason"]
    assert reason.startswith("implausible: 200 ± ") and "151.6 kg" in reason, reason


# --- the plausibility rules themselves -------------------------------------------------------


def test_theta_problem_is_the_positive_definiteness_of_M(robot):
    """p2 > 0 and (p1 − p2) p2 > p3²: M(q) > 0 for every q2 (checked on a grid of q2)."""
    from rassor_pin.dynamics.paper import inertia_matrix

    th = robot.theta.copy()
    cov = np.zeros((9, 9))
    assert theta_problem(th, cov) == ""
    p1, p2 = th[0], th[1]
    grid = np.linspace(-np.pi, np.pi, 721)
    for p3, expect_ok in ((0.99 * np.sqrt((p1 - p2) * p2), True), (1.01 * th[2] * 2, False)):
        bad = th.copy()
        bad[2] = p3
        pd = all(np.linalg.eigvalsh(inertia_matrix(bad, np.array([0.0, c])))[0] > 0 for c in grid)
        assert pd == expect_ok and (theta_problem(bad, cov) == "") == expect_ok, p3
    for i, v, words in ((0, -1.0, "p1 ≤ 0"), (1, -0.01, "p2 = I2 ≤ 0")):
        bad = th.copy()
        bad[i] = v
        assert words in theta_problem(bad, cov)


def test_a_degenerate_arm_within_its_noise_is_forgiven(robot):
    """det M = 0 (massless arm, point drum) crossed by less than 3 σ and PD_REL_TOL."""
    th = robot.theta.copy()
    p1, p2 = th[0], th[1]
    th[2] = np.sqrt((p1 - p2) * p2) * (1 + 1e-7)  # det M ≈ −1e-8
    sd = 1e-5
    cov = np.diag([sd**2] * 3 + [0.0] * 6)
    assert theta_problem(th, cov) == ""
    assert "not positive definite" in theta_problem(th, np.zeros((9, 9)))


def test_mass_problem_names_the_range_and_the_uncertainty():
    limit = 150.0
    assert mass_problem(3.0, 0.01, limit) == ""
    assert mass_problem(-0.01, 0.01, limit) == ""  # within its uncertainty of 0
    assert "negative" in mass_problem(-1.0, 0.01, limit)
    assert "more than the 150 kg" in mass_problem(200.0, 1.0, limit)
    assert f"more than {MASS_STD_FRACTION:g} of the plausible range" in mass_problem(
        3.0, 0.2 * limit, limit
    )


def test_payload_limit_is_what_joint_1_holds_horizontal(robot):
    c = robot.constants
    m = payload_limit(robot)
    g_torque = c.g * (c.m1_lc1 + (c.m_ex + m) * c.a1)
    assert g_torque == pytest.approx(robot.effort_limit[0], rel=1e-12)
