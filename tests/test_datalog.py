"""The log format: writing a simulation, reading it back, and every kind of bad log."""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.exceptions import LogError
from rassor_pin.io.log_format import COLUMNS, LogWarning
from rassor_pin.io.log_reading import read_log
from rassor_pin.io.log_writing import write_log, write_log_arrays
from rassor_pin.sim.simulation import simulate

H = 1e-3
"""Sample period of the synthetic logs [s]."""
N = 2000
"""Rows of the synthetic logs (2 s)."""
RTOL_INTERP = 1e-6
"""Linear interpolation of a slow sinusoid (ω ≤ 1.3 rad/s) onto a grid shifted by < h:
error ≲ q̈ h² / 8 ≈ 1e-7 rad, relative to the signal ~1e-6."""
ATOL_SAVGOL = 1e-6
"""Savitzky–Golay q̇ (cubic, 51 samples) of a noise-free sinusoid ω ≤ 1.3 rad/s [rad/s]."""


def motion(n: int = N, h: float = H, t0: float = 0.0):
    """A smooth synthetic motion: t [s], q [rad], dq [rad/s], tau [N·m]."""
    t = t0 + h * np.arange(n)
    q = np.column_stack([1.0 + 0.1 * np.cos(t), -2.5 + 0.2 * np.sin(1.3 * t)])
    dq = np.column_stack([-0.1 * np.sin(t), 0.26 * np.cos(1.3 * t)])
    tau = np.column_stack([6.0 + np.sin(3 * t), 0.5 * np.cos(2 * t)])
    return t, q, dq, tau


def csv_text(header: str, rows) -> str:
    return header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n"


def good_rows(n: int = 60):
    t, q, _dq, tau = motion(n)
    return [[t[k], q[k, 0], q[k, 1], tau[k, 0], tau[k, 1]] for k in range(n)]


HEADER5 = "t_s,q1_rad,q2_rad,tau1_Nm,tau2_Nm"


@pytest.fixture
def write(tmp_path: Path):
    def _write(text: str, name: str = "log.csv", encoding: str = "utf-8") -> Path:
        p = tmp_path / name
        p.write_bytes(text.encode(encoding))
        return p

    return _write


@pytest.fixture(scope="module")
def short_run(robot=None):
    from rassor_pin.model.loading import load_model

    return simulate(load_model(with_geometry=False), paper_trajectory(), duration=0.5)


