"""The log format for any robot: N joints, prismatic units, payload-link flags, continuous
joints, gzip, refusals of another robot's log, and the streaming reader."""

from __future__ import annotations

import errno
import gzip
import math
import os
import re
import signal
import stat
import warnings
from pathlib import Path

import numpy as np
import pytest

from rassor_pin.estimation.plausibility import check_torque_scale
from rassor_pin.exceptions import LogError, RassorError
from rassor_pin.io import log_file
from rassor_pin.io.jsonio import write_json
from rassor_pin.io.log_format import LogColumns, LogWarning, log_columns
from rassor_pin.io.log_reading import read_log
from rassor_pin.io.log_writing import write_log, write_log_arrays
from rassor_pin.io.results import write_csv

SEED = 7
H = 1e-3
"""Sample period of the synthetic logs [s]."""
ROWS = 2000
"""Rows of the synthetic logs (2 s)."""
EPS = np.finfo(float).eps
SG_WINDOW = 51
"""The reader's default Savitzky–Golay window at 1 kHz (0.051 s), samples."""
SG_ORDER = 3


def savgol_atol(w: np.ndarray, amp: float, qmax: float) -> float:
    """Largest error of the centred Savitzky–Golay derivative on q = amp sin(w t) + (a cubic):
    amp |H(w) − i w| (H the filter's frequency response; the cubic is differentiated exactly),
    plus the rounding of q (|q| ≤ qmax) through the weights c: 4 eps qmax Σ|c|."""
    from scipy.signal import savgol_coeffs

    c = savgol_coeffs(SG_WINDOW, SG_ORDER, deriv=1, delta=H)
    lag = (SG_WINDOW // 2 - np.arange(SG_WINDOW)) * H
    response = np.exp(1j * np.outer(np.atleast_1d(w), lag)) @ c
    return float(np.max(amp * np.abs(response - 1j * np.atleast_1d(w)))) + float(
        4 * EPS * qmax * np.sum(np.abs(c))
    )


AMP = 0.2
"""Amplitude of the synthetic motions [rad or m]."""


def omegas(n_joints: int) -> np.ndarray:
    """The synthetic motions' frequencies [rad/s], one per joint."""
    return 0.7 + 0.4 * np.arange(n_joints)


def motion(n_joints: int, n: int = ROWS, h: float = H):
    """Smooth motions, a different frequency per joint: t [s], q, dq, tau."""
    t = h * np.arange(n)
    w = omegas(n_joints)
    q = AMP * np.sin(np.outer(t, w)) + np.linspace(-1.0, 1.0, n_joints)
    dq = AMP * w * np.cos(np.outer(t, w))
    tau = 5.0 + np.cos(np.outer(t, 1.5 * w))
    return t, q, dq, tau


def read_quiet(path, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        return read_log(path, *args, **kw)


@pytest.fixture(scope="module")
def full_robot():
    from rassor_pin.model.loading import load_model

    return load_model("rassor_full.urdf", with_geometry=False)


@pytest.fixture(scope="module")
def excavator():
    from rassor_pin.model.loading import load_model

    return load_model("excavator_3dof.urdf", 9.81, with_geometry=False)


# --- N joints ----------------------------------------------------------------------------


@pytest.mark.parametrize("n_joints", [3, 4])
def test_n_joint_round_trip_is_bit_exact(tmp_path, n_joints):
    t, q, dq, tau = motion(n_joints)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq)
    header = path.read_text().splitlines()[0].split(",")
    assert header == list(log_columns(n_joints=n_joints).columns(rates=True))
    log = read_log(path, n_joints=n_joints)
    assert log.q.shape == (ROWS, n_joints) and log.joint_units == ("rad",) * n_joints
    assert log.velocity_source == "log" and log.warnings == () and log.excavating is None
    for got, want in ((log.t, t), (log.q, q), (log.dq, dq), (log.tau, tau)):
        np.testing.assert_array_equal(got, want)


def test_rates_estimated_for_four_joints(tmp_path, full_robot):
    """q̇ is the documented filter of the logged q (bit for bit), and within the filter's own
    error of the true rate away from the ends (where the fit is one-sided)."""
    from scipy.signal import savgol_filter

    t, q, dq, tau = motion(4)
    log = read_log(write_log_arrays(tmp_path / "log.csv", t, q, tau), full_robot)
    assert log.velocity_source == "savgol" and log.n_samples == ROWS
    filtered = savgol_filter(q, SG_WINDOW, SG_ORDER, deriv=1, delta=log.dt, axis=0)
    np.testing.assert_array_equal(log.dq, filtered)
    m = SG_WINDOW // 2
    atol = savgol_atol(omegas(4), AMP, float(np.max(np.abs(q))))
    np.testing.assert_allclose(log.dq[m:-m], dq[m:-m], atol=atol)
    assert log.payload_links == ("front_regolith", "rear_regolith")


def test_three_joint_robot_gives_its_columns(tmp_path, excavator):
    cols = log_columns(excavator)
    assert cols.required == ("t_s", "q1_rad", "q2_rad", "q3_rad", "tau1_Nm", "tau2_Nm", "tau3_Nm")
    assert cols.link_flags == ("excavating_payload",)
    t, q, dq, tau = motion(3)
    log = read_log(write_log_arrays(tmp_path / "log.csv", t, q, tau, dq), excavator)
    assert log.joint_types == ("revolute",) * 3 and log.payload_links == ("payload",)


# --- another robot's log -----------------------------------------------------------------


def test_a_two_joint_log_is_refused_for_a_four_joint_robot(tmp_path, full_robot):
    t, q, dq, tau = motion(2)
    path = write_log_arrays(tmp_path / "two.csv", t, q, tau, dq)
    with pytest.raises(LogError) as info:
        read_log(path, full_robot)
    msg = str(info.value)
    assert "column 'q3_rad' [rad] is missing" in msg
    assert "missing: q3_rad, q4_rad, tau3_Nm, tau4_Nm" in msg
    assert "A 4-joint robot (rassor_full.urdf) needs the columns t_s, q1_rad … q4_rad" in msg
    assert "found q1_rad, q2_rad, dq1_rad_s, dq2_rad_s, tau1_Nm, tau2_Nm" in msg
    assert "the log of a 2-joint robot?" in msg
    assert info.value.column == "q3_rad" and info.value.row == 0 and info.value.path == path


def test_a_four_joint_log_is_refused_for_a_two_joint_robot(tmp_path):
    t, q, _dq, tau = motion(4)
    path = write_log_arrays(tmp_path / "four.csv", t, q, tau)
    with pytest.raises(LogError, match=r"joints that a 2-joint robot does not have: 'q3_rad'"):
        read_log(path)
    with pytest.raises(LogError, match=r"'tau4_Nm' \(the log of a 4-joint robot\?\)"):
        read_log(path, n_joints=3)


def test_some_rates_of_many_joints_are_refused(tmp_path):
    t, q, dq, tau = motion(3)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if h != "dq3_rad_s"]
    path.write_text("\n".join(",".join(ln.split(",")[i] for i in keep) for ln in lines) + "\n")
    with pytest.raises(LogError, match=r"'dq3_rad_s' is missing.*all 3 joint rates or none"):
        read_log(path, n_joints=3)


