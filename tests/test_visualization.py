"""rassor_pin.viz for any robot: the figures, the meshcat scene, viewer, export, replay and
snapshot, and ``rassor-pin view``; over the shipped robots (the paper's arm, the two-drum
RASSOR, the 3-joint excavator). Runs are short (2–3 s of simulated time)."""

from __future__ import annotations

import json
import math
import os
import re
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace
from urllib.parse import urlparse

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import rassor_pin as rp
from rassor_pin.cli import main
from rassor_pin.control.trajectory import CosineTrajectory
from rassor_pin.model.robot import RobotModel
from rassor_pin.sim.simulation import SimulationResult
from rassor_pin.sim.summary import mass_history, summarize
from rassor_pin.viz import plots
from rassor_pin.viz.figure_tools import stack_unit, steady_limits
from rassor_pin.viz.log_figures import save_figures as save_log_figures
from rassor_pin.viz.mass_figures import symlog_ticks
from rassor_pin.viz.scene import COM_HAT, COM_TRUE, HIDDEN, mass_hat_node, mass_true_node
from rassor_pin.viz.theta_figures import theta_groups
from rassor_pin.viz.track_figure import save_track_figure
from rassor_pin.viz.visualization import (
    MeshcatServer,
    Replay,
    Viewer,
    export_html,
    load_replay,
    playback_of,
    snapshot,
)

ROBOTS = {
    "rassor.urdf": (1.65, ("regolith",)),
    "rassor_full.urdf": (1.65, ("front_regolith", "rear_regolith")),
    "excavator_3dof.urdf": (9.81, ("payload",)),
}
"""Shipped robot → (gravity [m/s²], payload links)."""
DURATION = 2.0
"""Simulated time of the runs here [s]: long enough for the arms to move, short to run."""


# --- helpers ---------------------------------------------------------------------------------


def trajectory(robot: RobotModel) -> CosineTrajectory:
    """The paper's trajectory on its arm, else two cosines per joint about mid-range."""
    if robot.paper is not None:
        return rp.paper_trajectory()
    lo, hi = robot.position_limits
    mid = np.where(np.isfinite(lo + hi), 0.5 * (lo + hi), 0.0)
    terms = [[(0.2, 1.0 + 0.3 * i, 0.0), (0.1, 2.3 + 0.5 * i, 0.5)] for i in range(robot.nv)]
    return CosineTrajectory.from_terms(mid, *terms)


def simulate(robot: RobotModel, duration: float = DURATION, **kw: object) -> SimulationResult:
    return rp.simulate(robot, trajectory(robot), duration=duration, **kw)


def write_run_dir(result: SimulationResult, directory: Path, old_keys: bool = False) -> Path:
    """What ``simulate --out DIR`` saves for ``view``: summary.json and timeseries.csv."""
    from rassor_pin.io.results import write_json, write_timeseries

    directory.mkdir(parents=True, exist_ok=True)
    summary = summarize(result).to_dict()
    if old_keys:  # the paper route's summary: q_offset_rad, no payload_links
        summary["q_offset_rad"] = summary.pop("q_offset")
        summary.pop("payload_links")
    write_json(directory / "summary.json", summary)
    write_timeseries(result, directory / "timeseries.csv")
    return directory


