"""ROS bags in and out: bags written by rosbags (tests/bag_factory.py: rosbag2 MCAP and sqlite3,
ROS 1) read as the same log as the same rows in CSV; broken bags refused naming the topic,
message and stamp; ``simulate --bag`` and ``estimate --out`` bags read back with rosbags."""

from __future__ import annotations

import dataclasses
import gzip
import json
import math
import shutil
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import bag_factory as bf
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from rassor_pin.cli import main
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.estimation.log import estimate_log
from rassor_pin.estimation.track import track_log
from rassor_pin.exceptions import LogError
from rassor_pin.io import bag_decoding as bd
from rassor_pin.io import bag_reading
from rassor_pin.io.bag_reading import read_bag
from rassor_pin.io.bag_writing import write_estimate_bag, write_joint_states
from rassor_pin.io.log_format import LogWarning
from rassor_pin.io.log_reading import ReadOptions, read_log
from rassor_pin.io.log_writing import write_log, write_log_arrays
from rassor_pin.model.loading import load_model
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import simulate

DURATION_S = 10.0
"""Simulated time [s]: the paper's trajectory excites θ by ~7.5 s."""
NOISY = SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01, seed=7)
"""The CSV route's noisy round trip (tests/test_estimate.py)."""
NOISY_SIGMAS = 4.0
"""A noisy estimate lies within this many of its σ of the truth (the CSV route's tolerance)."""
MASS_TOL_NOISE_FREE_KG = 1e-5
"""Noise-free, rates logged: the mass within this of the truth (the CSV route's tolerance,
measured 1.2e-6 kg)."""
RTOL_BAG_VS_CSV = 1e-12
"""The bag's and the CSV's masses: the same numbers through the same pipeline; only t differs,
rounded to whole nanoseconds in the bag (a change of the 16th digit of the mean period)."""
ATOL_T_S = 1e-9
"""The bag's t against the CSV's: stamps are whole nanoseconds."""
ORIGIN_NS = 1_700_000_000_123_456_789
"""An epoch clock, as a robot records."""
BROKEN_AT = 5
"""The message each broken bag breaks."""
SHORT = 300
"""Messages of the broken bags."""


@pytest.fixture(scope="module")
def robot():
    return load_model(with_geometry=False)


@pytest.fixture(scope="module")
def noisy_run(robot):
    return simulate(robot, paper_trajectory(), duration=DURATION_S, sensors=NOISY)


@pytest.fixture(scope="module")
def rows(noisy_run):
    """The CSV log's rows of the noisy run (t, q, q̇, τ held over each period)."""
    r, n = noisy_run, len(noisy_run.t)
    return r.t[: n - 1], r.q_meas[: n - 1], r.dq_meas[: n - 1], r.tau_meas[1:n]


@pytest.fixture(scope="module")
def csv_log(noisy_run, robot, tmp_path_factory):
    path = write_log(noisy_run, tmp_path_factory.mktemp("csv") / "log.csv")
    return read_log(path, robot, progress=False)


def same_log(bag, csv):
    assert bag.n_samples == csv.n_samples and bag.segments == csv.segments
    np.testing.assert_allclose(bag.t, csv.t, rtol=0, atol=ATOL_T_S)
    for name in ("q", "dq", "tau"):
        np.testing.assert_array_equal(getattr(bag, name), getattr(csv, name), err_msg=name)
    assert bag.dt == pytest.approx(csv.dt, rel=RTOL_BAG_VS_CSV)


# --- the same data as a bag and as CSV ----------------------------------------------------------


@pytest.mark.parametrize("storage", bf.STORAGES)
def test_a_bag_is_the_same_log_as_its_csv(storage, robot, rows, csv_log, noisy_run, tmp_path):
    """Extra joints (wheels) and names shuffled in every message, on an epoch clock."""
    t, q, dq, tau = rows
    path = bf.joint_state_bag(
        bf.bag_path(tmp_path, "run", storage),
        storage,
        t,
        q,
        tau,
        dq,
        joints=robot.joint_names,
        extra=("wheel_left", "wheel_right"),
        shuffle=np.random.default_rng(3),
        origin_ns=ORIGIN_NS,
    )
    log = read_bag(path, robot, progress=False)
    same_log(log, csv_log)
    assert log.origin_ns == ORIGIN_NS and log.ignored_joints == ("wheel_left", "wheel_right")
    assert any("wheel_left" in n for n in log.notes)
    m_bag = estimate_log(log, robot, run_icl=False).mass
    m_csv = estimate_log(csv_log, robot, run_icl=False).mass
    assert m_bag.kg == pytest.approx(m_csv.kg, rel=RTOL_BAG_VS_CSV)
    truth = robot.payload("regolith").mass
    assert abs(m_bag.kg - truth) < NOISY_SIGMAS * m_bag.std_kg, (m_bag, truth)