# --- prismatic joints --------------------------------------------------------------------


def test_prismatic_units_name_the_columns(tmp_path):
    units = ("rad", "m", "rad")
    t, q, dq, tau = motion(3)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq, joint_units=units)
    assert path.read_text().splitlines()[0] == (
        "t_s,q1_rad,q2_m,q3_rad,dq1_rad_s,dq2_m_s,dq3_rad_s,tau1_Nm,tau2_N,tau3_Nm"
    )
    log = read_log(path, joint_units=units)
    assert log.joint_types == ("revolute", "prismatic", "revolute")
    np.testing.assert_array_equal(log.q, q)
    assert any("dq2_m_s" in n for n in log.notes)


def test_a_prismatic_joint_logged_in_radians_is_refused_with_a_hint(tmp_path):
    t, q, _dq, tau = motion(3)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau)  # every joint in rad
    with pytest.raises(LogError) as info:
        read_log(path, joint_units=("rad", "m", "rad"))
    msg = str(info.value)
    assert "column 'q2_m' [m] is missing" in msg and "did you mean 'q2_rad'?" in msg
    assert "joint 2 is prismatic: its coordinate is a displacement in m" in msg


def test_degrees_convert_only_the_angles(tmp_path):
    units = ("rad", "m")
    t, q, dq, tau = motion(2)
    q_deg, dq_deg = q.copy(), dq.copy()
    q_deg[:, 0], dq_deg[:, 0] = np.degrees(q[:, 0]), np.degrees(dq[:, 0])
    path = write_log_arrays(tmp_path / "log.csv", t, q_deg, tau, dq_deg, joint_units=units)
    log = read_log(path, joint_units=units, angles="deg")
    rtol = 4 * EPS  # one multiplication by π/180 after a 17-digit round trip
    np.testing.assert_allclose(log.q[:, 0], q[:, 0], rtol=rtol)
    np.testing.assert_array_equal(log.q[:, 1], q[:, 1])
    assert any("prismatic joints' columns (q2_m) are in m" in n for n in log.notes)