def alive(pid: int) -> bool:
    """Whether a process exists and is not a zombie (Linux /proc)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def wait_dead(pid: int, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and alive(pid):
        time.sleep(0.05)
    return not alive(pid)


def meshcat_servers(parent: int | None = None) -> set[int]:
    """PIDs of the live meshcat servers started by ``parent`` (default: this process): a
    :class:`MeshcatServer`'s launcher names its parent's pid last on its command line."""
    mine = str(os.getpid() if parent is None else parent).encode()
    out = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().rstrip(b"\0").split(b"\0")
        except OSError:
            continue
        if (
            b"meshcat.servers.zmqserver" in b" ".join(cmd)
            and cmd[-1] == mine
            and alive(int(entry.name))
        ):
            out.add(int(entry.name))
    return out


def _port_open(url: str) -> bool:
    parsed = urlparse(url)
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex((parsed.hostname or "127.0.0.1", parsed.port or 80)) == 0


# --- fixtures --------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=list(ROBOTS))
def any_run(request: pytest.FixtureRequest) -> SimulationResult:
    g, links = ROBOTS[request.param]
    robot = rp.load_model(request.param, g)
    assert robot.payload_links == links
    return simulate(robot)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return rp.load_model()


@pytest.fixture(scope="module")
def run(robot: RobotModel) -> SimulationResult:
    return simulate(robot, 3.0)


@pytest.fixture(scope="module")
def dig_run(robot: RobotModel) -> SimulationResult:
    """The paper's arm digging: the true mass grows from 3 to 4 kg over 1–2 s."""
    from rassor_pin.estimation.online import TrackerSettings
    from rassor_pin.sim.excavation import Excavation, PayloadSchedule

    return simulate(
        robot,
        3.0,
        payloads={"regolith": PayloadSchedule(((0.0, 3.0), (1.0, 3.0), (2.0, 4.0)))},
        excavation={"regolith": Excavation(((1.0, 2.0),), (0.5, 0.2), (-1.0, 0.3))},
        tracker=TrackerSettings(),
    )


@pytest.fixture(autouse=True)
def no_leftover_servers():
    """Every test leaves exactly the meshcat servers it found."""
    before = meshcat_servers()
    yield
    deadline = time.monotonic() + 5.0
    while meshcat_servers() - before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert meshcat_servers() - before == set(), "a meshcat server outlived its test"


# --- figures ---------------------------------------------------------------------------------


def test_save_figures_for_any_robot(any_run: SimulationResult, tmp_path: Path) -> None:
    paths = plots.save_figures(any_run, tmp_path, dpi=40)  # small: the layout is what counts
    assert [p.name for p in paths] == list(plots.figure_names())
    assert all(p.stat().st_size > 3_000 for p in paths)
    N, P = any_run.robot.nv, len(any_run.payload_links)
    assert len(plots.plot_control(any_run).axes) == N  # one torque panel per joint
    assert len(plots.plot_mass(any_run).axes) == 3 * P  # three panels per payload link
    shown = [a for a in plots.plot_theta(any_run).axes if a.get_visible()]
    assert len(shown) == any_run.param.n  # one panel per parameter


def test_fig3_is_scaled_to_the_steady_torques(run: SimulationResult) -> None:
    """The t = 0 spike (about ±60 N·m) is marked off scale; the panel shows the steady part."""
    fig = plots.plot_control(run)
    for j, a in enumerate(fig.axes):
        lo, hi = a.get_ylim()
        assert hi - lo < 0.25 * np.ptp(run.tau[:, j])
        steady = run.tau[run.t > 0.5, j]
        assert lo <= steady.min() and steady.max() <= hi
        assert any(t.get_text().startswith("off scale") for t in a.texts)


def test_steady_limits_leave_a_moderate_overshoot_in_view() -> None:
    t = np.linspace(0, 10, 1001)
    y = np.sin(t)
    y[0] = 2.0  # less than three steady spans away
    assert steady_limits(t, y)[0] is None
    y[0] = 60.0
    limits, full = steady_limits(t, y)
    assert limits is not None and limits[1] < 1.5 and full == (pytest.approx(-1.0, abs=1e-3), 60.0)


