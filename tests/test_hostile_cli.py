"""Hostile command lines: every bad input refused with a clean message, no file touched, on the
paper's arm, the two-drum RASSOR and the 3-joint excavator.

Each case builds its bad input in a fresh folder and runs the command line in-process from that
folder (``main(argv)``; an uncaught exception would fail the test), then checks the exit
status, that stderr has one error line naming the problem (argparse's usage lines aside) and no
traceback, and that no file in the folder changed. A robot other than the paper's is given by
a scenario file naming its URDF and an exciting trajectory (``robot.toml``), or by ``--urdf``.
A closed pipe runs ``python -m rassor_pin`` in a subprocess. docs/hostile-cli.md lists the
classes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import robot_logs as rl
import tomli_w
from robot_logs import one_line_error, refused, snapshot

from rassor_pin.cli import main
from rassor_pin.cli.common import MEMORY_PER_SAMPLE_BYTES, print_json
from rassor_pin.model.gravity import MAX_GRAVITY, MIN_GRAVITY
from rassor_pin.sim.scenario import load_scenario, run_scenario

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 300
"""Longest a subprocess here may take [s] (a refusal takes a few s: the Python start)."""
SHORT = ["--duration", "0.5", "--quiet"]
"""A simulation just long enough to be valid (Δt = 0.2 s)."""
NOISY_SENSORS = {"q_noise_std": 1e-4, "dq_noise_std": 1e-3, "tau_noise_std": 0.01, "seed": 3}
"""The [sensors] of the noisy simulate --json case."""
NOISY_RUN_S = 4.0
"""Its duration [s]."""
NOISY_SIGMAS = 3.0
"""Its final masses within this many of their σ ..."""
NOISY_MAX_STD_REL = 0.1
"""... and σ below this fraction of the mass (measured 0.5 % on the paper's arm (4 s of §V's
trajectory, not yet fully excited), 0.4 % on rassor_full, 5.7 % on the excavator (2 kg in a
bucket for 60 kg))."""

robots = pytest.mark.parametrize("name", rl.NAMES)


def scenario_data(name: str) -> dict[str, Any]:
    """A scenario of the robot: its URDF, gravity and (other than the paper's) an exciting
    trajectory."""
    s, robot = rl.ROBOTS[name], rl.robot(name)
    data: dict[str, Any] = {"robot": {"urdf": s.urdf, "gravity": s.gravity}}
    if robot.paper is None:
        data["trajectory"] = {
            k: {"offset": float(v["offset"]), "cos": [[float(x) for x in c] for c in v["cos"]]}
            for k, v in rl.trajectory(robot).to_dict().items()
        }
    return data


def write_scenario(folder: Path, name: str, extra: dict[str, Any] | None = None) -> Path:
    data = scenario_data(name)
    for section, values in (extra or {}).items():
        data.setdefault(section, {}).update(values)
    path = folder / "robot.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


def sim(*more: str) -> list[str]:
    """``simulate --scenario robot.toml`` with more arguments."""
    return ["simulate", "--scenario", "robot.toml", *more]


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh folder, the working directory of the command."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(scope="module")
def saved_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Per robot, a folder written by ``simulate --out`` (no figures)."""
    out = {}
    for name in rl.NAMES:
        folder = tmp_path_factory.mktemp(f"saved_{name}")
        scen = write_scenario(folder, name)
        argv = ["simulate", "--scenario", str(scen), *SHORT, "--out", str(folder / "run")]
        assert main([*argv, "--no-figures"]) == 0
        out[name] = folder / "run"
    return out


# --- inputs are never written ------------------------------------------------------------------


@robots
def test_simulate_never_rewrites_its_input_scenario(capfd, here, saved_runs, name) -> None:  # type: ignore[no-untyped-def]
    (here / "run").mkdir()
    (here / "run" / "scenario.toml").write_bytes((saved_runs[name] / "scenario.toml").read_bytes())
    for force in ([], ["--force"]):
        argv = ["simulate", "--scenario", "run/scenario.toml", "--out", "run", *SHORT, *force]
        refused(capfd, here, argv, "would overwrite the input", "scenario.toml")


@robots
def test_estimate_never_writes_over_its_log(capfd, here, saved_runs, name) -> None:  # type: ignore[no-untyped-def]
    urdf = rl.urdf_args(name)
    (here / "log.csv").write_bytes((saved_runs[name] / "log.csv").read_bytes())
    refused(capfd, here, ["estimate", "log.csv", *urdf, "--out", "log.csv", "--quiet"], "log.csv")
    (here / "estimate.json").write_bytes((saved_runs[name] / "log.csv").read_bytes())
    argv = ["estimate", "estimate.json", *urdf, "--out", ".", "--force", "--quiet"]
    refused(capfd, here, argv, "would overwrite the input")


# --- existing outputs need --force ---------------------------------------------------------------


COMMANDS = [
    (sim(*SHORT, "--no-figures", "--out", "out"), "out/timeseries.csv"),
    (["estimate", "log.csv", "URDF", "--quiet", "--no-icl", "--out", "out"], "out/estimate.json"),
    (["excite", "URDF", "--fast", "--quiet", "--out", "out/x.toml"], "out/x.toml"),
    (["sweep", "--scenario", "robot.toml", "--seeds", "1", "--quiet", "--duration", "0.5",
      "--out", "out"], "out/runs.csv"),
]  # fmt: skip
"""A command writing outputs ("URDF": the robot's --urdf --gravity), and one of its files."""


def _with_urdf(argv: list[str], name: str) -> list[str]:
    return [a for x in argv for a in (rl.urdf_args(name) if x == "URDF" else [x])]


@robots
@pytest.mark.parametrize(("command", "existing"), COMMANDS)
def test_existing_outputs_are_refused_without_force(
    capfd, here, saved_runs, name, command, existing
) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    (here / "log.csv").write_bytes((saved_runs[name] / "log.csv").read_bytes())
    (here / "out").mkdir()
    (here / existing).write_text("an older result\n")
    refused(capfd, here, _with_urdf(command, name), existing.split("/")[-1], "--force")


@robots
def test_force_replaces_and_summary_comes_last(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    out = here / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}\n")
    (out / "keep.txt").write_text("not ours\n")
    assert main(sim(*SHORT, "--no-figures", "--out", "out", "--force")) == 0, capfd.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["duration_s"] == pytest.approx(0.5)
    assert summary["joints"] == list(rl.robot(name).joint_names)
    assert (out / "keep.txt").read_text() == "not ours\n"
    files = {p.name for p in out.iterdir()}
    assert files == {"summary.json", "scenario.toml", "timeseries.csv", "log.csv", "keep.txt"}
    times = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != "keep.txt"}
    assert times["summary.json"] == max(times.values())