def test_millimetres_are_suspected(tmp_path):
    t, q, _dq, tau = motion(1)
    q_mm = 1000.0 * (q + 0.5)  # −0.7 … −0.3 m logged in mm
    path = write_log_arrays(tmp_path / "mm.csv", t, q_mm, tau, joint_units=("m",))
    log = read_quiet(path, joint_units=("m",))
    assert any("in millimetres? × 0.001" in w for w in log.warnings)


# --- payload-link flags ------------------------------------------------------------------


def flags(n: int, links: int, rng: np.random.Generator) -> np.ndarray:
    """Random digging intervals (runs of 100 rows) per link."""
    runs = rng.integers(0, 2, size=(math.ceil(n / 100), links)).astype(bool)
    return np.repeat(runs, 100, axis=0)[:n]


def test_per_link_flags_round_trip(tmp_path, full_robot):
    rng = np.random.default_rng(SEED)
    t, q, dq, tau = motion(4)
    f = flags(ROWS, 2, rng)
    links = full_robot.payload_links
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq, excavating=f, payload_links=links)
    header = path.read_text().splitlines()[0]
    assert header.endswith(",excavating_front_regolith,excavating_rear_regolith")
    log = read_log(path, full_robot)
    assert log.excavating is not None and log.excavating.dtype == bool
    np.testing.assert_array_equal(log.excavating, f)
    np.testing.assert_array_equal(log.excavating_of("rear_regolith"), f[:, 1])


def test_one_flag_column_applies_to_every_link(tmp_path, full_robot):
    rng = np.random.default_rng(SEED)
    t, q, dq, tau = motion(4)
    f = flags(ROWS, 1, rng)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq, excavating=f[:, 0])
    assert path.read_text().splitlines()[0].endswith(",excavating")
    log = read_log(path, full_robot)
    assert log.excavating is not None and log.excavating.shape == (ROWS, 2)
    np.testing.assert_array_equal(log.excavating, np.repeat(f, 2, axis=1))
    without_links = read_log(path, n_joints=4)
    assert without_links.excavating is not None and without_links.excavating.shape == (ROWS, 1)


def test_flags_are_refused_when_partial_mixed_or_not_0_or_1(tmp_path, full_robot):
    t, q, dq, tau = motion(4, n=60)
    base = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq).read_text().splitlines()

    def with_columns(names, values, name):
        rows = [ln + "".join(f",{v}" for v in values(k)) for k, ln in enumerate(base[1:])]
        p = tmp_path / name
        p.write_text(base[0] + "".join(f",{n}" for n in names) + "\n" + "\n".join(rows) + "\n")
        return p

    partial = with_columns(["excavating_front_regolith"], lambda k: [0], "partial.csv")
    with pytest.raises(LogError, match=r"'excavating_rear_regolith' is missing"):
        read_log(partial, full_robot)
    both = with_columns(["excavating", "excavating_front_regolith"], lambda k: [0, 0], "b.csv")
    with pytest.raises(LogError, match=r"both the column 'excavating' and per-link flags"):
        read_log(both, full_robot)
    half = with_columns(["excavating"], lambda k: [0.5 if k == 30 else 1], "half.csv")
    with pytest.raises(LogError, match=r"'excavating', data row 31 \(line 32\) is 0.5") as info:
        read_log(half, full_robot)
    assert info.value.column == "excavating" and info.value.row == 31
    stranger = with_columns(["excavating_bucket"], lambda k: [0], "stranger.csv")
    log = read_quiet(stranger, full_robot)
    assert log.excavating is None
    assert any("'excavating_bucket' is not the flag of a payload link" in w for w in log.warnings)


