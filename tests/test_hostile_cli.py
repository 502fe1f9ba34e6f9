"""Hostile command lines: every bad input refused with a clean message, no file touched.

Each case builds its bad input in a fresh folder, runs ``python -m rassor_pin`` in a
subprocess (``PYTHONPATH`` set to this checkout), and checks the exit status, that stderr
names the problem and holds no traceback, and that no file in the folder changed (every file
is hashed before and after). The classes are listed in docs/hostile-cli.md.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rassor_pin.cli.common import MEMORY_PER_SAMPLE_BYTES, print_json
from rassor_pin.model.loading import load_model
from rassor_pin.sim.scenario import GRAVITY_RANGE_M_S2, default_scenario

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 300
"""Longest a command here may take [s] (a refusal takes ~2 s: the Python start)."""
SHORT = ["--duration", "0.5", "--quiet"]
"""A simulation just long enough to be valid (Δt = 0.2 s)."""


def run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "rassor_pin", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )


def snapshot(folder: Path) -> dict[str, str]:
    """Every regular file under ``folder`` → its SHA-256 (FIFOs and devices by kind)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_fifo():
            out[rel] = "fifo"
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_dir():
            out[rel] = "dir"
    return out


def refused(args: list[str], cwd: Path, *fragments: str, status: int = 2) -> str:
    """Run, check a clean refusal that names ``fragments``, and that nothing changed."""
    before = snapshot(cwd)
    proc = run_cli(args, cwd)
    after = snapshot(cwd)
    err = proc.stderr
    assert proc.returncode == status, f"{args=} {proc.returncode=} {err=}"
    assert "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, f"{fragment=} not in {err=}"
    assert after == before, f"{args=} changed files: {set(after.items()) ^ set(before.items())}"
    return err


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder written by ``simulate --out`` (no figures)."""
    folder = tmp_path_factory.mktemp("saved")
    proc = run_cli(["simulate", *SHORT, "--out", "run", "--no-figures"], folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "run"


# --- inputs are never written ------------------------------------------------------------------


def test_simulate_never_rewrites_its_input_scenario(tmp_path: Path, saved_run: Path) -> None:
    d = tmp_path / "run"
    d.mkdir()
    (d / "scenario.toml").write_text((saved_run / "scenario.toml").read_text())
    for force in ([], ["--force"]):
        refused(
            ["simulate", "--scenario", "run/scenario.toml", "--out", "run", *SHORT, *force],
            tmp_path,
            "would overwrite the input",
            "scenario.toml",
        )


def test_estimate_never_writes_over_its_log(tmp_path: Path, saved_run: Path) -> None:
    (tmp_path / "log.csv").write_bytes((saved_run / "log.csv").read_bytes())
    refused(["estimate", "log.csv", "--out", "log.csv", "--quiet"], tmp_path, "input", "log.csv")
    (tmp_path / "estimate.json").write_bytes((saved_run / "log.csv").read_bytes())
    refused(
        ["estimate", "estimate.json", "--out", ".", "--force", "--quiet"],
        tmp_path,
        "would overwrite the input",
    )


# --- existing outputs need --force ---------------------------------------------------------------


@pytest.mark.parametrize(
    "command, existing",
    [
        (["simulate", *SHORT, "--no-figures", "--out", "out"], "out/timeseries.csv"),
        (["estimate", "log.csv", "--quiet", "--no-icl", "--out", "out"], "out/estimate.json"),
        (["excite", "--fast", "--quiet", "--out", "out/x.toml"], "out/x.toml"),
        (["sweep", "--seeds", "1", "--quiet", "--duration", "0.5", "--out", "out"], "out/runs.csv"),
    ],
)
def test_existing_outputs_are_refused_without_force(
    tmp_path: Path, saved_run: Path, command: list[str], existing: str
) -> None:
    (tmp_path / "log.csv").write_bytes((saved_run / "log.csv").read_bytes())
    (tmp_path / "out").mkdir()
    (tmp_path / existing).write_text("an older result\n")
    refused(command, tmp_path, existing.split("/")[-1], "--force")


def test_force_replaces_and_summary_comes_last(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}\n")
    (out / "keep.txt").write_text("not ours\n")
    proc = run_cli(["simulate", *SHORT, "--no-figures", "--out", "out", "--force"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["duration_s"] == pytest.approx(0.5)
    assert (out / "keep.txt").read_text() == "not ours\n"
    files = {p.name for p in out.iterdir()}
    assert files == {"summary.json", "scenario.toml", "timeseries.csv", "log.csv", "keep.txt"}
    times = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != "keep.txt"}
    assert times["summary.json"] == max(times.values())


def test_a_failed_run_leaves_no_output(tmp_path: Path) -> None:
    """A run that diverges (absurd gains) fails after the checks: nothing is left in --out,
    not even the folder the command would have made."""
    (tmp_path / "bad.toml").write_text("[gains]\nk = 1e12\nalpha = 1e12\n")
    proc = run_cli(["simulate", "--scenario", "bad.toml", *SHORT, "--out", "new"], tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "new").exists()


# --- --out checked before any work ---------------------------------------------------------------


@pytest.mark.parametrize(
    "out, fragment",
    [
        ("afile", "is a file, not a folder"),
        ("afile/sub", "is under afile, which is a file"),
        ("/proc/rassor-pin-out", "cannot write in /proc"),
    ],
)
def test_bad_out_is_refused_at_once(tmp_path: Path, out: str, fragment: str) -> None:
    (tmp_path / "afile").write_text("x\n")
    # 2000 s would run for minutes: the refusal must come first.
    for command in (["simulate", "--duration", "2000", "--quiet"], ["sweep", "--quiet"]):
        refused([*command, "--out", out], tmp_path, fragment)


# --- CLI numbers ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "flag, value",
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
def test_simulate_numbers(tmp_path: Path, flag: str, value: str) -> None:
    named = ("gravity",) if flag == "--gravity" else (flag, value)
    refused(["simulate", "--quiet", flag, value], tmp_path, *named)


@pytest.mark.parametrize(
    "args",
    [
        ["estimate", "log.csv", "--q-offset", "nan", "0"],
        ["estimate", "log.csv", "--window", "inf"],
        ["excite", "--q-offset", "0", "nan"],
        ["excite", "--horizon", "nan"],
        ["sweep", "--duration", "nan"],
    ],
)
def test_other_commands_numbers(tmp_path: Path, args: list[str]) -> None:
    refused(args, tmp_path, args[-2] if args[-2].startswith("--") else args[-3])


@pytest.mark.parametrize("g", ["1e300", "nan", "inf", "0", "-1"])
def test_absurd_gravity_in_every_command(tmp_path: Path, g: str) -> None:
    for command in (["simulate", "--quiet"], ["excite", "--fast", "--quiet"], ["theta"]):
        refused([*command, "--gravity", g], tmp_path, "gravity")


def test_gravity_range_is_named_and_plausible(tmp_path: Path) -> None:
    lo, hi = GRAVITY_RANGE_M_S2
    assert lo <= 1.65 and 24.8 <= hi  # the Moon and Jupiter are inside
    assert lo > 0 and hi < 1e3
    (tmp_path / "g.toml").write_text("[robot]\ngravity = 1e300\n")
    refused(["simulate", "--scenario", "g.toml", "--quiet"], tmp_path, "robot.gravity", "1e+300")


def test_a_run_that_cannot_fit_in_memory_is_refused_up_front(tmp_path: Path) -> None:
    err = refused(["simulate", "--duration", "1e9", "--quiet"], tmp_path, "1e+12", "of memory")
    assert "TiB" in err or "PiB" in err
    (tmp_path / "long.toml").write_text("[run]\nduration = 1e9\n")
    refused(["simulate", "--scenario", "long.toml", "--quiet"], tmp_path, "[run] duration")


def test_memory_estimate_bounds_what_a_run_holds() -> None:
    """The per-sample estimate is above what a result's arrays take, and within 10× of it."""
    from rassor_pin.sim.scenario import run_scenario

    sc = default_scenario()
    sc = type(sc)(**{**sc.__dict__, "run": type(sc.run)(duration=0.5)})
    result = run_scenario(sc, robot=load_model())
    held = sum(v.nbytes for v in vars(result).values() if hasattr(v, "nbytes")) / result.t.size
    assert held < MEMORY_PER_SAMPLE_BYTES < 10 * held, f"{held=}"