def test_irregular_and_repeated_stamps_are_handled_as_in_csv(robot, rows, tmp_path):
    """Stamps jittered by up to 30 % of the period and one message repeated exactly: the bag
    and a CSV of the same rows give the same resampled log and the same mass."""
    t, q, dq, tau = rows
    rng = np.random.default_rng(11)
    stamps = ORIGIN_NS + np.round((t + rng.uniform(-3e-4, 3e-4, t.size)) * 1e9).astype(np.int64)
    dup = 1234
    pick = np.insert(np.arange(t.size), dup, dup)
    stamps, q, dq, tau = stamps[pick], q[pick], dq[pick], tau[pick]
    path = bf.joint_state_bag(
        tmp_path / "jitter", "mcap", t[pick], q, tau, dq, joints=robot.joint_names, stamp_ns=stamps
    )
    csv = write_log_arrays(tmp_path / "jitter.csv", (stamps - stamps[0]) * 1e-9, q, tau, dq)
    log, ref = read_bag(path, robot, progress=False), read_log(csv, robot, progress=False)
    same_log(log, ref)
    assert log.resampled and any("repeated exactly" in n and "message" in n for n in log.notes)
    m_bag = estimate_log(log, robot, run_icl=False).mass.kg
    assert m_bag == pytest.approx(estimate_log(ref, robot, run_icl=False).mass.kg, rel=1e-12)


def test_zero_stamps_use_the_receive_time(robot, rows, csv_log, tmp_path):
    t, q, dq, tau = rows
    recv = ORIGIN_NS + np.round(t * 1e9).astype(np.int64)
    path = bf.joint_state_bag(
        tmp_path / "zero",
        "mcap",
        t,
        q,
        tau,
        dq,
        joints=robot.joint_names,
        stamp_ns=np.zeros(t.size, np.int64),
        recv_ns=recv,
    )
    log = read_bag(path, robot, progress=False)
    same_log(log, csv_log)
    assert log.origin_ns == ORIGIN_NS
    assert any("zero in every message" in n and "receive" in n for n in log.notes)


def test_measured_efforts_are_the_next_periods_torque(robot, noisy_run, csv_log, tmp_path):
    """effort='measured': effort[k] is the torque of the period before stamp k (the
    simulation's tau_meas[k]); read so, the bag is the CSV log."""
    r = noisy_run
    path = bf.joint_state_bag(
        tmp_path / "measured.bag",
        "ros1",
        r.t,
        r.q_meas,
        r.tau_meas,
        r.dq_meas,
        joints=robot.joint_names,
    )
    log = read_bag(path, robot, effort="measured", progress=False)
    same_log(log, csv_log)
    held = read_bag(path, robot, progress=False)  # the default reads them as held: shifted
    np.testing.assert_array_equal(held.tau[1:], csv_log.tau)


@pytest.mark.parametrize("late", [0, 40])
def test_commanded_torques_from_a_controller_topic(late, robot, rows, csv_log, tmp_path):
    """Float64MultiArray commands received 0.5 ms after each state (JointState's effort
    empty): the torque over each period is the last command before the next state; states
    before the first command are dropped."""
    t, q, dq, tau = rows
    stamps = ORIGIN_NS + np.round(t * 1e9).astype(np.int64)
    cmds = [(int(s) + 500_000, bf.float_array("mcap", tau[k])) for k, s in enumerate(stamps)]
    more = [("/cmd", bf.FLOAT64_ARRAY, cmds[late:])]
    path = bf.joint_state_bag(
        tmp_path / "cmd",
        "mcap",
        t,
        q,
        None,
        dq,
        joints=robot.joint_names,
        origin_ns=ORIGIN_NS,
        more=more,
    )
    log = read_bag(path, robot, effort_topic="/cmd", progress=False)
    np.testing.assert_array_equal(log.tau, csv_log.tau[late:])
    np.testing.assert_array_equal(log.q, csv_log.q[late:])
    assert log.origin_ns == stamps[late]
    assert any("/cmd" in n for n in log.notes)
    assert not late or any(
        f"{late} joint state(s) before the first command" in n for n in log.notes
    )