def test_flags_are_held_through_resampling(tmp_path):
    rng = np.random.default_rng(SEED)
    n = ROWS
    t = np.cumsum(np.concatenate([[0.0], H * (1 + rng.uniform(-0.3, 0.3, n - 1))]))
    _, q, dq, tau = motion(2, n)
    f = flags(n, 1, rng)[:, 0]
    path = write_log_arrays(tmp_path / "jitter.csv", t, q, tau, dq, excavating=f)
    log = read_quiet(path)
    assert log.resampled and log.excavating is not None
    held = f[np.searchsorted(t, log.t, side="right") - 1]  # the last row at or before
    np.testing.assert_array_equal(log.excavating[:, 0], held)


# --- continuous joints -------------------------------------------------------------------


def test_a_wrapped_continuous_angle_is_unwrapped(tmp_path):
    n = 5000  # 5 s at 3 rad/s: 15 rad, more than 1.5 turns (no degrees warning for it)
    t = H * np.arange(n)
    q = np.column_stack([0.3 * np.sin(t), 3.0 * t + 0.2 * np.sin(t)])
    dq = np.column_stack([0.3 * np.cos(t), 3.0 + 0.2 * np.cos(t)])
    wrapped = q.copy()
    wrapped[:, 1] = np.angle(np.exp(1j * q[:, 1]))  # (−π, π]
    tau = np.ones_like(q)
    path = write_log_arrays(tmp_path / "wrapped.csv", t, wrapped, tau)
    log = read_log(path, joint_types=("revolute", "continuous"))
    qmax = float(np.max(np.abs(q[:, 1])))
    atol = 8 * EPS * qmax  # the wrap's rounding in np.angle and a multiple of 2π added back
    np.testing.assert_allclose(log.q[:, 1], q[:, 1], atol=atol)
    m = SG_WINDOW // 2
    sg_atol = savgol_atol(np.array([1.0]), 0.3, qmax)  # both joints: sines of ω = 1, A ≤ 0.3
    np.testing.assert_allclose(log.dq[m:-m], dq[m:-m], atol=sg_atol)
    assert log.warnings == ()
    wraps = int(np.count_nonzero(np.abs(np.diff(wrapped[:, 1])) > math.pi))
    assert any(f"continuous joint) jumps by more than π {wraps} time(s)" in x for x in log.notes)
    as_revolute = read_quiet(path)  # without the joint type the jumps are outliers
    assert as_revolute.n_samples < n


# --- gzip ----------------------------------------------------------------------------------


def test_gzip_round_trip_equals_the_plain_file(tmp_path):
    t, q, dq, tau = motion(3)
    plain = read_log(write_log_arrays(tmp_path / "log.csv", t, q, tau, dq), n_joints=3)
    gz = write_log_arrays(tmp_path / "log.csv.gz", t, q, tau, dq)
    assert gz.read_bytes()[:2] == log_file.GZIP_MAGIC
    packed = read_log(gz, n_joints=3)
    for name in ("t", "q", "dq", "tau"):
        np.testing.assert_array_equal(getattr(packed, name), getattr(plain, name))
    assert packed.notes == plain.notes
    misnamed = tmp_path / "really_gzip.csv"  # recognised by its bytes, not its name
    misnamed.write_bytes(gz.read_bytes())
    np.testing.assert_array_equal(read_log(misnamed, n_joints=3).q, plain.q)


def test_a_truncated_gzip_file_is_refused(tmp_path):
    t, q, dq, tau = motion(3, n=20000)
    data = write_log_arrays(tmp_path / "log.csv.gz", t, q, tau, dq).read_bytes()
    cut = tmp_path / "cut.csv.gz"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError, match="gzip file that cannot be decompressed"):
        read_log(cut, n_joints=3)


def test_gzip_line_numbers_in_messages(tmp_path):
    t, q, _dq, tau = motion(2, n=100)
    text = write_log_arrays(tmp_path / "a.csv", t, q, tau).read_text().splitlines()
    text.insert(3, "# a comment")
    cells = text[50].split(",")
    text[50] = ",".join([cells[0], "abc", *cells[2:]])
    p = tmp_path / "bad.csv.gz"
    p.write_bytes(gzip.compress(("\n".join(text) + "\n").encode()))
    with pytest.raises(LogError, match=r"column 'q1_rad', data row 49 \(line 51\)"):
        read_log(p)


