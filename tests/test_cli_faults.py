"""System faults around a run: a signal while the outputs are written, a file-size limit, a
run too long for the machine, scenario timing that cannot work, and the shipped scenarios.

Each fault checks the exit status, stderr (one line, no traceback) and that no file changed
(no staging folder ``D/.rassor-pin-*`` left, an old ``D`` intact with or without --force).
Signals and the size limit need a process of their own (``python -m rassor_pin``).
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from robot_logs import one_line_error, refused, snapshot

from rassor_pin.cli import main
from rassor_pin.cli.common import OutputDir, signals_interrupt
from rassor_pin.sim.scenario import check_cost, load_scenario, run_scenario, scenario_dir

RUN = ["simulate", "--duration", "1", "--quiet"]
"""A short run whose figures take seconds to write (the window a signal is sent in)."""
TIMEOUT_S = 600
"""Longest a subprocess here may take [s] (the machine is shared: 2–3× slower than idle)."""
SIZE_LIMIT_BYTES = 256 * 1024
"""RLIMIT_FSIZE of the size-limit case: below timeseries.csv of a 1 s run (≈ 600 KiB), above
every other file the command writes before it."""


def _cli(cwd: Path, *args: str, limit: int | None = None) -> subprocess.Popen[str]:
    def restrict() -> None:
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    cmd = [sys.executable, "-m", "rassor_pin", *args]
    return subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=restrict)  # fmt: skip


def _staging(folder: Path) -> list[Path]:
    return list(folder.glob(".rassor-pin-*"))


@pytest.fixture(scope="module")
def old_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the outputs of a run (the "old D" that --force would replace)."""
    folder = tmp_path_factory.mktemp("old") / "D"
    assert main([*RUN, "--out", str(folder)]) == 0
    return folder


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
@pytest.mark.parametrize("force", [False, True])
def test_a_signal_while_staging_changes_nothing(tmp_path, signum, force) -> None:  # type: ignore[no-untyped-def]
    """In this process: the signal raises (a KeyboardInterrupt) inside the staging block, whose
    cleanup leaves the folder as it was (an old summary kept with --force)."""
    d = tmp_path / "D"
    d.mkdir()
    if force:
        (d / "summary.json").write_text("old", encoding="utf-8")
    before = snapshot(tmp_path)
    out = OutputDir(d, ["summary.json", "a.csv"], last="summary.json", force=force)
    with pytest.raises(KeyboardInterrupt) as info, signals_interrupt(), out:
        out.path("a.csv").write_text("new", encoding="utf-8")
        os.kill(os.getpid(), signum)
        time.sleep(5.0)  # the handler raises here
    assert getattr(info.value, "signum", signal.SIGINT) == signum
    assert not _staging(d) and snapshot(tmp_path) == before


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_while_writing_changes_nothing(tmp_path, old_run, signum) -> None:  # type: ignore[no-untyped-def]
    """The command in its own process, the signal sent once its staging folder exists (the
    outputs are being written over an old D with --force): exit 128 + signal, one line."""
    import shutil

    d = tmp_path / "D"
    shutil.copytree(old_run, d)
    before = snapshot(tmp_path)
    proc = _cli(tmp_path, *RUN, "--out", "D", "--force")
    deadline = time.monotonic() + TIMEOUT_S
    while not _staging(d) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert proc.poll() is None, "the run ended before its outputs were staged"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err and f"interrupted ({signal.Signals(signum).name})" in err, err
    assert not _staging(d) and snapshot(tmp_path) == before


def test_a_file_size_limit_is_one_line(tmp_path, old_run) -> None:  # type: ignore[no-untyped-def]
    """EFBIG on timeseries.csv: one line naming the file and the cause; the old D intact."""
    import shutil

    shutil.copytree(old_run, tmp_path / "D")
    before = snapshot(tmp_path)
    args = [*RUN, "--out", "D", "--force", "--no-figures"]
    proc = _cli(tmp_path, *args, limit=SIZE_LIMIT_BYTES)
    _, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 2, err
    assert "Traceback" not in err, err
    one_line_error(err)
    assert "timeseries.csv" in err and os.strerror(27) in err, err  # EFBIG
    assert not _staging(tmp_path / "D") and snapshot(tmp_path) == before


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text("[run]\nduration = 20.0\n", encoding="utf-8")
    return tmp_path


def test_a_run_too_long_for_the_machine_is_refused(capfd, here) -> None:  # type: ignore[no-untyped-def]
    """100000 RK4 steps per period: refused with the estimate before anything runs."""
    (here / "s.toml").write_text("[run]\nsubsteps = 100000\n", encoding="utf-8")
    start = time.perf_counter()
    err = refused(capfd, here, ["simulate", "--scenario", "s.toml", "--quiet"], "run.substeps")
    assert " h here (" in err and "µs, measured" in err, err
    assert time.perf_counter() - start < 60.0
    fine = load_scenario(here / "s.toml", {"run.substeps": 1})
    assert check_cost(fine) < 60.0


@pytest.mark.parametrize(
    ("more", "key", "fragment"),
    [
        (["--duration", "0.2004"], "run.duration", "by at least one control period"),
        (["--rate", "333"], "run.rate", "whole number of control periods"),
    ],
)
@pytest.mark.parametrize("sampling", ["sampled", "continuous"])
def test_scenario_timing_errors_are_clear(capfd, here, more, key, fragment, sampling) -> None:  # type: ignore[no-untyped-def]
    (here / "s.toml").write_text(f'[run]\nsampling = "{sampling}"\n', encoding="utf-8")
    refused(capfd, here, ["simulate", "--scenario", "s.toml", "--quiet", *more], key, fragment)


def test_shipped_scenarios_load_by_name_and_run() -> None:
    """dig and two_drums: found by their bare name, digging and dumping with the tracker on;
    the first seconds run (the whole runs are the notebook's and the README's)."""
    names = sorted(p.stem for p in scenario_dir().glob("*.toml"))
    assert names == ["dig", "two_drums"]
    for name in names:
        sc = load_scenario(name, {"run.duration": 1.0})
        assert sc.source == scenario_dir() / f"{name}.toml"
        assert sc.tracker_settings() is not None and sc.tracker.flags
        assert set(sc.payloads) == set(sc.excavation) == set(sc.robot.payload_links)
        res = run_scenario(sc)
        assert res.m_hat_online is not None and res.t[-1] == pytest.approx(1.0)


def test_sweep_takes_a_shipped_scenario(capfd, here) -> None:  # type: ignore[no-untyped-def]
    """A shipped name where a file is expected; a wrong name lists the shipped ones."""
    refused(
        capfd, here, ["sweep", "--scenario", "digg", "--quiet"], "shipped scenarios: dig, two_drums"
    )


def test_simulate_takes_a_shipped_scenario_name(capfd, here) -> None:  # type: ignore[no-untyped-def]
    assert main(["simulate", "dig", "--duration", "0.5", "--quiet", "--json"]) == 0