def test_excavation_flags_and_the_track(robot, rows, tmp_path, capsys):
    """Bool flags held from their receive time; the track of the bag equals the track of a CSV
    of the same rows (t as the bag's, to the last bit: the tracker's readings start on time
    thresholds) with the same flags."""
    t, q, dq, tau = rows
    edges = [(2.0, True), (3.0, False), (6.0, True), (6.5, False)]
    msgs = [(ORIGIN_NS + int(s * 1e9), bf.bool_msg("mcap", v)) for s, v in edges]
    path = bf.joint_state_bag(
        tmp_path / "dig",
        "mcap",
        t,
        q,
        tau,
        dq,
        joints=robot.joint_names,
        origin_ns=ORIGIN_NS,
        more=[("/excavating/regolith", bf.BOOL, msgs)],
    )
    log = read_bag(path, robot, progress=False)
    recv = t + 1e-4  # the factory's receive times
    expect = ((recv >= 2.0) & (recv < 3.0)) | ((recv >= 6.0) & (recv < 6.5))
    np.testing.assert_array_equal(log.excavating[:, 0], expect)
    csv = write_log_arrays(tmp_path / "dig.csv", log.t, q, tau, dq, excavating=expect)
    ref = read_log(csv, robot, progress=False)
    np.testing.assert_array_equal(ref.excavating, log.excavating)
    a = track_log(log, robot, excavating=log.excavating)
    b = track_log(ref, robot, excavating=ref.excavating)
    np.testing.assert_array_equal(a.kg, b.kg)
    assert a.flagged and a.changes_s == b.changes_s and len(a.changes_s[0]) == 2
    argv = ["estimate", str(path), "--track", "--excavating-topic", "regolith=/excavating/regolith"]
    assert main([*argv, "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["method"] == "excavating flags" and d["changes_s"] == list(a.changes_s[0])


@pytest.fixture(scope="module")
def dig_run(tmp_path_factory):
    """``simulate --bag`` of a short dig–haul–dump cycle (rassor_drum.urdf): 2 kg dug, 1.7 kg
    dumped."""
    import tomli_w

    folder = tmp_path_factory.mktemp("dig")
    scenario = {
        "robot": {"urdf": "rassor_drum.urdf"},
        "run": {"duration": DIG_S},
        "payload": {"schedule": [[0, 0.0], [4, 0.0], [5, 2.0], [9, 2.0], [9.5, 0.3]]},
        "excavation": {"intervals": [[4, 5], [9, 9.5]]},
    }
    (folder / "dig.toml").write_text(tomli_w.dumps(scenario))
    argv = [
        "simulate",
        "--scenario",
        str(folder / "dig.toml"),
        "--out",
        str(folder / "sim"),
        "--bag",
        "--no-figures",
        "--quiet",
    ]
    assert main(argv) == 0
    return folder / "sim"


DIG_S = 14.0
"""The dig cycle's duration [s]: a dig at 4–5 s, a dump at 9–9.5 s, 4.5 s of haul after."""


def test_simulate_bag_of_a_dig_cycle_tracks_as_its_csv(dig_run, capsys):
    msgs, types = _messages(dig_run / "run.mcap")
    assert types["/excavating/regolith"] == bf.BOOL
    flags = [(ts, m.data) for ts, m in msgs["/excavating/regolith"]]
    assert flags == [
        (0, False),
        (4 * 10**9, True),
        (5 * 10**9, False),
        (9 * 10**9, True),
        (int(9.5e9), False),
    ]
    out = {}
    for name in ("run.mcap", "log.csv"):
        argv = [
            "estimate",
            str(dig_run / name),
            "--urdf",
            "rassor_drum.urdf",
            "--track",
            "--json",
            "--quiet",
            "--out",
            str(dig_run / f"track_{name}"),
        ]
        status, text, err = run_cli(capsys, argv)
        assert status == 0, err
        out[name] = json.loads(text)
    bag, csv = out["run.mcap"], out["log.csv"]
    assert bag["method"] == csv["method"] == "excavating flags"
    assert [x["dumped_kg"] for x in bag["trips"]] == pytest.approx(
        [x["dumped_kg"] for x in csv["trips"]], rel=TRACK_RTOL
    )
    assert len(bag["trips"]) == 1 and abs(bag["trips"][0]["dumped_kg"] - 1.7) < DUMP_TOL_KG
    est, _ = _messages(dig_run / "track_run.mcap" / "estimate.mcap")
    ((ts, trip),) = est["/rassor_pin/regolith/trip"]
    assert trip.inertia.m == pytest.approx(bag["trips"][0]["dumped_kg"], rel=1e-12)
    assert ts == round(bag["trips"][0]["t_dump_s"] * 1e9)
    ((_, text),) = est["/rassor_pin/trips"]
    assert json.loads(text.data)["trip"] == bag["trips"][0]["trip"]
    readings = est["/rassor_pin/regolith/inertia"]
    assert len(readings) > 50 and readings[-1][1].inertia.m == pytest.approx(bag["m_reg_hat_kg"])


TRACK_RTOL = 1e-9
"""A track of the bag against the CSV: the same rows but t rounded to whole nanoseconds."""
DUMP_TOL_KG = 1e-3
"""Noise-free dig cycle: the dumped mass (the CSV route's tracker is within 2e-6 kg after each
change, tests/test_dig_cycle.py: a trip is a difference of two such masses, plus the haul)."""


# --- broken bags -------------------------------------------------------------------------------


def _broken(storage, case, robot, rows, folder):
    """A short bag with message BROKEN_AT broken as ``case``; the fragments its error names."""
    t, q, dq, tau = (x[:SHORT] for x in rows)
    names = list(robot.joint_names)
    stamps = ORIGIN_NS + np.round(t * 1e9).astype(np.int64)
    k = BROKEN_AT
    where = ["'/joint_states'", f"message {k} (stamp {bd.stamp_text(stamps[k])}"]

    def js(i, **kw):
        f = {"names": names, "pos": q[i], "vel": dq[i], "eff": tau[i], "stamp": stamps[i], **kw}
        return bf.joint_state(storage, f["stamp"], f["names"], f["pos"], f["vel"], f["eff"], seq=i)

    edit, topic, msgtype, fragments = {}, "/joint_states", bf.JOINT_STATE, where
    if case == "missing_joint":
        edit, fragments = (
            {"names": names[:1], "pos": q[k, :1], "vel": dq[k, :1], "eff": tau[k, :1]},
            [*where, "lacks", names[1]],
        )
    elif case == "twice":
        edit, fragments = {"names": [names[0]] * 2}, [*where, "twice"]
    elif case == "empty_effort":
        edit, fragments = {"eff": ()}, [*where, "effort is empty"]
    elif case == "unequal":
        edit, fragments = {"pos": q[k, :1]}, [*where, "position has 1 entries", "has 2"]
    elif case == "nan":
        edit, fragments = {"pos": [math.nan, q[k, 1]]}, [*where, f"position[{names[0]}] is nan"]
    elif case == "partial_velocity":
        edit, fragments = {"vel": ()}, [*where, "velocity is empty while message 0 gives"]
    elif case == "backwards":
        edit, fragments = {"stamp": stamps[k - 2]}, ["goes backwards", "message 5 (stamp"]
    elif case == "same_stamp":
        edit, fragments = (
            {"stamp": stamps[k - 1]},
            ["messages 4 (stamp", "and 5 (stamp", "same time"],
        )
    elif case == "missing_topic":
        topic, fragments = (
            "/robot/joint_states",
            ["no topic '/joint_states'", "/robot/joint_states (sensor_msgs/msg/JointState)"],
        )
    elif case == "wrong_type":
        msgtype, fragments = (
            bf.BOOL,
            ["'/joint_states' is of type std_msgs/msg/Bool", "not sensor_msgs/msg/JointState"],
        )
    elif case == "no_messages":
        fragments = ["'/joint_states' has no messages"]
    if case == "wrong_type":
        messages = [(int(s), bf.bool_msg(storage, True)) for s in stamps]
    elif case == "no_messages":
        messages = []
    else:
        messages = [
            (int(stamps[i]) + 100_000, js(i, **(edit if i == k else {}))) for i in range(SHORT)
        ]
    path = bf.write_bag(bf.bag_path(folder, case, storage), storage, [(topic, msgtype, messages)])
    return path, fragments


BROKEN = (
    "missing_joint",
    "twice",
    "empty_effort",
    "unequal",
    "nan",
    "partial_velocity",
    "backwards",
    "same_stamp",
    "missing_topic",
    "wrong_type",
    "no_messages",
)


@pytest.mark.parametrize("storage", bf.STORAGES)
@pytest.mark.parametrize("case", BROKEN)
def test_a_broken_bag_is_refused_naming_topic_message_and_stamp(
    case, storage, robot, rows, tmp_path
):
    path, fragments = _broken(storage, case, robot, rows, tmp_path)
    with pytest.raises(LogError) as err:
        read_bag(path, robot, progress=False)
    text = str(err.value)
    assert str(path) in text
    for fragment in fragments:
        assert fragment in text, f"{fragment!r} not in {text!r}"


def test_a_command_of_the_wrong_length_is_refused(robot, rows, tmp_path):
    t, q, dq, _tau = (x[:SHORT] for x in rows)
    cmds = [
        (int(ORIGIN_NS + s * 1e9) + 500_000, bf.float_array("mcap", [1.0, 2.0, 3.0])) for s in t
    ]
    path = bf.joint_state_bag(
        tmp_path / "cmd3",
        "mcap",
        t,
        q,
        None,
        dq,
        joints=robot.joint_names,
        origin_ns=ORIGIN_NS,
        more=[("/cmd", bf.FLOAT64_ARRAY, cmds)],
    )
    with pytest.raises(
        LogError, match=r"topic '/cmd', message 0 \(received at .*data has 3 entries"
    ):
        read_bag(path, robot, effort_topic="/cmd", progress=False)


def test_unreadable_files_are_refused(robot, rows, tmp_path):
    t, q, dq, tau = rows
    good = write_joint_states(tmp_path / "good.mcap", t, q, tau, dq, joints=robot.joint_names)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(LogError, match="cannot be read as a ROS bag"):
        read_bag(cut, robot, progress=False)
    text = tmp_path / "x.mcap"
    text.write_text("t_s,q1_rad\n")
    with pytest.raises(LogError, match="is not a ROS bag"):
        read_bag(text, robot, progress=False)
    renamed = tmp_path / "good.bin"
    shutil.copy(good, renamed)
    with pytest.raises(LogError, match=r"is a mcap bag; name it \*\.mcap"):
        read_bag(renamed, robot, progress=False)


def test_nonfinite_split_cuts_the_message_out(robot, rows, csv_log, tmp_path):
    t, q, dq, tau = rows
    q = q.copy()
    q[2500, 1] = math.nan
    path = bf.joint_state_bag(tmp_path / "nan", "sqlite3", t, q, tau, dq, joints=robot.joint_names)
    with pytest.warns(LogWarning) as record:
        log = read_bag(path, robot, options=ReadOptions(nonfinite="split"), progress=False)
    text = " ".join(str(w.message) for w in record)
    assert f"/joint_states position[{robot.joint_names[1]}], message 2500 (stamp" in text
    assert len(log.segments) == 2 and log.n_samples == csv_log.n_samples - 1


def test_the_progress_bar_counts_the_messages(robot, rows, tmp_path, capsys, monkeypatch):
    t, q, dq, tau = (x[:SHORT] for x in rows)
    path = write_joint_states(tmp_path / "p.mcap", t, q, tau, dq, joints=robot.joint_names)
    monkeypatch.setattr(bag_reading, "PROGRESS_MIN_MESSAGES", 0)
    read_bag(path, robot)
    assert f"/{SHORT}" in capsys.readouterr().err


# --- the decoder ---------------------------------------------------------------------------------


@pytest.mark.parametrize("storage", ["mcap", "ros1"])
def test_the_decoder_reads_what_rosbags_reads(storage):
    """Shuffled names, empty arrays, and a frame_id that changes with every message (more
    shapes than MAX_LAYOUTS: those are deserialized one by one)."""
    ts, rng = bf.store(storage), np.random.default_rng(5)
    names = ["a", "bb", "ccc"]
    msgs = []
    for k in range(3 * bd.MAX_LAYOUTS):
        perm = rng.permutation(3)
        vel = rng.normal(size=3) if k % 3 else ()
        frame = f"f{k}" if k > bd.MAX_LAYOUTS else "base"
        msgs.append(
            bf.joint_state(
                storage,
                10**9 * k + 7,
                [names[i] for i in perm],
                rng.normal(size=3),
                vel,
                rng.normal(size=3),
                frame,
                seq=k,
            )
        )
    ser = ts.serialize_ros1 if storage == "ros1" else ts.serialize_cdr
    des = ts.deserialize_ros1 if storage == "ros1" else ts.deserialize_cdr
    raws = [bytes(ser(m, bf.JOINT_STATE)) for m in msgs]
    out = bd.decode(raws, bd.JOINT_STATE, storage == "ros1", lambda r: des(r, bf.JOINT_STATE))
    seen = 0
    for d in out:
        for j, i in enumerate(d.rows.tolist()):
            m = msgs[i]
            assert d.names == tuple(m.name)
            assert d.stamp_ns[j] == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            for a, b in zip(d.arrays, (m.position, m.velocity, m.effort), strict=True):
                np.testing.assert_array_equal(a[j], b)
            seen += 1
    assert seen == len(msgs)


# --- writing, and the command line ----------------------------------------------------------------


def _messages(path):
    """{topic: [(receive ns, message)]} of a bag, read with rosbags."""
    out: dict[str, list] = {}
    with AnyReader([Path(path)]) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for conn, ts, raw in r.messages():
            out.setdefault(conn.topic, []).append((ts, r.deserialize(raw, conn.msgtype)))
    return out, types


def run_cli(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return status, out, err


def _urdf_com(robot, link):
    """The payload link's centre of mass, from the URDF's XML (not from Pinocchio)."""
    el = ET.fromstring(robot.urdf_text).find(f"./link[@name='{link}']/inertial/origin")
    return np.array([float(x) for x in el.get("xyz").split()])


def test_simulate_bag_then_estimate_it(tmp_path, capsys, robot):
    status, _, err = run_cli(
        capsys,
        [
            "simulate",
            "--duration",
            str(DURATION_S),
            "--out",
            str(tmp_path / "sim"),
            "--bag",
            "--no-figures",
            "--quiet",
        ],
    )
    assert status == 0, err
    bag, csv = tmp_path / "sim" / "run.mcap", tmp_path / "sim" / "log.csv"
    msgs, types = _messages(bag)
    assert types == {
        "/joint_states": bf.JOINT_STATE,
        "/desired_joint_states": bf.JOINT_STATE,
        "/effort_controller/commands": bf.FLOAT64_ARRAY,
    }
    n = len(msgs["/joint_states"])
    assert n == len(msgs["/desired_joint_states"]) == int(DURATION_S * 1000)
    gz = csv.with_name("log.csv.gz")
    gz.write_bytes(gzip.compress(csv.read_bytes()))
    runs = {}
    for name, argv in {
        "csv": [str(csv)],
        "gz": [str(gz)],
        "bag": [str(bag), "--out", str(tmp_path / "est")],
        "commands": [str(bag), "--effort-topic", "/effort_controller/commands"],
    }.items():
        status, out, err = run_cli(capsys, ["estimate", *argv, "--json", "--quiet", "--no-icl"])
        assert status == 0, err
        runs[name] = json.loads(out)
    assert runs["gz"]["m_reg_hat_kg"] == runs["csv"]["m_reg_hat_kg"]
    assert runs["bag"]["m_reg_hat_kg"] == pytest.approx(
        runs["csv"]["m_reg_hat_kg"], rel=RTOL_BAG_VS_CSV
    )
    assert abs(runs["commands"]["m_reg_hat_kg"] - robot.paper.m_reg) < MASS_TOL_NOISE_FREE_KG
    est, types = _messages(tmp_path / "est" / "estimate.mcap")
    assert types["/rassor_pin/regolith/inertia"] == "geometry_msgs/msg/InertiaStamped"
    ((ts, final),) = est["/rassor_pin/regolith/inertia"]
    assert final.inertia.m == pytest.approx(runs["bag"]["m_reg_hat_kg"], rel=1e-12)
    assert final.header.frame_id == "regolith"
    assert ts == final.header.stamp.sec * 10**9 + final.header.stamp.nanosec == (n - 1) * 10**6
    com = [final.inertia.com.x, final.inertia.com.y, final.inertia.com.z]
    np.testing.assert_allclose(com, _urdf_com(robot, "regolith"), rtol=0, atol=1e-12)
    ((_, std),) = est["/rassor_pin/regolith/mass_std"]
    assert std.data == pytest.approx(runs["bag"]["m_reg_std_kg"], rel=1e-12)
    hist = [ts for ts, _ in est["/rassor_pin/regolith/mass_history"]]
    assert hist == sorted(hist) and 0 < hist[0] and hist[-1] <= ts


def test_a_written_estimate_of_a_csv_log_reads_back(robot, csv_log, tmp_path):
    """On a CSV log's clock (t = 0 at its start); the inertia the URDF's scaled to the mass;
    the Cramér–Rao σ written where computed (finite) and left out where not (NaN)."""
    est = estimate_log(csv_log, robot, run_icl=False)
    m = est.payloads["regolith"]
    for crb in (math.nan, 0.5 * m.std_kg):
        with_crb = {"regolith": dataclasses.replace(m, crb_std_kg=crb)}
        path = write_estimate_bag(
            tmp_path / f"e{crb}.mcap", dataclasses.replace(est, payloads=with_crb), csv_log, robot
        )
        msgs, _ = _messages(path)
        ((ts, final),) = msgs["/rassor_pin/regolith/inertia"]
        assert final.inertia.m == m.kg and ts == round(csv_log.t[-1] * 1e9)
        written = [x.data for _, x in msgs.get("/rassor_pin/regolith/mass_crb_std", [])]
        assert written == ([crb] if math.isfinite(crb) else [])
    el = ET.fromstring(robot.urdf_text).find("./link[@name='regolith']/inertial")
    scale = m.kg / float(el.find("mass").get("value"))
    J = el.find("inertia").attrib
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        assert getattr(final.inertia, key) == pytest.approx(scale * float(J[key]), rel=1e-12)


def test_cli_errors_are_clean(tmp_path, capsys, robot, rows):
    t, q, dq, tau = rows
    csv = write_log_arrays(tmp_path / "log.csv", t, q, tau, dq)
    status, _, err = run_cli(capsys, ["estimate", str(csv), "--joint-states", "/x", "--quiet"])
    assert status == 2 and "apply to ROS bags" in err
    path, _ = _broken("mcap", "nan", robot, rows, tmp_path)
    status, _, err = run_cli(capsys, ["estimate", str(path), "--quiet"])
    assert status == 2 and "message 5" in err and "position[" in err
    argv = [
        "estimate",
        str(path),
        "--quiet",
        "--excavating-topic",
        "a=/b",
        "--excavating-topic",
        "/c",
    ]
    status, _, err = run_cli(capsys, argv)
    assert status == 2 and "LINK=TOPIC for each link" in err
    status, _, err = run_cli(capsys, ["simulate", "--bag", "--quiet"])
    assert status == 2 and "--bag needs --out" in err
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        path = write_joint_states(tmp_path / "ok.mcap", t, q, tau, dq, joints=robot.joint_names)
    status, _, err = run_cli(
        capsys,
        [
            "estimate",
            str(path),
            "--out",
            str(path.parent),
            "--quiet",
            "--no-icl",
            "--no-figures",
            "--joint-states",
            "/nope",
        ],
    )
    assert (
        status == 2
        and "no topic '/nope'" in err
        and "/joint_states (sensor_msgs/msg/JointState)" in err
    )