# --- messages that mislead -----------------------------------------------------------------------


@pytest.fixture
def odd_files(tmp_path: Path) -> Path:
    (tmp_path / "adir").mkdir()
    os.mkfifo(tmp_path / "afifo")
    return tmp_path


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["simulate", "--scenario", "adir", "--quiet"], "a directory, not a file"),
        (["simulate", "--scenario", "afifo", "--quiet"], "a FIFO"),
        (["simulate", "--scenario", "/dev/null", "--quiet"], "a character device"),
        (["simulate", "--urdf", "adir", "--quiet"], "is a folder"),
        (["theta", "--urdf", "afifo"], "a FIFO"),
        (["estimate", "adir", "--quiet"], "is a folder, not a file"),
        (["estimate", "afifo", "--quiet"], "a FIFO"),
        (["estimate", "/dev/zero", "--quiet"], "is a device"),
        (["sweep", "--scenario", "adir", "--quiet"], "a directory, not a file"),
    ],
)
def test_not_a_file_is_named_as_what_it_is(odd_files: Path, args: list[str], fragment: str) -> None:
    err = refused(args, odd_files, fragment)
    assert "no such file" not in err.lower()


def test_binary_scenario(tmp_path: Path) -> None:
    (tmp_path / "bin.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    refused(["simulate", "--scenario", "bin.toml", "--quiet"], tmp_path, "bin.toml", "not UTF-8")


def test_scenario_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf[run]\nduration = 0.5\n")
    before = snapshot(tmp_path)
    proc = run_cli(["simulate", "--scenario", "bom.toml", "--quiet", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["duration_s"] == pytest.approx(0.5)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize(
    "summary, fragment",
    [
        (b"{not json", "not valid JSON"),
        (b"[1, 2]", "not an object"),
        (b"\xff\xfe\x00", "not UTF-8"),
        (None, "a directory, not a file"),
    ],
)
def test_view_names_a_bad_summary(
    tmp_path: Path, saved_run: Path, summary: bytes | None, fragment: str
) -> None:
    d = tmp_path / "run"
    d.mkdir()
    (d / "timeseries.csv").write_bytes((saved_run / "timeseries.csv").read_bytes())
    if summary is None:
        (d / "summary.json").mkdir()
    else:
        (d / "summary.json").write_bytes(summary)
    refused(["view", "run", "--no-wait"], tmp_path, "summary.json", fragment)


def test_view_of_a_file_is_not_no_such_file(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x\n")
    refused(["view", "afile", "--no-wait"], tmp_path, "afile", "is a file")


def test_no_numpy_reprs_and_no_python_keywords_in_messages(tmp_path: Path) -> None:
    for args in (
        ["simulate", "--quiet", "--rate", "nan"],
        ["simulate", "--quiet", "--duration", "0.1"],
        ["simulate", "--quiet", "--out", "x", "--duration", "nan"],
    ):
        err = refused(args, tmp_path)
        assert "np.float64" not in err and "force=True" not in err, err


def test_piping_into_a_closed_reader_is_quiet(tmp_path: Path) -> None:
    """``rassor-pin theta | head -0``: the reader is gone before the output; no traceback,
    no BrokenPipeError, nothing on stderr."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = f"{sys.executable} -m rassor_pin theta --json | head -c 0"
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


# --- a new user ----------------------------------------------------------------------------------


def test_shipped_urdf_by_bare_name_from_another_folder(tmp_path: Path) -> None:
    proc = run_cli(["theta", "--json", "--urdf", "rassor_drum.urdf"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["urdf"].endswith("rassor_drum.urdf")
    proc = run_cli(["simulate", "--urdf", "rassor_drum.urdf", *SHORT, "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_json_floats_are_shortest_at_15_digits(capsys: pytest.CaptureFixture[str]) -> None:
    print_json({"p1": 1.2377120000000001, "tiny": 1e-300, "third": 1 / 3, "n": 3})
    text = capsys.readouterr().out
    assert '"p1": 1.237712,' in text and '"tiny": 1e-300' in text
    assert '"third": 0.333333333333333' in text and '"n": 3' in text
