"""rassor_pin.viz.visualization and ``rassor-pin view``: server lifecycle, scene, export, replay."""

from __future__ import annotations

import math
import re
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest
from replay_files import alive, meshcat_servers, wait_dead, write_run_dir

from rassor_pin.cli import main
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.estimation.payload import eq17_series
from rassor_pin.model.loading import RobotModel, load_model
from rassor_pin.sim.simulation import SimulationResult, simulate
from rassor_pin.viz.visualization import (
    MeshcatServer,
    Replay,
    Viewer,
    export_html,
    load_replay,
)

DURATION = 3.0
"""Simulated time of the runs here [s]: long enough for the arm to move, short to run."""


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_model()


@pytest.fixture(scope="module")
def run(robot: RobotModel) -> SimulationResult:
    return simulate(robot, paper_trajectory(), duration=DURATION)


@pytest.fixture(scope="module")
def run_dir(run: SimulationResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_dir(run, tmp_path_factory.mktemp("run"), every=10)


@pytest.fixture(autouse=True)
def no_leftover_servers():
    """Every test leaves exactly the meshcat servers it found."""
    before = meshcat_servers()
    yield
    deadline = time.monotonic() + 5.0
    while meshcat_servers() - before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert meshcat_servers() - before == set(), "a meshcat server outlived its test"


def _port_open(url: str) -> bool:
    parsed = urlparse(url)
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex((parsed.hostname or "127.0.0.1", parsed.port or 80)) == 0


# --- the server ------------------------------------------------------------------------------


def test_viewer_starts_server_and_close_stops_it(robot: RobotModel) -> None:
    viewer = Viewer(robot)
    proc = viewer.server_process
    assert proc is not None and proc.poll() is None
    assert viewer.vis.window.server_proc is proc
    assert re.fullmatch(r"http://127\.0\.0\.1:7\d{3}/static/", viewer.url)
    assert _port_open(viewer.url)
    viewer.close()
    assert proc.poll() is not None
    assert wait_dead(proc.pid, 5.0)
    assert not _port_open(viewer.url)
    viewer.close()  # idempotent
    assert viewer.closed


def test_context_manager_stops_server(robot: RobotModel) -> None:
    with Viewer(robot) as viewer:
        pid = viewer.server_process.pid
        assert alive(pid)
    assert wait_dead(pid, 5.0)


def test_viewer_on_a_shared_server_leaves_it_running(robot: RobotModel) -> None:
    with MeshcatServer() as server:
        with Viewer(robot, server=server) as viewer:
            assert viewer.server_process is None
            assert viewer.url == server.web_url
        assert server.running
        with Viewer(robot, zmq_url=server.zmq_url) as viewer:  # a server started elsewhere
            viewer.show([0.5, -2.0])
        assert server.running
    assert not server.running


@pytest.mark.parametrize("ending", ["os._exit(0)", "os.kill(os.getpid(), signal.SIGKILL)", "pass"])
def test_no_orphan_server_when_python_ends_without_close(ending: str) -> None:
    code = textwrap.dedent(
        f"""
        import os, signal, sys
        from rassor_pin.model.loading import load_model
        from rassor_pin.viz.visualization import Viewer
        v = Viewer(load_model())
        print(v.server_process.pid, flush=True)
        {ending}
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    pid = int(proc.stdout.split()[0])
    assert wait_dead(pid, 10.0), f"server {pid} outlived its Python ({ending})"


# --- showing ---------------------------------------------------------------------------------


class FakeClock:
    """A wall clock that moves only when slept on (or by ``cost`` [s] per reading)."""

    def __init__(self, cost: float = 0.0) -> None:
        self.now = 0.0
        self.cost = cost
        self.slept = 0.0

    def __call__(self) -> float:
        self.now += self.cost
        return self.now

    def sleep(self, seconds: float) -> None:
        assert seconds > 0
        self.slept += seconds
        self.now += seconds


FPS = 30.0
"""Frames per second of simulated time in the playback tests [1/s]."""


def test_show_and_play_at_speed(robot: RobotModel, run: SimulationResult) -> None:
    with Viewer(robot) as viewer:
        viewer.show([1.0, -2.5], [1.1, -2.6], run.theta[:], 3.0)
        viewer.show_at(run, 1.5)
        speed = 10.0
        clock = FakeClock()
        shown: list[float] = []
        sent = viewer.play(
            run,
            speed=speed,
            fps=FPS,
            progress=lambda t, m: shown.append(t),
            clock=clock,
            sleep=clock.sleep,
        )
        # On time: every frame, in order, at the sample at or just after k/fps, and the wall
        # clock waited exactly the run's span / speed.
        n_frames = round(DURATION * FPS) + 1
        assert sent == len(shown) == n_frames
        sample = float(run.t[1] - run.t[0])
        frame_times = np.arange(n_frames) / FPS
        assert np.all(np.diff(shown) > 0)
        assert np.all((np.array(shown) >= frame_times - 1e-9) & (shown < frame_times + sample))
        assert math.isclose(clock.now, DURATION / speed, rel_tol=1e-9)
        assert viewer.play(run, speed=100.0, t_start=1.0, t_end=1.2) >= 1
        with pytest.raises(ValueError, match="speed"):
            viewer.play(run, speed=0.0)
        with pytest.raises(ValueError, match="speed"):
            viewer.play(run, speed=-1.0)
        with pytest.raises(ValueError, match="fps"):
            viewer.play(run, fps=0.0)
        viewer.load_animation(run, speed=2.0)


def test_play_skips_late_frames_and_keeps_to_the_clock(
    robot: RobotModel, run: SimulationResult
) -> None:
    """A slow sender (each frame takes 2.5 frame periods to show) skips frames, keeps the
    order, still ends on the run's last frame, and ends on time (to one frame's cost)."""
    cost = 2.5 / FPS
    with Viewer(robot) as viewer:
        clock = FakeClock()
        shown: list[float] = []

        def slow(t: float, m: float) -> None:
            shown.append(t)
            clock.now += cost

        sent = viewer.play(run, fps=FPS, progress=slow, clock=clock, sleep=clock.sleep)
        n_frames = round(DURATION * FPS) + 1
        assert n_frames / 4 < sent == len(shown) < n_frames / 2
        assert np.all(np.diff(shown) > 0)
        assert math.isclose(shown[-1], float(run.t[-1]))
        assert DURATION <= clock.now <= DURATION + cost + 1e-9


def test_markers_at_true_theta_sit_on_the_true_centre_of_mass(robot: RobotModel) -> None:
    with Viewer(robot) as viewer:
        scene = viewer._scene
        q = np.array([0.9, -2.4])
        frame = scene.frame(q, q, robot.theta, robot.m_reg)
        assert frame.estimate_visible
        assert math.isclose(frame.a2_hat, 0.092, rel_tol=1e-9)
        assert math.isclose(frame.mass_hat_scale, 1.0, rel_tol=1e-9)
        p_true = frame.transforms["rassor_pin/markers/com_true"][:3, 3]
        p_mass = frame.transforms["rassor_pin/markers/mass_hat"][:3, 3]
        np.testing.assert_allclose(p_mass, p_true, atol=1e-12)
        # The true marker: the drum's centre of mass, moved along the joint axis only.
        data = robot.model.createData()
        import pinocchio as pin

        pin.forwardKinematics(robot.model, data, robot.to_pinocchio(q))
        com = data.oMi[2].act(robot.model.inertias[2].lever)
        off = p_true - com
        assert abs(off[0]) < 1e-12 and abs(off[2]) < 1e-12 and off[1] > 0.15
        # Half the estimated regolith mass: a sphere of 1/2 the volume.
        half = robot.theta.copy()
        m2_half = robot.constants.m_ex + robot.m_reg / 2
        half[1] = m2_half * 0.092**2
        half[4] = m2_half * robot.gravity * 0.092
        m_half = float(eq17_series(half[None, :], robot.constants)[0])
        assert math.isclose(m_half, robot.m_reg / 2, rel_tol=1e-9)
        f2 = scene.frame(q, q, half, m_half)
        assert math.isclose(f2.mass_hat_scale, 0.5 ** (1 / 3), rel_tol=1e-9)
        # Not identifiable (θ̂ = 0): the estimate is hidden.
        f3 = scene.frame(q, q, np.zeros(9), math.nan)
        assert not f3.estimate_visible and math.isnan(f3.a2_hat)


def test_robot_without_visual_geometry_is_refused_by_viewer() -> None:
    bare = load_model(with_geometry=False)
    with pytest.raises(ValueError, match="visual geometry"):
        Viewer(bare)


# --- export ----------------------------------------------------------------------------------


def test_export_html_is_self_contained(run: SimulationResult, tmp_path: Path) -> None:
    before = meshcat_servers()
    path = export_html(run, tmp_path / "sub" / "animation.html")
    assert path.is_file()
    html = path.read_text(encoding="utf-8")
    assert len(html) > 500_000  # meshcat's viewer (~850 kB) is inlined
    assert html.lstrip().lower().startswith("<!doctype html>")
    # No external resources: no script/link/img pointing at http(s) or another file.
    for tag in re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", html, flags=re.I):
        assert not re.search(r"\b(?:src|href)\s*=", tag, flags=re.I), tag
    assert not re.search(r"""(?:src|href)\s*=\s*["']?https?://""", html, flags=re.I)
    assert "new MeshCat.Viewer" in html
    assert "rassor-overlay" in html and '"m_true": 3.0' in html
    assert "viewer.connect" not in html  # the offline page never dials a server
    assert meshcat_servers() == before  # the export's server is gone


def test_export_html_reloads_geometry_and_keeps_regolith(tmp_path: Path) -> None:
    bare = load_model(with_geometry=False).with_regolith_mass(1.5)
    res = simulate(bare, paper_trajectory(), duration=0.5)
    html = export_html(res, tmp_path / "a.html", speed=2.0, fps=10.0).read_text()
    assert '"m_true": 1.5' in html and '"speed": 2.0' in html


def test_export_html_rejects_bad_speed(run: SimulationResult, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="speed"):
        export_html(run, tmp_path / "a.html", speed=float("nan"))


# --- replay ----------------------------------------------------------------------------------


@pytest.mark.parametrize("units", [False, True])
def test_load_replay_round_trip(run: SimulationResult, tmp_path: Path, units: bool) -> None:
    replay = load_replay(write_run_dir(run, tmp_path, every=10, units=units))
    assert isinstance(replay, Replay)
    np.testing.assert_allclose(replay.t, run.t[::10])
    np.testing.assert_allclose(replay.q, run.q[::10])
    np.testing.assert_allclose(replay.qd, run.qd[::10])
    np.testing.assert_allclose(replay.theta_hat, run.theta_hat[::10])
    m = eq17_series(run.theta_hat[::10], run.robot.constants)
    np.testing.assert_array_equal(np.isnan(replay.m_reg_hat), np.isnan(m))
    np.testing.assert_allclose(replay.m_reg_hat[~np.isnan(m)], m[~np.isnan(m)])
    np.testing.assert_allclose(replay.robot.theta, run.robot.theta)
    assert replay.robot.visual_model is not None
    assert math.isclose(replay.duration, DURATION)


def test_load_replay_errors(tmp_path: Path, run_dir: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"summary\.json"):
        load_replay(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "summary.json").write_text((run_dir / "summary.json").read_text())
    (bad / "timeseries.csv").write_text("t_s,q1_rad\n0,1\n")
    with pytest.raises(ValueError, match="missing column"):
        load_replay(bad)


def test_cli_view_no_wait_prints_url_and_stops_server(
    run_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = meshcat_servers()
    assert main(["view", str(run_dir), "--speed", "2", "--no-wait"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"http://127\.0\.0\.1:7\d{3}/static/", out[-1])
    assert meshcat_servers() == before


def test_cli_view_errors(tmp_path: Path, run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", str(tmp_path / "missing"), "--no-wait"]) == 2
    assert "summary.json" in capsys.readouterr().err
    assert main(["view", str(run_dir), "--speed", "0", "--no-wait"]) == 2
    assert "--speed" in capsys.readouterr().err


def test_cli_simulate_html_then_view(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The real ``simulate --out DIR --html`` output: animation.html, and DIR replays."""
    import importlib.util

    if importlib.util.find_spec("rassor_pin.cli.simulate") is None:
        pytest.skip("the simulate subcommand is not there yet")
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "1", "--out", str(out), "--html"]) == 0
    html = (out / "animation.html").read_text(encoding="utf-8")
    assert "new MeshCat.Viewer" in html and "rassor-overlay" in html
    replay = load_replay(out)
    assert replay.t.size > 100 and np.all(np.isfinite(replay.theta_hat))
    capsys.readouterr()
    assert main(["view", str(out), "--no-wait"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("http://127.0.0.1:")


def test_cli_view_waits_until_interrupted(run_dir: Path) -> None:
    """The command keeps serving until SIGINT (Ctrl-C), then stops its server."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "rassor_pin", "view", str(run_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:")
        time.sleep(0.5)
        assert proc.poll() is None and _port_open(url)
        servers = meshcat_servers(proc.pid)
        assert len(servers) == 1
        proc.send_signal(2)  # SIGINT
        assert proc.wait(timeout=20) in (0, 130)
        assert all(wait_dead(pid, 5.0) for pid in servers)
        assert not _port_open(url)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