# --- the streaming reader -----------------------------------------------------------------


def test_streaming_in_small_blocks_equals_one_block(tmp_path, monkeypatch):
    """The same file read in one block and in blocks of 1 kB (a few rows each, lines cut at
    block ends, comments and blank lines inside), with outliers and gaps to clean."""
    rng = np.random.default_rng(SEED)
    t, q, _, tau = motion(3, n=3000)
    t[1500:] += 0.5  # a gap
    tau[700, 1] += 500.0  # an outlier
    q = q + rng.normal(0.0, 1e-6, q.shape)
    lines = write_log_arrays(tmp_path / "a.csv", t, q, tau).read_text().splitlines()
    spike = lines[701]  # data row 701
    for k in (900, 400, 10):
        lines.insert(k, "# a comment" if k != 400 else "   ")
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")
    whole = read_quiet(path, n_joints=3)
    monkeypatch.setattr(log_file, "BLOCK_BYTES", 1000)
    streamed = read_quiet(path, n_joints=3)
    for name in ("t", "q", "dq", "tau"):
        np.testing.assert_array_equal(getattr(streamed, name), getattr(whole, name))
    assert streamed.segments == whole.segments and len(whole.segments) >= 2
    assert streamed.notes == whole.notes and streamed.warnings == whole.warnings
    line = lines.index(spike) + 1
    assert any(f"data rows 701 (line {line})" in w for w in whole.warnings)


def test_a_bad_cell_in_a_later_block_is_named(tmp_path, monkeypatch):
    t, q, dq, tau = motion(2, n=3000)
    lines = write_log_arrays(tmp_path / "a.csv", t, q, tau, dq).read_text().splitlines()
    cells = lines[2500].split(",")
    cells[5] = "1,5"  # a decimal comma: one field too many
    lines[2500] = ",".join(cells)
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")
    monkeypatch.setattr(log_file, "BLOCK_BYTES", 4096)
    with pytest.raises(LogError, match=r"data row 2500 \(line 2501\) has 8 fields.*decimal"):
        read_log(path)


@pytest.mark.parametrize(
    ("cell", "what"), [("1_000", "is '1_000', not a number"), ("", "is empty")]
)
def test_cells_numpy_cannot_read_are_named_in_any_block(tmp_path, monkeypatch, cell, what):
    t, q, dq, tau = motion(2, n=3000)
    lines = write_log_arrays(tmp_path / "a.csv", t, q, tau, dq).read_text().splitlines()
    cells = lines[2200].split(",")
    cells[2] = cell
    lines[2200] = ",".join(cells)
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")
    monkeypatch.setattr(log_file, "BLOCK_BYTES", 4096)
    with pytest.raises(LogError, match=r"column 'q2_rad', data row 2200 \(line 2201\)") as info:
        read_log(path)
    assert what in str(info.value) and info.value.value == cell


def test_a_non_utf8_byte_in_a_later_block_names_its_line(tmp_path, monkeypatch):
    t, q, dq, tau = motion(2, n=3000)
    text = write_log_arrays(tmp_path / "a.csv", t, q, tau, dq).read_bytes().split(b"\n")
    text[1500] += b",\xe9"  # latin-1 é
    path = tmp_path / "log.csv"
    path.write_bytes(b"\n".join(text))
    monkeypatch.setattr(log_file, "BLOCK_BYTES", 4096)
    with pytest.raises(LogError, match=r"is not UTF-8 text \(line 1501:"):
        read_log(path)


def test_large_files_show_progress_on_stderr(tmp_path, monkeypatch, capsys):
    t, q, dq, tau = motion(2)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq)
    monkeypatch.setattr(log_file, "PROGRESS_MIN_BYTES", 1000)
    read_log(path)
    assert "reading log.csv" in capsys.readouterr().err
    read_log(path, progress=False)
    assert "reading" not in capsys.readouterr().err


def test_whitespace_lines_and_text_in_ignored_columns(tmp_path):
    t, q, _, tau = motion(2, n=60)
    rows = [",".join(repr(float(v)) for v in (t[k], *q[k], *tau[k])) + f",x{k}" for k in range(60)]
    rows.insert(20, "  \t ")
    path = tmp_path / "log.csv"
    path.write_text("t_s,q1_rad,q2_rad,tau1_Nm,tau2_Nm,mode\n" + "\n".join(rows) + "\n")
    log = read_log(path)
    np.testing.assert_array_equal(log.q, q)
    assert any("text cells in ignored columns" in n for n in log.notes)