@robots
def test_a_failed_run_leaves_no_output(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    """A run that diverges (absurd gains) fails after the checks (status 3): nothing is left in
    --out, not even the folder the command would have made."""
    write_scenario(here, name, {"gains": {"k": 1e12, "alpha": 1e12}})
    status = main(sim(*SHORT, "--out", "new"))
    err = capfd.readouterr().err
    assert status == 3 and "Traceback" not in err, err
    one_line_error(err)
    assert not (here / "new").exists()


# --- --out checked before any work ---------------------------------------------------------------


@robots
@pytest.mark.parametrize(
    ("out", "fragment"),
    [
        ("afile", "is a file, not a folder"),
        ("afile/sub", "is under afile, which is a file"),
        ("/proc/rassor-pin-out", "cannot write in /proc"),
    ],
)
def test_bad_out_is_refused_at_once(capfd, here, name, out, fragment) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    (here / "afile").write_text("x\n")
    # 2000 s would run for minutes: the refusal must come first.
    for command in (sim("--duration", "2000", "--quiet"), ["sweep", "--scenario", "robot.toml"]):
        refused(capfd, here, [*command, "--quiet", "--out", out], fragment)


# --- CLI numbers ---------------------------------------------------------------------------------


@robots
@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--rate", "0"),
        ("--rate", "-1"),
        ("--rate", "nan"),
        ("--rate", "inf"),
        ("--duration", "inf"),
        ("--duration", "0"),
        ("--duration", "-1"),
        ("--gravity", "1e300"),
        ("--gravity", "0"),
        ("--gravity", "-1"),
        ("--gravity", "nan"),
        ("--regolith-mass", "nan"),
        ("--rate", "abc"),
    ],
)
def test_simulate_numbers(capfd, here, name, flag, value) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    named = ("gravity",) if flag == "--gravity" else (flag, value)
    refused(capfd, here, sim("--quiet", flag, value), *named)