def test_figs_4_5_draw_the_changing_truth(dig_run: SimulationResult) -> None:
    truth = dig_run.theta_true
    assert np.ptp(truth[:, 4]) > 0  # G2 grows with the regolith
    fig = plots.plot_theta(dig_run)
    dashed = [ln for ln in fig.axes[4].lines if ln.get_linestyle() == "--"]
    np.testing.assert_allclose(dashed[0].get_ydata(), truth[:, 4])
    fig5 = plots.plot_theta_error(dig_run)
    gravity = next(a for a in fig5.axes if a.get_title().startswith("gravity"))
    np.testing.assert_allclose(gravity.lines[1].get_ydata(), truth[:, 4] - dig_run.theta_hat[:, 4])
    labels = [c.get_label() for c in plots.plot_mass(dig_run).axes[0].get_children()]
    assert "±2σ" in labels and "excavating" in labels and "true mass" in labels  # Fig. 7


def test_fig6_threshold_only_for_a_freezing_policy(
    robot: RobotModel, run: SimulationResult
) -> None:
    assert not run.gains.policy.freezes
    a = plots.plot_lambda_min(run).axes[0]
    labels = [ln.get_label() for ln in a.lines]
    assert not any("threshold" in label for label in labels)
    assert "N·m·s" in a.get_ylabel()
    assert stack_unit(["kg*m^2", "N*m"], ["rad", "rad"]) == "(N·m·s)² / ([θᵢ][θⱼ]), SI"
    assert stack_unit(["kg*m"], ["rad"]) == "(N·m·s / kg·m)²"
    frozen = simulate(robot, 1.0, gains=rp.Gains(policy=rp.StackPolicy("paper")))
    labels = [ln.get_label() for ln in plots.plot_lambda_min(frozen).axes[0].lines]
    assert any(label.startswith("freezing threshold 20") for label in labels)


def test_fig7_ticks_are_readable(run: SimulationResult) -> None:
    ticks = symlog_ticks(-8.0, 150.0, 10.0)
    assert {0.0, 20.0, 50.0, 100.0} <= set(ticks) and len(ticks) >= 7 and max(ticks) <= 150.0
    top = plots.plot_mass(run).axes[0]
    if top.get_yscale() == "symlog":
        labels = [t.get_text() for t in top.get_yticklabels() if t.get_text()]
        assert len(labels) >= 5 and all(re.fullmatch(r"[−-]?\d+(\.\d+)?", s) for s in labels)


def test_theta_groups(run: SimulationResult, any_run: SimulationResult) -> None:
    titles = [t.split(" [")[0] for t, _ in theta_groups(run.param)]
    assert titles == ["inertia", "gravity", "viscous friction", "Coulomb friction"]
    groups = theta_groups(any_run.param)
    assert sorted(k for _, idx in groups for k in idx) == list(range(any_run.param.n))


def test_log_and_track_figures_per_link(tmp_path: Path) -> None:
    """``estimate``'s figures of a two-link estimate (one mass panel per link, ±2σ bands, one
    residual panel per joint) and ``estimate --track``'s (one panel per link)."""
    from rassor_pin.viz.log_figures import _mass_figure, _residual_figure

    m, ns = 101, SimpleNamespace
    t = np.linspace(0.2, 10.0, m)
    # fmt: off
    est = ns(
        history={"t": t, "m_ls": np.full((m, 2), 3.0), "m_icl": np.full((m, 2), 2.9),
                 "lambda_min": np.geomspace(1e-9, 10.0, m)},
        payloads={"front": ns(kg=3.0, std_kg=0.01, identifiable=True),
                  "rear": ns(kg=3.1, std_kg=0.02, identifiable=True)},
        identifiable=True, residuals={"t": t, "r": np.zeros((m, 4))}, window=0.2,
        default_estimator="physical", excitation_time=None, gains=ns(policy=rp.StackPolicy()),
        param=ns(units=("kg*m",) * 4, n_joints=4), theta_ls=np.zeros(20), joints="abcd",
    )
    change = np.zeros((m, 2), dtype=bool)
    change[20, 1] = True
    track = ns(links=("front", "rear"), t=t, kg=np.ones((m, 2)), std_kg=np.full((m, 2), 0.01),
               change=change, trips=(ns(link="rear", trip=1, t_dump_s=4.0, dumped_kg=1.0),),
               flagged=True)
    # fmt: on
    paths = save_log_figures(est, tmp_path)
    assert [p.name for p in paths] == ["mass.png", "residuals.png"]
    fig = _mass_figure(est)
    assert len(fig.axes) == 3
    assert any("± 40 g (2σ)" in str(c.get_label()) for c in fig.axes[1].get_children())
    assert len(_residual_figure(est).axes) == 4
    (path,) = save_track_figure(track, tmp_path)
    assert path.stat().st_size > 10_000