# --- writing --------------------------------------------------------------------------------


class _Run:
    """What write_log needs of a simulation of a robot with a prismatic joint."""

    def __init__(self, n: int, rng: np.random.Generator) -> None:
        self.t, self.q_meas, self.dq_meas, self.tau_meas = motion(2, n)
        self.excavating = flags(n, 2, rng)
        self.robot = type("R", (), {"joint_units": ("rad", "m"), "payload_links": ("a", "b")})


def test_write_log_shifts_the_torque_and_names_units_and_links(tmp_path):
    run = _Run(500, np.random.default_rng(SEED))
    path = write_log(run, tmp_path / "run.csv.gz")
    log = read_log(path, joint_units=("rad", "m"), payload_links=("a", "b"))
    np.testing.assert_array_equal(log.tau, run.tau_meas[1:])
    np.testing.assert_array_equal(log.q, run.q_meas[:-1])
    np.testing.assert_array_equal(log.excavating, run.excavating[:-1])


def test_writes_are_atomic(tmp_path):
    t, q, dq, tau = motion(2, n=50)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq)
    before = path.read_bytes()
    with pytest.raises(ValueError, match="tau has shape"):
        write_log_arrays(path, t, q, tau[:-1], dq)
    assert path.read_bytes() == before and sorted(tmp_path.iterdir()) == [path]


def test_write_refuses_flags_without_link_names(tmp_path):
    t, q, _dq, tau = motion(2, n=50)
    with pytest.raises(ValueError, match="give one name per column"):
        write_log_arrays(tmp_path / "x.csv", t, q, tau, excavating=np.zeros((50, 2)))


# --- the torque scale, from numbers -----------------------------------------------------------


def test_torque_scale_against_effort_limits_and_gravity():
    rng = np.random.default_rng(SEED)
    limits = np.array([80.0, 80.0, 2000.0])
    G = np.column_stack(
        [30 + rng.normal(0, 1, 500), 3 + rng.normal(0, 1, 500), np.full(500, 900.0)]
    )
    tau = G + rng.normal(0.0, 1.0, G.shape)
    units = ("rad", "rad", "m")
    check_torque_scale(tau, limits, G, joint_units=units)
    with pytest.raises(LogError, match=r"tau1_Nm.*effort limit 80 N·m.*in mN·m\? ÷ 1000 gives"):
        check_torque_scale(1000 * tau, limits, joint_units=units, path=Path("x.csv"))
    with pytest.raises(LogError, match=r"'tau3_N'.*gravity force.*in kN\? × 1000 gives N"):
        check_torque_scale(tau / 1000, limits, G, joint_units=units)


def test_log_columns_reject_inconsistent_descriptions(full_robot):
    with pytest.raises(ValueError, match="n_joints = 2 but the robot has 4"):
        log_columns(full_robot, n_joints=2)
    with pytest.raises(ValueError, match="must be 'rad' or 'm'"):
        log_columns(joint_units=("rad", "deg"))
    with pytest.raises(ValueError, match="joint types"):
        LogColumns(("revolute", "ball"))


# --- inputs that are not files, output modes and write errors --------------------------------


def _not_files(tmp_path: Path) -> list[tuple[Path, str]]:
    """A folder, a FIFO, a socket and a device, with what the refusal calls each."""
    import socket

    folder, fifo, sock_path = tmp_path / "dir.csv", tmp_path / "fifo.csv", tmp_path / "s.csv"
    folder.mkdir()
    os.mkfifo(fifo)
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    found = [(folder, "is a folder"), (fifo, "is a FIFO"), (sock_path, "is a socket")]
    return found + [(Path("/dev/zero"), "is a device")] * Path("/dev/zero").exists()


def test_inputs_that_are_not_regular_files_are_refused_before_reading(tmp_path):
    signal.signal(signal.SIGALRM, lambda *_: pytest.fail("read_log blocked on a non-file"))
    signal.alarm(20)  # opening the FIFO would block; reading /dev/zero would never end
    try:
        for path, what in _not_files(tmp_path):
            with pytest.raises(LogError) as err:
                read_log(path)
            text = str(err.value)
            assert text.startswith(f"{path}: {what}") and "\n" not in text, text
            assert err.value.path == path
    finally:
        signal.alarm(0)