@robots
@pytest.mark.parametrize(
    "args",
    [
        ["estimate", "log.csv", "URDF", "--q-offset", "nan", "ZEROS"],
        ["estimate", "log.csv", "URDF", "--window", "inf"],
        ["excite", "URDF", "--q-offset", "ZEROS", "nan"],
        ["excite", "URDF", "--horizon", "nan"],
        ["sweep", "--scenario", "robot.toml", "--duration", "nan"],
    ],
)
def test_other_commands_numbers(capfd, here, name, args) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    zeros = ["0"] * (rl.robot(name).nv - 1)
    argv = [a for x in _with_urdf(args, name) for a in (zeros if x == "ZEROS" else [x])]
    flag = next(a for a in reversed(argv) if a.startswith("--") and a not in ("--gravity",))
    refused(capfd, here, argv, flag, "nan" if "nan" in argv else "inf")


@robots
@pytest.mark.parametrize("g", ["1e300", "nan", "inf", "0", "-1"])
def test_absurd_gravity_in_every_command(capfd, here, name, g) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    urdf = rl.urdf_args(name, gravity=False)
    commands = [sim("--quiet"), ["excite", *urdf, "--fast", "--quiet"], ["base-params", *urdf]]
    commands += [["theta", *urdf]] if name == "rassor" else []
    for command in commands:
        refused(capfd, here, [*command, "--gravity", g], "gravity")