def read_quiet(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        return read_log(path, **kw)


# --- writing a simulation and reading it back --------------------------------------------


def test_write_log_format_and_torque_shift(short_run, tmp_path):
    path = write_log(short_run, tmp_path / "log.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == ",".join(COLUMNS)
    n = len(short_run.t)
    assert len(lines) == 1 + (n - 1)  # the last sample has no torque after it
    log = read_log(path)
    assert log.velocity_source == "log" and not log.resampled and log.warnings == ()
    assert log.segments == ((0, n - 1),)
    assert log.dt == pytest.approx(short_run.t[1] - short_run.t[0], rel=1e-12)
    # bit-exact round trip (17 significant digits) and the zero-order-hold shift
    np.testing.assert_array_equal(log.t, short_run.t[:-1])
    np.testing.assert_array_equal(log.q, short_run.q_meas[:-1])
    np.testing.assert_array_equal(log.dq, short_run.dq_meas[:-1])
    np.testing.assert_array_equal(log.tau, short_run.tau_meas[1:])
    np.testing.assert_array_equal(log.tau[:-1], short_run.tau[:-2])  # perfect sensors


def test_write_log_without_rates_estimates_them(short_run, tmp_path):
    path = write_log(short_run, tmp_path / "log.csv", velocity=False)
    assert path.read_text().splitlines()[0] == "t_s,q1_rad,q2_rad,tau1_Nm,tau2_Nm"
    log = read_quiet(path)
    assert log.velocity_source == "savgol"
    assert any("Savitzky–Golay" in n and "deriv=1" in n for n in log.notes)


def test_savgol_rates_of_a_smooth_motion(write):
    t, q, dq, tau = motion()
    p = write_log_arrays(write("", "x.csv"), t, q, tau)
    log = read_log(p)
    assert log.velocity_source == "savgol"
    np.testing.assert_allclose(log.dq, dq, atol=ATOL_SAVGOL)
    assert log.n_samples == N  # nothing cut on a smooth motion


def test_columns_in_any_order_comments_bom_and_extra_columns(write):
    rows = good_rows()
    text = "# a comment\n\n" + csv_text(
        "tau2_Nm,current_A,q2_rad,t_s,tau1_Nm,q1_rad",
        [[r[4], 1.0, r[2], r[0], r[3], r[1]] for r in rows],
    )
    p = write("\ufeff" + text)
    log = read_log(p)
    np.testing.assert_allclose(log.q[:, 0], [r[1] for r in rows])
    np.testing.assert_allclose(log.tau[:, 1], [r[4] for r in rows])
    assert any("ignored columns" in n and "current_A" in n for n in log.notes)


def test_text_in_an_ignored_column_is_fine(write):
    rows = good_rows()
    p = write(
        csv_text(HEADER5 + ",mode", [[*r, "dig" if k % 2 else "lift"] for k, r in enumerate(rows)])
    )
    log = read_log(p)
    assert log.n_samples == len(rows)
    assert any("text cells in ignored columns" in n for n in log.notes)


def test_reading_never_modifies_the_file(write):
    rows = good_rows()
    rows[5][0] = rows[4][0]  # a duplicated stamp with other values: an error
    p = write(csv_text(HEADER5, rows))
    before = (p.read_bytes(), os.stat(p).st_mtime_ns)
    with pytest.raises(LogError):
        read_log(p)
    p2 = write(csv_text(HEADER5, good_rows()), "ok.csv")
    before2 = (p2.read_bytes(), os.stat(p2).st_mtime_ns)
    read_log(p2)
    assert (p.read_bytes(), os.stat(p).st_mtime_ns) == before
    assert (p2.read_bytes(), os.stat(p2).st_mtime_ns) == before2


# --- bad logs: errors -------------------------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    ("header", "missing", "suggestion"),
    [
        ("time_s,q1_rad,q2_rad,tau1_Nm,tau2_Nm", "t_s", "time_s"),
        ("t_s,q1_deg,q2_rad,tau1_Nm,tau2_Nm", "q1_rad", "q1_deg"),
        ("t_s,q1_rad,q2_rad,tau1_Nm,Tau2_nm", "tau2_Nm", "Tau2_nm"),
        ("t_s,q1_rad,q2_rad,tau1_Nm", "tau2_Nm", None),
    ],
)
def test_missing_or_misnamed_column(write, header, missing, suggestion):
    n = len(header.split(","))
    p = write(csv_text(header, [r[:n] for r in good_rows()]))
    with pytest.raises(LogError, match=f"column '{missing}'.*missing") as info:
        read_log(p)
    assert info.value.column == missing and info.value.path == p
    if suggestion:
        assert f"did you mean '{suggestion}'" in str(info.value)
    if "deg" in header:
        assert "radians" in str(info.value) and "π/180" in str(info.value)


def test_semicolon_separated(write):
    p = write(HEADER5.replace(",", ";") + "\n0;1;2;3;4\n")
    with pytest.raises(LogError, match="semicolons"):
        read_log(p)


def test_duplicate_column_name(write):
    p = write(csv_text(HEADER5 + ",q1_rad", [[*r, 0.0] for r in good_rows()]))
    with pytest.raises(LogError, match="'q1_rad' twice"):
        read_log(p)


def test_only_one_rate_column(write):
    p = write(csv_text(HEADER5 + ",dq1_rad_s", [[*r, 0.0] for r in good_rows()]))
    with pytest.raises(LogError, match=r"'dq2_rad_s' is missing.*both joint rates or neither"):
        read_log(p)


def test_rates_required_but_absent(write):
    p = write(csv_text(HEADER5, good_rows()))
    with pytest.raises(LogError, match="no rate columns"):
        read_log(p, velocity="log")


@pytest.mark.parametrize(
    ("cell", "what"), [("abc", "is 'abc', not a number"), ("", "is empty"), ("1,5", "fields")]
)
def test_non_numeric_cell(write, cell, what):
    rows = [[str(v) for v in r] for r in good_rows()]
    rows[6][1] = cell
    p = write(csv_text(HEADER5, rows))
    with pytest.raises(LogError, match="data row 7 \\(line 8\\)") as info:
        read_log(p)
    assert what in str(info.value)
    assert info.value.row == 7
    if what != "fields":
        assert info.value.column == "q1_rad" and info.value.value == cell


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_nan_or_inf_is_an_error(write, bad):
    rows = [[str(v) for v in r] for r in good_rows()]
    rows[9][3] = bad
    p = write(csv_text(HEADER5, rows))
    with pytest.raises(LogError, match="column 'tau1_Nm', data row 10 \\(line 11\\)") as info:
        read_log(p)
    assert "nonfinite='split'" in str(info.value)
    assert info.value.column == "tau1_Nm" and info.value.row == 10


def test_nan_rows_split_the_log_on_request(write):
    rows = [[str(v) for v in r] for r in good_rows(400)]
    rows[200][2] = "nan"
    p = write(csv_text(HEADER5, rows))
    with pytest.warns(LogWarning, match="rows were removed and the log is split"):
        log = read_log(p, nonfinite="split", velocity="savgol")
    assert len(log.segments) == 2
    assert not np.any(np.isclose(log.t, float(rows[200][0])))


def test_time_going_backwards(write):
    rows = good_rows()
    rows[20][0], rows[21][0] = rows[21][0], rows[20][0]
    p = write(csv_text(HEADER5, rows))
    with pytest.raises(LogError, match="goes backwards at data row 22 \\(line 23\\)") as info:
        read_log(p)
    assert info.value.column == "t_s" and "sort the rows" in str(info.value)


def test_duplicated_stamp_with_other_values(write):
    rows = good_rows()
    rows[11][0] = rows[10][0]
    p = write(csv_text(HEADER5, rows))
    with pytest.raises(LogError, match=r"data rows 11 and 12.*same time stamp") as info:
        read_log(p)
    assert info.value.row == 12


def test_exactly_repeated_rows_are_dropped(write):
    rows = good_rows()
    rows.insert(11, list(rows[10]))
    p = write(csv_text(HEADER5, rows))
    log = read_quiet(p)
    assert log.rows_read == 61 and log.n_samples == 60
    assert any("repeated exactly" in n and "dropped" in n for n in log.notes)


def test_too_few_rows_and_empty_file(write):
    with pytest.raises(LogError, match="empty: no header"):
        read_log(write("\n# only a comment\n"))
    with pytest.raises(LogError, match="0 data row"):
        read_log(write(HEADER5 + "\n", "h.csv"))
    with pytest.raises(LogError, match="2 data row"):
        read_log(write(csv_text(HEADER5, good_rows(2)), "two.csv"))


def test_not_utf8(write):
    p = write(HEADER5 + ",q_é\n", encoding="latin-1")
    with pytest.raises(LogError, match="not UTF-8"):
        read_log(p)


def test_time_in_milliseconds(write):
    t, q, dq, tau = motion(200)
    p = write_log_arrays(write("", "ms.csv"), t * 1000.0, q, tau, dq)
    with pytest.raises(LogError, match="milliseconds"):
        read_log(p)


# --- bad logs: documented handling ------------------------------------------------------


def test_gap_longer_than_the_window_splits_the_log(write):
    t, q, dq, tau = motion(1000)
    t = t.copy()
    t[500:] += 0.5  # a 0.5 s gap (> max_gap_s = 0.2 s)
    log = read_quiet(write_log_arrays(write("", "gap.csv"), t, q, tau, dq))
    assert log.segments == ((0, 500), (500, 1000))
    assert not log.resampled
    assert any("gap(s) longer than 0.2 s" in n and "split" in n for n in log.notes)


def test_short_gaps_are_bridged_with_a_warning(write):
    t, q, dq, tau = motion(1000)
    keep = np.ones(t.size, dtype=bool)
    keep[300:320] = False  # 20 ms missing: bridged by interpolation
    p = write_log_arrays(write("", "holes.csv"), t[keep], q[keep], tau[keep], dq[keep])
    with pytest.warns(LogWarning, match="bridged by linear interpolation"):
        log = read_log(p)
    assert log.resampled and log.segments == ((0, 1000),)
    np.testing.assert_allclose(log.t, t, atol=1e-12)


def test_irregular_sampling_is_resampled_exactly_for_torque(write):
    rng = np.random.default_rng(3)
    n = 2000
    t = np.cumsum(np.concatenate([[0.0], H * (1 + rng.uniform(-0.3, 0.3, n - 1))]))
    _, q, dq, _ = motion(n)
    q = np.column_stack([1.0 + 0.1 * np.cos(t), -2.5 + 0.2 * np.sin(1.3 * t)])
    dq = np.column_stack([-0.1 * np.sin(t), 0.26 * np.cos(1.3 * t)])
    tau = rng.normal(0.0, 1.0, (n, 2))  # a zero-order hold with jumps at every row
    log = read_quiet(write_log_arrays(write("", "jitter.csv"), t, q, tau, dq))
    assert log.resampled
    assert any("irregular sampling" in n and "resampled" in n for n in log.notes)
    h = log.dt
    np.testing.assert_allclose(np.diff(log.t), h, rtol=1e-9)
    q_true = np.column_stack([1.0 + 0.1 * np.cos(log.t), -2.5 + 0.2 * np.sin(1.3 * log.t)])
    np.testing.assert_allclose(log.q, q_true, rtol=RTOL_INTERP)
    # ∫τ over the resampled grid equals the original zero-order hold's integral exactly
    T_end = log.t[-1]
    dts = np.diff(np.append(t, np.inf))
    orig = np.sum(tau * np.clip(np.minimum(t + dts, T_end) - t, 0, None)[:, None], axis=0)
    new = np.sum(log.tau[:-1] * h, axis=0)
    np.testing.assert_allclose(new, orig, rtol=1e-10, atol=1e-12)


def test_degrees_are_detected_and_converted(write):
    t, q, dq, tau = motion()
    p = write_log_arrays(write("", "deg.csv"), t, np.degrees(q), tau, np.degrees(dq))
    with pytest.warns(LogWarning, match="is it in degrees\\? Multiply by π/180"):
        log = read_log(p)
    assert any("q2_rad" in w and "1.5 turns" in w for w in log.warnings)
    with pytest.raises(LogError, match=r"degrees.*strict"):
        read_log(p, strict=True)
    converted = read_log(p, angles="deg")
    assert converted.warnings == ()
    np.testing.assert_allclose(converted.q, q, rtol=1e-12)
    assert any("converted from degrees" in n for n in converted.notes)


def test_fast_rates_warn(write):
    t, q, dq, tau = motion()
    dq_fast = dq * 1000.0  # rad/s logged as mrad/s, say
    p = write_log_arrays(write("", "fast.csv"), t, q, tau, dq_fast)
    log = read_quiet(p)
    assert any("rad/s (> 100 rad/s)" in w for w in log.warnings)


def test_rates_in_degrees_per_second_are_spotted(write):
    t, q, dq, tau = motion()
    p = write_log_arrays(write("", "degs.csv"), t, q, tau, np.degrees(dq))
    log = read_quiet(p)
    factor = [w for w in log.warnings if "× the derivative of q2_rad" in w]
    assert factor and "degrees/s" in factor[0]
    assert f"{math.degrees(1):.4g}" in factor[0]  # 57.3, to 4 digits


def test_rates_with_flipped_sign_are_spotted(write):
    t, q, dq, tau = motion()
    log = read_quiet(write_log_arrays(write("", "neg.csv"), t, q, tau, -dq))
    assert any("flipped sign" in w for w in log.warnings)


def test_misnamed_optional_column_warns(write):
    rows = good_rows()
    p = write(csv_text(HEADER5 + ",dq1_rad_sec", [[*r, 0.0] for r in rows]))
    log = read_quiet(p)
    assert any("did you mean 'dq1_rad_s'" in w for w in log.warnings)
    assert log.velocity_source == "savgol"


def test_unreliable_savgol_rates_are_cut(write):
    t, q, _dq, tau = motion(3000)
    q = q.copy()
    q[1500:, 1] += 0.05 * (t[1500:] - t[1500])  # a kink: q̇2 jumps by 0.05 rad/s
    log = read_quiet(write_log_arrays(write("", "kink.csv"), t, q, tau))
    assert len(log.segments) == 2
    cut = set(np.round(t * 1e3).astype(int)) - set(np.round(log.t * 1e3).astype(int))
    assert 1500 in cut and len(cut) < 200
    assert any("unreliable" in n for n in log.notes)


def test_a_log_at_rest_reads_without_cuts(write):
    t = np.arange(500) * H
    q = np.tile([0.5, -2.0], (t.size, 1))
    log = read_log(write_log_arrays(write("", "rest.csv"), t, q, np.ones_like(q)))
    assert log.n_samples == 500 and log.segments == ((0, 500),)
    np.testing.assert_allclose(log.dq, 0.0, atol=1e-9)