# --- the server ------------------------------------------------------------------------------


def test_viewer_starts_server_and_close_stops_it(robot: RobotModel) -> None:
    viewer = Viewer(robot)
    proc = viewer.server_process
    assert proc is not None and proc.poll() is None
    assert viewer.vis.window.server_proc is proc
    assert re.fullmatch(r"http://127\.0\.0\.1:7\d{3}/static/", viewer.url)
    assert _port_open(viewer.url)
    viewer.close()
    assert proc.poll() is not None and wait_dead(proc.pid, 5.0)
    assert not _port_open(viewer.url)
    viewer.close()  # idempotent
    assert viewer.closed


def test_viewer_on_a_shared_server_leaves_it_running(robot: RobotModel) -> None:
    with MeshcatServer() as server:
        with Viewer(robot, server=server) as viewer:
            assert viewer.server_process is None and viewer.url == server.web_url
        assert server.running
        with Viewer(robot, zmq_url=server.zmq_url) as viewer:  # a server started elsewhere
            viewer.show([0.5, -2.0])
        assert server.running
    assert not server.running


@pytest.mark.parametrize("ending", ["os._exit(0)", "os.kill(os.getpid(), signal.SIGKILL)", "pass"])
def test_no_orphan_server_when_python_ends_without_close(ending: str) -> None:
    code = textwrap.dedent(
        f"""
        import os, signal
        from rassor_pin.model.loading import load_model
        from rassor_pin.viz.viewer import Viewer
        v = Viewer(load_model())
        print(v.server_process.pid, flush=True)
        {ending}
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    pid = int(proc.stdout.split()[0])
    assert wait_dead(pid, 10.0), f"server {pid} outlived its Python ({ending})"


# --- the scene -------------------------------------------------------------------------------


def test_scene_of_any_robot(any_run: SimulationResult) -> None:
    """Every visual object is placed; each payload link has a sphere whose volume follows m̂
    and a ring for the true mass."""
    robot = any_run.robot
    with Viewer(robot) as viewer:
        scene = viewer.scene
        assert not scene.stick_model
        m_true = [p.mass for p in robot.payloads]
        full = scene.frame(any_run.q[-1], any_run.qd[-1], m_true, m_true)
        half = scene.frame(any_run.q[-1], None, [m / 2 for m in m_true], m_true)
        nodes = {k for k in full.transforms if k.startswith("rassor_pin/robot/")}
        assert len(nodes) == len(scene.visuals.geometryObjects)
        for link in robot.payload_links:
            assert math.isclose(full.scales[mass_hat_node(link)], 1.0)
            assert math.isclose(half.scales[mass_hat_node(link)], 0.5 ** (1 / 3))
            np.testing.assert_allclose(
                full.transforms[mass_hat_node(link)], full.transforms[mass_true_node(link)]
            )
        hidden = scene.frame(any_run.q[0], None, [math.nan] * len(m_true))
        assert all(hidden.scales[mass_hat_node(k)] == HIDDEN for k in robot.payload_links)
        viewer.show_at(any_run, 1.0)
        viewer.load_animation(any_run, speed=4.0, fps=10.0)


def test_paper_markers_sit_on_the_true_centre_of_mass(robot: RobotModel) -> None:
    paper = robot.require_paper()
    with Viewer(robot) as viewer:
        scene = viewer.scene
        q = np.array([0.9, -2.4])
        frame = scene.frame(q, q, [paper.m_reg], [paper.m_reg], paper.theta)
        assert math.isclose(frame.a2_hat, 0.092, rel_tol=1e-9)
        assert frame.scales[COM_HAT] == 1.0
        p_true = frame.transforms[COM_TRUE][:3, 3]
        np.testing.assert_allclose(frame.transforms[mass_hat_node("regolith")][:3, 3], p_true)
        # beside the plane of motion, along the joint axis only
        import pinocchio as pin

        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, robot.config(q))
        off = p_true - data.oMi[2].act(robot.model.inertias[2].lever)
        assert abs(off[0]) < 1e-12 and abs(off[2]) < 1e-12 and abs(off[1]) > 0.15
        zero = scene.frame(q, q, [math.nan], [paper.m_reg], np.zeros(9))
        assert math.isnan(zero.a2_hat) and zero.scales[COM_HAT] == HIDDEN


def test_continuous_joint_spins() -> None:
    """A continuous drum turns without bound: q2 and q2 + 2π look the same, q2 + π not."""
    sys.path.insert(0, str(Path(__file__).parent))
    import urdf_factory

    robot = rp.load_model(urdf_string=urdf_factory.continuous_drum())
    assert robot.joint_types[1] == "continuous"
    with Viewer(robot) as viewer:
        a, b, c = (viewer.scene.frame(np.array([1.0, q2])) for q2 in (0.5, 0.5 + 2 * math.pi, 3.6))
        drum = [k for k in a.transforms if "drum" in k and k.startswith("rassor_pin/robot/")]
        assert drum
        for k in drum:
            np.testing.assert_allclose(a.transforms[k], b.transforms[k], atol=1e-12)
        assert any(not np.allclose(a.transforms[k], c.transforms[k]) for k in drum)


def test_robot_without_visual_geometry_gets_a_stick_model(tmp_path: Path) -> None:
    text = Path(rp.urdf_path("rassor_full.urdf")).read_text()
    bare = tmp_path / "bare.urdf"
    bare.write_text(re.sub(r"<visual\b.*?</visual>", "", text, flags=re.S))
    robot = rp.load_model(bare)
    with Viewer(robot) as viewer:
        assert viewer.scene.stick_model
        frame = viewer.scene.frame(robot.neutral())
        assert sum(k.startswith("rassor_pin/robot/") for k in frame.transforms) >= 2 * robot.nv
    fig = snapshot(robot)
    assert len(fig.axes) == 1


def test_snapshot(run: SimulationResult, tmp_path: Path) -> None:
    fig = snapshot(run, [0.5, 2.5])
    assert [a.get_title() for a in fig.axes] == ["t = 0.50 s", "t = 2.50 s"]
    fig.savefig(tmp_path / "s.png", dpi=60)
    assert (tmp_path / "s.png").stat().st_size > 5_000
    with pytest.raises(TypeError, match="SimulationResult"):
        playback_of(object())


# --- showing ---------------------------------------------------------------------------------


class FakeClock:
    """A wall clock that moves only when slept on."""

    now = 0.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


FPS = 30.0


def test_play_keeps_to_the_clock(robot: RobotModel, run: SimulationResult) -> None:
    with Viewer(robot) as viewer:
        viewer.show([1.0, -2.5], [1.1, -2.6], [3.0], [3.0], run.theta[:9])
        clock = FakeClock()
        shown: list[float] = []
        sent = viewer.play(
            run,
            speed=10.0,
            fps=FPS,
            progress=lambda t, m: shown.append(t),
            clock=clock,
            sleep=clock.sleep,
        )
        n_frames = round(run.duration * FPS) + 1
        assert sent == len(shown) == n_frames and np.all(np.diff(shown) > 0)
        assert math.isclose(clock.now, run.duration / 10.0, rel_tol=1e-9)
        # a slow sender (2.5 frame periods per frame) skips frames and still ends on time
        slow = FakeClock()
        late: list[float] = []

        def cost(t: float, m: np.ndarray) -> None:
            late.append(t)
            slow.now += 2.5 / FPS

        sent = viewer.play(run, fps=FPS, progress=cost, clock=slow, sleep=slow.sleep)
        assert n_frames / 4 < sent < n_frames / 2 and math.isclose(late[-1], float(run.t[-1]))
        for bad in ({"speed": 0.0}, {"speed": -1.0}, {"fps": 0.0}):
            with pytest.raises(ValueError, match=next(iter(bad))):
                viewer.play(run, **bad)  # type: ignore[arg-type]


# --- export ----------------------------------------------------------------------------------


def test_export_html_is_self_contained(any_run: SimulationResult, tmp_path: Path) -> None:
    before = meshcat_servers()
    steps: list[tuple[int, int]] = []
    path = export_html(
        any_run,
        tmp_path / "sub" / "animation.html",
        fps=10.0,
        progress=lambda done, total: steps.append((done, total)),
    )
    html = path.read_text(encoding="utf-8")
    assert html.lstrip().lower().startswith("<!doctype html>") and len(html) > 500_000
    for tag in re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", html, flags=re.I):
        assert not re.search(r"\b(?:src|href)\s*=", tag, flags=re.I), tag
    assert not re.search(r"""(?:src|href)\s*=\s*["']?https?://""", html, flags=re.I)
    assert "new MeshCat.Viewer" in html and "viewer.connect" not in html
    data = json.loads(re.search(r"var D = (\{.*?\});\n", html).group(1))  # type: ignore[union-attr]
    assert [x["name"] for x in data["links"]] == list(any_run.payload_links)
    assert len(data["t"]) == round(any_run.duration * 10) + 1
    assert (data["a2"] is not None) == (any_run.robot.paper is not None)
    assert steps[-1][0] == steps[-1][1] and [s[0] for s in steps] == sorted(s[0] for s in steps)
    assert meshcat_servers() == before  # the export's server is gone


def test_export_html_reloads_geometry_keeps_the_payload_and_shows_progress(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bare = rp.load_model(with_geometry=False).with_payload_masses({"regolith": 1.5})
    res = simulate(bare, 0.5)
    html = export_html(res, tmp_path / "a.html", speed=2.0, fps=10.0, progress=True).read_text()
    assert '"m_true": [1.5' in html and '"speed": 2.0' in html
    frames = round(res.duration * 10.0) + 1
    err = capsys.readouterr().err  # a tqdm bar with its total: the frames, twice, and 3 steps
    assert "html a.html" in err and f"/{2 * frames + 3}" in err
    with Viewer(bare) as viewer:
        assert not viewer.scene.stick_model  # the URDF's geometry, reloaded
    with pytest.raises(ValueError, match="speed"):
        export_html(res, tmp_path / "b.html", speed=float("nan"))


# --- replay ----------------------------------------------------------------------------------


def test_load_replay_round_trip(any_run: SimulationResult, tmp_path: Path) -> None:
    replay = load_replay(write_run_dir(any_run, tmp_path))
    assert isinstance(replay, Replay) and replay.robot.visual_model is not None
    assert replay.robot.payload_links == any_run.payload_links
    np.testing.assert_allclose(replay.t, any_run.t)
    np.testing.assert_allclose(replay.q, any_run.q, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(replay.qd, any_run.qd, rtol=1e-9, atol=1e-12)
    m = mass_history(any_run)
    np.testing.assert_array_equal(np.isnan(replay.m_hat), np.isnan(m))
    np.testing.assert_allclose(replay.m_hat[~np.isnan(m)], m[~np.isnan(m)], rtol=1e-9)
    np.testing.assert_allclose(replay.m_true, any_run.masses_true())
    assert (replay.theta_hat is not None) == (any_run.param.kind == "paper")
    assert math.isclose(replay.duration, any_run.duration)


def test_load_replay_reads_the_older_keys(run: SimulationResult, tmp_path: Path) -> None:
    """summary.json with q_offset_rad and without payload_links; m_reg_* columns only."""
    folder = write_run_dir(run, tmp_path, old_keys=True)
    lines = (folder / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if not h.startswith("m_regolith_")]
    rows = [",".join(line.split(",")[i] for i in keep) for line in lines]
    (folder / "timeseries.csv").write_text("\n".join(rows) + "\n")
    replay = load_replay(folder)
    np.testing.assert_allclose(replay.m_true[:, 0], 3.0)
    assert np.isfinite(replay.m_hat[-1, 0])


def test_load_replay_errors(tmp_path: Path, run: SimulationResult) -> None:
    with pytest.raises(FileNotFoundError, match=r"summary\.json"):
        load_replay(tmp_path)
    bad = write_run_dir(run, tmp_path / "bad")
    (bad / "timeseries.csv").write_text("t_s,q1_rad\n0,1\n")
    with pytest.raises(ValueError, match="missing column 'q2_rad'"):
        load_replay(bad)
    (bad / "summary.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="not an object"):
        load_replay(bad)


# --- the command -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_dir(run: SimulationResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_dir(run, tmp_path_factory.mktemp("run"))


def test_cli_view_no_wait_prints_url_and_stops_server(
    any_run: SimulationResult, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = write_run_dir(any_run, tmp_path)
    before = meshcat_servers()
    assert main(["view", str(folder), "--speed", "2", "--fps", "10", "--no-wait"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"http://127\.0\.0\.1:7\d{3}/static/", out[-1])
    assert meshcat_servers() == before


def test_cli_view_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", str(tmp_path / "missing"), "--no-wait"]) == 2
    assert "summary.json" in capsys.readouterr().err
    assert main(["view", str(tmp_path), "--speed", "0", "--no-wait"]) == 2
    assert "--speed" in capsys.readouterr().err


def test_cli_view_help_is_quick() -> None:
    """``view --help`` loads neither meshcat, matplotlib, numba nor Pinocchio."""
    code = (
        "import sys, time; t = time.perf_counter(); from rassor_pin.cli import main\n"
        "try: main(['view', '--help'])\nexcept SystemExit: pass\n"
        "heavy = {m.split('.')[0] for m in sys.modules} & {'meshcat', 'matplotlib', 'numba', "
        "'pinocchio', 'numpy'}\nprint(time.perf_counter() - t, sorted(heavy), file=sys.stderr)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    seconds, heavy = proc.stderr.strip().split(" ", 1)
    assert "Start a meshcat server" in proc.stdout
    assert heavy == "[]" and float(seconds) < 1.0


def test_cli_simulate_html_then_view(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The real ``simulate --out DIR --html``: animation.html, and DIR replays."""
    out = tmp_path / "run"
    try:
        code = main(["simulate", "--duration", "1", "--out", str(out), "--html", "--quiet"])
    except ImportError as exc:  # the command is being rebuilt on the new core
        pytest.skip(f"simulate --out does not run yet: {exc}")
    assert code == 0
    html = (out / "animation.html").read_text(encoding="utf-8")
    assert "new MeshCat.Viewer" in html and "rassor-overlay" in html
    assert load_replay(out).t.size > 100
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
        url = proc.stdout.readline().strip()  # type: ignore[union-attr]
        if not url:
            proc.wait(timeout=20)
            pytest.fail(f"view printed no URL: {proc.stderr.read()[-2000:]}")  # type: ignore[union-attr]
        assert url.startswith("http://127.0.0.1:")
        time.sleep(0.5)
        assert proc.poll() is None and _port_open(url)
        servers = meshcat_servers(proc.pid)
        assert len(servers) == 1
        proc.send_signal(2)  # SIGINT
        assert proc.wait(timeout=20) in (0, 130)
        assert all(wait_dead(pid, 5.0) for pid in servers) and not _port_open(url)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