@robots
def test_gravity_range_is_named_and_plausible(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    lo, hi = MIN_GRAVITY, MAX_GRAVITY
    assert lo <= 1.65 and 24.8 <= hi  # the Moon and Jupiter are inside
    assert lo > 0 and hi < 1e3
    write_scenario(here, name, {"robot": {"gravity": 1e300}})
    refused(capfd, here, sim("--quiet"), "robot.gravity", "1e+300")


@robots
def test_a_run_that_cannot_fit_in_memory_is_refused_up_front(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    err = refused(capfd, here, sim("--duration", "1e9", "--quiet"), "1e+12", "of memory")
    assert "TiB" in err or "PiB" in err
    write_scenario(here, name, {"run": {"duration": 1e9}})
    refused(capfd, here, sim("--quiet"), "[run] duration")


@robots
def test_memory_estimate_bounds_what_a_run_holds(tmp_path: Path, name: str) -> None:
    """The per-sample estimate is above what a result's arrays take, and within 10× of it."""
    scen = write_scenario(tmp_path, name, {"run": {"duration": 0.5}})
    result = run_scenario(load_scenario(scen))
    held = sum(v.nbytes for v in vars(result).values() if hasattr(v, "nbytes")) / result.t.size
    assert held < MEMORY_PER_SAMPLE_BYTES < 10 * held, f"{held=}"


# --- scenario files ------------------------------------------------------------------------------


def _pop(section: str, key: str):  # type: ignore[no-untyped-def]
    return lambda d: d[section].pop(key)


SCENARIO_ERRORS = [
    (lambda d: d["robot"].update(payload_links=["nope"]), "robot.payload_links", True),
    (lambda d: d["robot"].update(gravity=-1.0), "robot.gravity", True),
    (_pop("trajectory", "q1"), "trajectory.q1", False),
    (lambda d: d.update(extra={}), "extra", True),
    (lambda d: d.setdefault("gains", {}).update(kk=1.0), "gains.kk", True),
    (lambda d: d.setdefault("gains", {}).update(policy="x"), "gains.policy", True),
    (lambda d: d["trajectory"]["q2"].update(cos=[[1.0, 2.0]]), "trajectory.q2.cos[0]", False),
    (lambda d: d.setdefault("run", {}).update(substeps=0), "run.substeps", True),
    (lambda d: d.setdefault("initial", {}).update(q=[0.0]), "initial.q", True),
]
"""(change to a robot's scenario, the key the error names, applies to the paper's default
trajectory)."""


@pytest.mark.parametrize(
    ("name", "change", "key"),
    [
        pytest.param(n, change, key, id=f"{n}-{key}")
        for n in rl.NAMES
        for change, key, paper in SCENARIO_ERRORS
        if paper or n != "rassor"
    ],
)
def test_scenario_errors_name_the_key(capfd, here, name, change, key) -> None:  # type: ignore[no-untyped-def]
    data = scenario_data(name)
    change(data)
    (here / "robot.toml").write_text(tomli_w.dumps(data), encoding="utf-8")
    refused(capfd, here, sim("--quiet"), f"[{key}]")


@robots
def test_per_joint_gains_are_read(here, name) -> None:  # type: ignore[no-untyped-def]
    """[gains] k per joint and alpha replace the robot's defaults; the rest stay defaults."""
    n = rl.robot(name).nv
    k = [100.0 / (j + 1) for j in range(n)]
    default = load_scenario(write_scenario(here, name)).gains
    gains = load_scenario(write_scenario(here, name, {"gains": {"k": k, "alpha": 2.0}})).gains
    assert gains.k_vector(n).tolist() == k and gains.alpha == 2.0
    assert gains.k_icl == default.k_icl > 0 and gains.window == default.window


@robots
def test_noisy_simulate_json_is_one_object(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    """`simulate --json` prints one JSON object with each payload's figures; sensors noisy,
    masses other than the URDF's."""
    masses = {link: 2.0 for link in rl.robot(name).payload_links}
    extra = {"robot": {"payload_masses": masses}, "sensors": NOISY_SENSORS}
    write_scenario(here, name, {**extra, "run": {"duration": NOISY_RUN_S}})
    status = main(sim("--json", "--quiet"))
    out, err = capfd.readouterr()
    assert status == 0, err
    obj = json.loads(out)
    for link, m in masses.items():
        p = obj["payloads"][link]
        assert set(p) >= {"mass_true_kg", "mass_hat_kg", "mass_std_kg", "time_to_1pct_s"}
        assert p["mass_true_kg"] == m
        assert 0 < p["mass_std_kg"] < NOISY_MAX_STD_REL * m, f"{link=} {p=}"
        assert abs(p["mass_hat_kg"] - m) < NOISY_SIGMAS * p["mass_std_kg"], f"{link=} {p=}"


# --- messages that mislead -----------------------------------------------------------------------


@pytest.fixture
def odd_files(here: Path) -> Path:
    (here / "adir").mkdir()
    os.mkfifo(here / "afifo")
    return here


@robots
@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["simulate", "--scenario", "adir", "--quiet"], "a directory, not a file"),
        (["simulate", "--scenario", "afifo", "--quiet"], "a FIFO"),
        (["simulate", "--scenario", "/dev/null", "--quiet"], "a character device"),
        (["simulate", "--urdf", "adir", "--quiet"], "is a folder"),
        (["theta", "--urdf", "afifo"], "a FIFO"),
        (["base-params", "--urdf", "adir"], "is a folder"),
        (["estimate", "adir", "URDF", "--quiet"], "is a folder, not a file"),
        (["estimate", "afifo", "URDF", "--quiet"], "a FIFO"),
        (["estimate", "/dev/zero", "URDF", "--quiet"], "is a device"),
        (["sweep", "--scenario", "adir", "--quiet"], "a directory, not a file"),
    ],
)
def test_not_a_file_is_named_as_what_it_is(capfd, odd_files, name, args, fragment) -> None:  # type: ignore[no-untyped-def]
    err = refused(capfd, odd_files, _with_urdf(args, name), fragment)
    assert "no such file" not in err.lower()


