"""Hostile logs: each class is refused by `rassor-pin estimate BAD.csv` (exit status 2, one line
naming the problem on stderr, no traceback), or handled and said so (exit 0, a warning naming
the rows); no file is touched. On the paper's arm, the two-drum RASSOR and the excavator.
docs/hostile-inputs.md lists the classes.
"""

from __future__ import annotations

import functools
import json
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
import robot_logs as rl
from robot_logs import refused, snapshot

from rassor_pin.cli import main
from rassor_pin.dynamics.parameterization import base_parameterization, random_states
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.log import estimate_log
from rassor_pin.estimation.plausibility import (
    MASS_SIGMAS,
    MASS_STD_FRACTION,
    check_torque_scale,
    gravity_torque,
    mass_matrix_problem,
    mass_problem,
    payload_limit,
    theta_problem,
)
from rassor_pin.exceptions import LogError
from rassor_pin.io.log_cleaning import OUTLIER_SPREAD, OUTLIER_WINDOW
from rassor_pin.io.log_format import LogWarning
from rassor_pin.io.log_reading import read_log
from rassor_pin.io.log_units import MAX_TORQUE_NM
from rassor_pin.io.log_writing import write_log
from rassor_pin.sim.simulation import simulate

FAST = ["--no-icl", "--no-figures", "--quiet", "--json"]
HEAVY_FACTOR = 1.6
"""A payload this many times what the URDF's effort limits hold (the paper's 200 kg regolith
for 127 kg)."""
SPIKE_PER_EFFORT = 500.0 / 80.0
"""Spikes of the kept-spikes log per effort limit (the paper's 500 N·m on an 80 N·m joint;
below the 10 × of the effort check)."""
LIMIT_SAMPLES = 20000
"""Random configurations of the reference holding limit."""
LIMIT_SAMPLING_SLACK = 1.1
"""payload_limit's 64 random poses fall short of the worst one by ≤ this factor (measured 3 %
on the paper's arm: 127.5 kg for the worst pose's 123.7 kg)."""

robots = pytest.mark.parametrize("name", rl.NAMES)


def args(name: str) -> list[str]:
    """The paper's arm by default (lunar g); the others by --urdf and --gravity."""
    return [] if name == "rassor" else rl.urdf_args(name)


def edit_rows(text: str, edit) -> str:  # type: ignore[no-untyped-def]
    """``text`` with ``edit(data, header)`` applied to its numbers (header kept, 17 digits)."""
    lines = text.splitlines()
    header = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    edit(data, header)
    body = "\n".join(",".join(f"{v:.17g}" for v in row) for row in data)
    return lines[0] + "\n" + body + "\n"


def scaled(text: str, factor: float) -> str:
    """Every torque column times ``factor``."""

    def edit(data, header):  # type: ignore[no-untyped-def]
        for j, h in enumerate(header):
            if h.startswith("tau"):
                data[:, j] *= factor

    return edit_rows(text, edit)