def test_the_progress_bar_shows_the_total(tmp_path, monkeypatch, capsys):
    t, q, dq, tau = motion(2)
    for name in ("log.csv", "log.csv.gz"):
        path = write_log_arrays(tmp_path / name, t, q, tau, dq)
        monkeypatch.setattr(log_file, "PROGRESS_MIN_BYTES", 100)
        read_log(path)
        assert re.search(rf"reading {re.escape(name)}: +\d+%\|", capsys.readouterr().err)


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_outputs_get_the_mode_of_a_new_file(tmp_path, umask):
    t, q, dq, tau = motion(2, n=50)
    old = os.umask(umask)
    try:
        written = [
            write_log_arrays(tmp_path / "log.csv", t, q, tau, dq),
            write_log_arrays(tmp_path / "log.csv.gz", t, q, tau),
        ]
        write_json(tmp_path / "a.json", {"x": 1.0})
        write_csv(tmp_path / "a.csv", ["t_s"], t[:, None])
        plain = tmp_path / "plain"
        plain.write_text("")
    finally:
        os.umask(old)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (*written, tmp_path / "a.json")}
    modes["a.csv"] = stat.S_IMODE((tmp_path / "a.csv").stat().st_mode)
    assert set(modes.values()) == {stat.S_IMODE(plain.stat().st_mode)} == {0o666 & ~umask}


def _unchanged_after(path: Path, write) -> RassorError:  # type: ignore[no-untyped-def]
    """The error of ``write()``; the target and its folder are as they were."""
    before = sorted(path.parent.iterdir()), path.read_bytes()
    with pytest.raises(RassorError) as err:
        write()
    assert (sorted(path.parent.iterdir()), path.read_bytes()) == before
    return err.value


@pytest.mark.parametrize(
    ("code", "advice"),
    [(errno.ENOSPC, "disk is full"), (errno.EBUSY, "busy"), (errno.EROFS, "read-only")],
)
def test_a_failed_rename_is_one_line_and_leaves_nothing(tmp_path, monkeypatch, code, advice):
    t, q, dq, tau = motion(2, n=50)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq)

    def refuse(src, dst):  # type: ignore[no-untyped-def]
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(os, "replace", refuse)
    for write in (
        lambda: write_log_arrays(path, t, q, tau),
        lambda: write_json(path, {"x": 1}),
    ):
        exc = _unchanged_after(path, write)
        assert str(exc).startswith(f"{path}: cannot be written ({os.strerror(code)}); ")
        assert advice in str(exc) and "\n" not in str(exc)
        assert isinstance(exc.__cause__, OSError) and exc.__cause__.errno == code


def test_a_file_size_limit_is_one_line_and_leaves_nothing(tmp_path):
    import resource

    t, q, dq, tau = motion(2, n=2000)
    path = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (20000, hard))  # Python ignores SIGXFSZ
    try:
        exc = _unchanged_after(path, lambda: write_log_arrays(path, t, q, tau, dq))
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert str(exc).startswith(f"{path}: cannot be written (File too large); the file-size")


@pytest.mark.parametrize("folder", ["/proc", "/sys"])
def test_writing_under_proc_or_sys_is_one_line(folder):
    if not Path(folder).is_dir():
        pytest.skip(f"no {folder}")
    path = Path(folder) / "rassor-pin-test.json"
    with pytest.raises(RassorError, match=rf"^{path}: cannot be written \(") as err:
        write_json(path, {"x": 1})
    assert "\n" not in str(err.value) and not path.exists()


@pytest.mark.parametrize("where", ["header", "data"])
def test_a_line_without_end_is_refused_not_held_in_memory(tmp_path, where):
    path = tmp_path / "log.csv"
    head = b"" if where == "header" else b"t_s,q1_rad,q2_rad,tau1_Nm,tau2_Nm\n0,1,2,3,4\n"
    path.write_bytes(head + b"7" * (6 * log_file.MAX_LINE_BYTES))
    line = 1 if where == "header" else 3
    with pytest.raises(LogError, match=rf"line {line} is longer than {log_file.MAX_LINE_BYTES}"):
        read_log(path)