def test_binary_scenario(capfd, here) -> None:  # type: ignore[no-untyped-def]
    (here / "bin.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    argv = ["simulate", "--scenario", "bin.toml", "--quiet"]
    refused(capfd, here, argv, "bin.toml", "not UTF-8")


@robots
def test_scenario_with_a_byte_order_mark_is_read(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    scen = write_scenario(here, name, {"run": {"duration": 0.5}})
    scen.write_bytes(b"\xef\xbb\xbf" + scen.read_bytes())
    before = snapshot(here)
    status = main(sim("--quiet", "--json"))
    out, err = capfd.readouterr()
    assert status == 0, err
    assert json.loads(out)["duration_s"] == pytest.approx(0.5)
    assert snapshot(here) == before


@robots
@pytest.mark.parametrize(
    ("summary", "fragment"),
    [
        (b"{not json", "not valid JSON"),
        (b"[1, 2]", "not an object"),
        (b"\xff\xfe\x00", "not UTF-8"),
        (None, "a directory, not a file"),
    ],
)
def test_view_names_a_bad_summary(capfd, here, saved_runs, name, summary, fragment) -> None:  # type: ignore[no-untyped-def]
    d = here / "run"
    d.mkdir()
    (d / "timeseries.csv").write_bytes((saved_runs[name] / "timeseries.csv").read_bytes())
    if summary is None:
        (d / "summary.json").mkdir()
    else:
        (d / "summary.json").write_bytes(summary)
    refused(capfd, here, ["view", "run", "--no-wait"], "summary.json", fragment)


def test_view_of_a_file_is_not_no_such_file(capfd, here) -> None:  # type: ignore[no-untyped-def]
    (here / "afile").write_text("x\n")
    refused(capfd, here, ["view", "afile", "--no-wait"], "afile", "is a file")


@robots
def test_no_numpy_reprs_and_no_python_keywords_in_messages(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    for args in (
        sim("--quiet", "--rate", "nan"),
        sim("--quiet", "--duration", "0.1"),
        sim("--quiet", "--out", "x", "--duration", "nan"),
    ):
        err = refused(capfd, here, args)
        assert "np.float64" not in err and "force=True" not in err, err


@robots
def test_an_unknown_payload_link_is_named(capfd, here, name) -> None:  # type: ignore[no-untyped-def]
    write_scenario(here, name)
    refused(capfd, here, sim("--quiet", "--payload-link", "nope"), "'nope'")
    argv = ["estimate", "log.csv", *rl.urdf_args(name), "--payload-link", "nope", "--quiet"]
    refused(capfd, here, argv, "'nope'")


@pytest.mark.xfail(strict=True, reason="load_model accepts a repeated payload link")
def test_a_repeated_payload_link_is_refused(capfd, here) -> None:  # type: ignore[no-untyped-def]
    argv = ["base-params", *rl.urdf_args("rassor_full"), "--json"]
    refused(capfd, here, [*argv, *["--payload-link", "front_regolith"] * 2], "front_regolith")


def test_theta_refuses_another_structure_pointing_to_base_params(capfd, here) -> None:  # type: ignore[no-untyped-def]
    for name in rl.NAMES[1:]:
        refused(capfd, here, ["theta", *rl.urdf_args(name)], "base-params")


# --- a closed pipe (a subprocess), another folder ------------------------------------------------


@pytest.mark.parametrize(
    "command", [["theta", "--json"], ["base-params", "--urdf", "rassor_full.urdf", "--json"]]
)
def test_piping_into_a_closed_reader_is_quiet(tmp_path: Path, command: list[str]) -> None:
    """``rassor-pin theta | head -c 0``: the reader is gone before the output; no traceback,
    no BrokenPipeError, nothing on stderr."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = f"{sys.executable} -m rassor_pin {' '.join(command)} | head -c 0"
    proc = subprocess.run(
        ["bash", "-c", f"set -o pipefail; {cmd}; echo status=$?"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout.strip() in ("status=0", "status=141")


def test_shipped_urdf_by_bare_name_from_another_folder(capfd, here) -> None:  # type: ignore[no-untyped-def]
    assert main(["theta", "--json", "--urdf", "rassor_drum.urdf"]) == 0
    assert json.loads(capfd.readouterr().out)["urdf"].endswith("rassor_drum.urdf")
    assert main(["simulate", "--urdf", "rassor_drum.urdf", *SHORT, "--json"]) == 0
    assert json.loads(capfd.readouterr().out)["urdf"].endswith("rassor_drum.urdf")
    for name in rl.NAMES[1:]:
        assert main(["base-params", "--json", *rl.urdf_args(name)]) == 0
        assert json.loads(capfd.readouterr().out)["urdf"].endswith(rl.ROBOTS[name].urdf)


def test_json_floats_are_shortest_at_15_digits(capsys: pytest.CaptureFixture[str]) -> None:
    print_json({"p1": 1.2377120000000001, "tiny": 1e-300, "third": 1 / 3, "n": 3})
    text = capsys.readouterr().out
    assert '"p1": 1.237712,' in text and '"tiny": 1e-300' in text
    assert '"third": 0.333333333333333' in text and '"n": 3' in text