def write(tmp_path: Path, text: str, name: str = "log.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def estimate_ok(capfd, folder: Path, argv: list[str]) -> tuple[dict, str]:  # type: ignore[no-untyped-def]
    """Run `estimate`; assert exit 0, no traceback, no file changed; the JSON and stderr."""
    before = snapshot(folder)
    status = main(argv)
    out, err = capfd.readouterr()
    assert status == 0, f"{argv=} exited {status}; stderr {err!r}"
    assert "Traceback" not in err, err
    assert snapshot(folder) == before, "a file changed"
    return json.loads(out), err


# --- outliers --------------------------------------------------------------------------------


@robots
def test_one_torque_outlier_is_dropped_and_named(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    row = 4000  # 0-based data row

    def spike(data, header):  # type: ignore[no-untyped-def]
        data[row, header.index("tau1_Nm")] = 1e6

    path = write(tmp_path, edit_rows(rl.log_text(name), spike))
    result, err = estimate_ok(capfd, tmp_path, ["estimate", str(path), *args(name), *FAST])
    assert "1 outlier row(s)" in err and f"data rows {row + 1} (line {row + 2})" in err, err
    assert "tau1_Nm" in err and "1e+06" in err, err
    # with the outlier kept the paper's estimate is 2537 kg, "identifiable"
    for link, m in rl.robot(name).payload_masses().items():
        got = result["payloads"][link]["mass_kg"]
        assert abs(got - m) < rl.ROBOTS[name].noise_free_kg, f"{link=} {result['payloads']=}"


@robots
def test_an_angle_glitch_is_dropped(tmp_path: Path, name: str) -> None:
    """3 rad beyond the detector's reach, OUTLIER_SPREAD × the angle's 10–90 % spread."""

    def glitch(data, header):  # type: ignore[no-untyped-def]
        q2 = data[:, header.index("q2_rad")]
        q2[2500] += 3.0 + OUTLIER_SPREAD * np.subtract(*np.percentile(q2, [90, 10]))

    path = write(tmp_path, edit_rows(rl.log_text(name), glitch))
    with pytest.warns(LogWarning, match=r"1 outlier row\(s\).*data rows 2501"):
        log = read_log(path, rl.robot(name))
    assert log.rows_read - log.n_samples == 1
    assert len(log.segments) == 2


def _spikes(name: str, value: float) -> str:
    """5 % of the rows of tau2 set to ``value``."""
    rng = np.random.default_rng(3)

    def edit(data, header):  # type: ignore[no-untyped-def]
        rows = rng.choice(np.arange(10, data.shape[0] - 10), size=data.shape[0] // 20)
        data[rows, header.index("tau2_Nm")] = value

    return edit_rows(rl.log_text(name), edit)


@robots
def test_too_many_outliers_are_refused(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    spike = SPIKE_PER_EFFORT * rl.robot(name).effort_limit[1]
    path = write(tmp_path, _spikes(name, spike))
    argv = ["estimate", str(path), *args(name), *FAST]
    refused(capfd, tmp_path, argv, "outlier row(s)", "too many")


@robots
def test_a_start_up_transient_is_not_an_outlier(tmp_path: Path, name: str) -> None:
    """A simulated run starts with a fast torque transient (the paper's −57 → −60 → −45 N·m)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)
        log = read_log(write(tmp_path, rl.log_text(name)), rl.robot(name))
    assert log.n_samples == log.rows_read


def test_a_spike_too_short_for_the_window_is_not_tested(tmp_path: Path) -> None:
    """A log shorter than three running-median windows gets no outlier test."""
    lines = rl.log_text("rassor").splitlines()[: 3 * OUTLIER_WINDOW]
    log = read_log(write(tmp_path, "\n".join(lines) + "\n"), velocity="log")
    assert log.n_samples == len(lines) - 1


# --- unit and scale mistakes -----------------------------------------------------------------


@robots
def test_torques_times_1e300_are_refused(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, scaled(rl.log_text(name), 1e300))
    argv = ["estimate", str(path), *args(name), *FAST]
    refused(capfd, tmp_path, argv, "column 'tau1_Nm'", f"{MAX_TORQUE_NM:g} N·m", "mN·m")


@robots
def test_torque_scale_against_the_effort_limits_and_the_gravity_torque(
    tmp_path: Path, name: str
) -> None:
    """check_torque_scale is what the estimator calls with the URDF's effort limits and the
    gravity torque at the logged coordinates."""
    robot = rl.robot(name)
    ok = read_log(write(tmp_path, rl.log_text(name), "ok.csv"), robot)
    G = gravity_torque(ok.q, robot)
    check_torque_scale(ok.tau, robot.effort_limit, G, joint_units=robot.joint_units)
    lim = f"{robot.effort_limit[0]:g}"
    with pytest.raises(LogError, match=rf"tau1_Nm.*effort limit {lim} N·m.*mN·m"):
        check_torque_scale(1000 * ok.tau, robot.effort_limit, joint_units=robot.joint_units)
    small = ok.tau / 1000
    check_torque_scale(small, robot.effort_limit)  # small torques are within the limits
    with pytest.raises(LogError, match=r"gravity torque.*kN·m"):
        check_torque_scale(small, robot.effort_limit, G, joint_units=robot.joint_units)


@robots
def test_smoothing_window_longer_than_the_log(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    text = rl.log_text(name, velocity=False)
    path = write(tmp_path, text)
    rows = len(text.splitlines()) - 1
    argv = ["estimate", str(path), *args(name), "--savgol-window", "20", *FAST]
    refused(capfd, tmp_path, argv, "Savitzky–Golay window", "20 s", f"({rows} samples")


@robots
def test_nan_message_has_no_numpy_repr(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    lines = rl.log_text(name).splitlines()
    cells = lines[100].split(",")
    cells[1] = "nan"
    lines[100] = ",".join(cells)
    path = write(tmp_path, "\n".join(lines) + "\n")
    argv = ["estimate", str(path), *args(name), *FAST]
    err = refused(capfd, tmp_path, argv, "data row 100", "is nan")
    assert "np.float64" not in err


# --- files that are not CSV text -------------------------------------------------------------


@robots
def test_folder_given_as_log(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    folder = tmp_path / "log.csv"
    folder.mkdir()
    err = refused(capfd, tmp_path, ["estimate", str(folder), *args(name), *FAST], "is a folder")
    assert "no such file" not in err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
@robots
def test_fifo_given_as_log(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    fifo = tmp_path / "log.csv"
    os.mkfifo(fifo)
    err = refused(capfd, tmp_path, ["estimate", str(fifo), *args(name), *FAST], "is a FIFO")
    assert "no such file" not in err


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
@robots
def test_device_given_as_log(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    refused(capfd, tmp_path, ["estimate", "/dev/zero", *args(name), *FAST], "is a device")


@robots
def test_binary_log(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "log.csv"
    path.write_bytes(b"PK\x03\x04\x14\x00\x00\x00" + bytes(range(256)) * 4)
    argv = ["estimate", str(path), *args(name), *FAST]
    refused(capfd, tmp_path, argv, "binary file", "UTF-8 CSV")


@robots
def test_log_not_utf8(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "log.csv"
    path.write_bytes(("# température\n" + rl.log_text(name)).encode("latin-1"))
    refused(capfd, tmp_path, ["estimate", str(path), *args(name), *FAST], "is not UTF-8")


@robots
def test_log_with_a_byte_order_mark_is_read(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "log.csv"
    path.write_bytes(b"\xef\xbb\xbf" + rl.log_text(name).encode("utf-8"))
    result, _ = estimate_ok(capfd, tmp_path, ["estimate", str(path), *args(name), *FAST])
    assert result["identifiable"] is True


def test_a_log_of_another_robot_is_refused(capfd, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The paper's 2-joint log estimated with the 3-joint excavator's URDF."""
    path = write(tmp_path, rl.log_text("rassor"))
    argv = ["estimate", str(path), *rl.urdf_args("excavator_3dof"), *FAST]
    refused(capfd, tmp_path, argv, "q3_rad")


# --- what the estimate makes of the log: plausibility against the URDF -----------------------


@robots
def test_torques_in_mNm_are_refused_by_estimate(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, scaled(rl.log_text(name), 1000))
    lim = f"effort limit {rl.robot(name).effort_limit[0]:g} N·m"
    argv = ["estimate", str(path), *args(name), *FAST]
    refused(capfd, tmp_path, argv, "column 'tau1_Nm'", lim, "in mN·m? ÷ 1000 gives")


@robots
def test_torques_in_kNm_are_refused_by_estimate(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, scaled(rl.log_text(name), 1e-3))
    argv = ["estimate", str(path), *args(name), *FAST]
    refused(capfd, tmp_path, argv, "gravity torque", "in kN·m? × 1000")


@functools.cache
def gravity_log(name: str, g: float) -> str:
    """The CSV of a run of the robot under gravity g [m/s²]."""
    if g == rl.ROBOTS[name].gravity:
        return rl.log_text(name)
    robot = rl.robot(name).with_gravity(g)
    run = simulate(robot, rl.trajectory(robot), duration=rl.ROBOTS[name].duration)
    with tempfile.TemporaryDirectory() as d:
        return write_log(run, Path(d) / "log.csv").read_text(encoding="utf-8")


NOT_NAMED = pytest.mark.xfail(
    strict=True,
    reason="with the default base parameters no gravity check applies: the wrong g is reported "
    "as 'not a physical robot'; the split parameters' check speaks of a1·Ĝ2/p̂3 and the arm "
    "length a1, the paper's θ",
)
GRAVITY_CASES = [
    pytest.param("rassor", 9.81, None, id="rassor-earth-log"),
    pytest.param("rassor", 1.65, 9.81, id="rassor-moon-log"),
    pytest.param("rassor_full", 9.81, 1.65, id="rassor_full-earth-log", marks=NOT_NAMED),
    pytest.param("excavator_3dof", 9.80665, 1.65, id="excavator-earth-log", marks=NOT_NAMED),
]
"""(robot, g the log was recorded under, g given on the command line: None = the lunar default)."""


def _gravity_argv(tmp_path: Path, name: str, recorded: float, given: float | None) -> list[str]:
    path = write(tmp_path, gravity_log(name, recorded))
    urdf = [] if name == "rassor" else rl.urdf_args(name, gravity=False)
    return ["estimate", str(path), *urdf, *([] if given is None else ["--gravity", f"{given:g}"])]


@pytest.mark.parametrize(("name", "recorded", "given"), GRAVITY_CASES)
def test_the_wrong_gravity_is_named_and_no_mass_reported(
    capfd, tmp_path: Path, name: str, recorded: float, given: float | None
) -> None:  # type: ignore[no-untyped-def]
    """A log recorded under one g, estimated with another (the default is lunar)."""
    argv = _gravity_argv(tmp_path, name, recorded, given)
    result, err = estimate_ok(capfd, tmp_path, [*argv, *FAST])
    assert result["identifiable"] is False, result
    assert all(p["mass_kg"] is None for p in result["payloads"].values()), result["payloads"]
    assert all(not m["identifiable"] for m in result["estimators"].values())
    implied, given_g = f"{recorded:.3g}", f"{given or 1.65:g}"
    assert f"g = {given_g} m/s² was given: pass --gravity {implied}" in err, err
    if name == "rassor":
        assert f"the fit implies g = a1·Ĝ2/p̂3 = {implied}" in err, err
        assert result["m_reg_hat_kg"] is None
    else:
        assert "a1" not in err, err  # no paper quantity for another robot


@pytest.mark.xfail(
    strict=True,
    reason="estimate_log keeps the warning of judge_masses(payloads) (keyed by link, so no "
    "estimator is quoted) and drops that of judge_masses(estimators), which quotes them",
)
@pytest.mark.parametrize(("recorded", "given"), [(9.81, None), (1.65, 9.81)])
def test_the_wrong_gravity_quotes_the_estimators_that_do_not_use_g(
    capfd, tmp_path: Path, recorded: float, given: float | None
) -> None:  # type: ignore[no-untyped-def]
    argv = _gravity_argv(tmp_path, "rassor", recorded, given)
    _, err = estimate_ok(capfd, tmp_path, [*argv, *FAST])
    assert "the estimators that do not use g give eq17_p3 " in err, err


@pytest.mark.parametrize(("name", "recorded", "given"), GRAVITY_CASES[:1] + GRAVITY_CASES[2:])
def test_the_wrong_gravity_text_says_not_identifiable(
    capfd, tmp_path: Path, name: str, recorded: float, given: float | None
) -> None:  # type: ignore[no-untyped-def]
    argv = _gravity_argv(tmp_path, name, recorded, given)
    before = snapshot(tmp_path)
    status = main([*argv, "--no-icl", "--no-figures", "--quiet"])
    out, err = capfd.readouterr()
    assert status == 0 and "Traceback" not in err, err
    given_g = f"{given or 1.65:g}"
    for link in rl.robot(name).payload_links:
        text = f"payload {link!r}: NOT IDENTIFIABLE (the fit contradicts the given g = {given_g}"
        assert text in out, out
    assert f"pass --gravity {recorded:.3g}" in out, out
    assert snapshot(tmp_path) == before


def test_many_spikes_kept_give_no_mass(tmp_path: Path) -> None:
    """5 % of the rows spiked to 500 N·m and kept (outliers='keep'): θ̂ has p1 = −160."""
    robot = rl.robot("rassor")
    path = write(tmp_path, _spikes("rassor", SPIKE_PER_EFFORT * robot.effort_limit[1]))
    e = estimate_log(read_log(path, robot, outliers="keep"), robot, run_icl=False)
    assert e.theta_ls[0] < 0, e.theta_ls
    assert not e.identifiable and not e.mass.identifiable, e.mass
    assert not any(m.identifiable for m in e.estimators.values()), e.estimators
    assert "not a physical robot" in e.advice and "M(q) is not positive definite" in e.advice
    assert any("no mass is reported" in w for w in e.warnings), e.warnings
    assert "NOT IDENTIFIABLE" in e.text()


@pytest.mark.parametrize("name", rl.NAMES[1:])
def test_many_spikes_kept_give_no_confidently_wrong_mass(tmp_path: Path, name: str) -> None:
    """The same on the other robots (spikes 6 × the effort limit): each mass is either not
    reported or within MASS_SIGMAS of its σ of the truth."""
    robot = rl.robot(name)
    path = write(tmp_path, _spikes(name, SPIKE_PER_EFFORT * robot.effort_limit[1]))
    e = estimate_log(read_log(path, robot, outliers="keep"), robot, run_icl=False)
    for link, m in robot.payload_masses().items():
        est = e.payloads[link]
        ok = not (e.identifiable and est.identifiable)
        assert ok or abs(est.kg - m) < MASS_SIGMAS * est.std_kg, f"{link=} {est=}"


@robots
def test_a_mass_the_urdf_cannot_lift_is_not_reported(capfd, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    robot = rl.robot(name)
    link = robot.payload_links[0]
    limit = payload_limit(robot, link)
    heavy = robot.with_payload_masses({link: HEAVY_FACTOR * limit})
    run = simulate(heavy, rl.trajectory(heavy), duration=rl.ROBOTS[name].duration)
    path = write_log(run, tmp_path / "heavy.csv")
    result, _ = estimate_ok(capfd, tmp_path, ["estimate", str(path), *args(name), *FAST])
    p = result["payloads"][link]
    assert p["mass_kg"] is None and result["identifiable"] is False, result
    shown = f"{HEAVY_FACTOR * limit:.4g} ± "
    assert p["reason"].startswith(f"implausible: {shown}") and f"{limit:.4g} kg" in p["reason"], p


# --- the plausibility rules themselves -------------------------------------------------------


def test_theta_problem_is_the_positive_definiteness_of_M() -> None:
    """p2 > 0 and (p1 − p2) p2 > p3²: M(q) > 0 for every q2 (checked on a grid of q2)."""
    from rassor_pin.dynamics.paper import inertia_matrix

    th = rl.robot("rassor").require_paper().theta.copy()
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


def test_a_degenerate_arm_within_its_noise_is_forgiven() -> None:
    """det M = 0 (massless arm, point drum) crossed by less than 3 σ and PD_REL_TOL."""
    th = rl.robot("rassor").require_paper().theta.copy()
    p1, p2 = th[0], th[1]
    th[2] = np.sqrt((p1 - p2) * p2) * (1 + 1e-7)  # det M ≈ −1e-8
    sd = 1e-5
    cov = np.diag([sd**2] * 3 + [0.0] * 6)
    assert theta_problem(th, cov) == ""
    assert "not positive definite" in theta_problem(th, np.zeros((9, 9)))


@robots
def test_mass_matrix_problem_on_any_parameterization(name: str) -> None:
    """The URDF's own θ gives M(q) > 0 at every configuration; its inertial columns negated
    do not."""
    robot = rl.robot(name)
    reg = Regressor(robot, base_parameterization(robot))
    theta = reg.param.theta_of(robot)
    q = random_states(robot, 16, np.random.default_rng(1))[0]
    assert mass_matrix_problem(reg, theta, q) == ""
    bad = theta.copy()
    bad[: reg.r] *= -1
    assert "is not positive definite" in mass_matrix_problem(reg, bad, q)


def test_mass_problem_names_the_range_and_the_uncertainty() -> None:
    limit = 150.0
    assert mass_problem(3.0, 0.01, limit) == ""
    assert mass_problem(-0.01, 0.01, limit) == ""  # within its uncertainty of 0
    assert "negative" in mass_problem(-1.0, 0.01, limit)
    assert "more than the 150 kg" in mass_problem(200.0, 1.0, limit)
    assert f"more than {MASS_STD_FRACTION:g} of the plausible range" in mass_problem(
        3.0, 0.2 * limit, limit
    )


@robots
def test_payload_limit_bounds_what_the_joints_hold(name: str) -> None:
    """An upper bound (the robot's own load left out) of the heaviest payload every pose can
    hold, and within the sampling slack of the worst pose's effort / ∂G/∂m."""
    robot = rl.robot(name)
    q = random_states(robot, LIMIT_SAMPLES, np.random.default_rng(5))[0]
    for link in robot.payload_links:
        one = robot.with_payload_masses({link: robot.payload(link).mass + 1.0})
        G = np.concatenate([gravity_torque(c, robot) for c in np.array_split(q, 4)])
        dG = np.concatenate([gravity_torque(c, one) for c in np.array_split(q, 4)]) - G
        G0 = G - robot.payload(link).mass * dG  # without the payload
        effort = robot.effort_limit
        ok = np.abs(dG) > 1e-12
        held = np.where(ok, (effort - np.abs(G0)) / np.where(ok, np.abs(dG), 1.0), np.inf)
        worst = np.where(ok, effort / np.where(ok, np.abs(dG), 1.0), np.inf).min()
        limit = payload_limit(robot, link)
        assert held.min() <= limit <= LIMIT_SAMPLING_SLACK * worst, (link, held.min(), worst)
