"""The robot as a person sees it: headless Chromium renders the exported HTML and the live
viewer of each shipped robot.

Each check takes screenshots at two moments of a run and asserts that the robot is drawn (the
colours of its URDF's moving links are among the pixels, whatever the shading), that it moved
between them, and that the payload markers show. Needs Debian's ``chromium``
(``apt-get install -y chromium``); skipped without it.
"""

from __future__ import annotations

import colorsys
import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

import rassor_pin as rp
from rassor_pin.control.trajectory import CosineTrajectory
from rassor_pin.model.robot import RobotModel
from rassor_pin.sim.simulation import SimulationResult
from rassor_pin.viz.scene import EST_RGB, TRUE_RGB
from rassor_pin.viz.visualization import Viewer, export_html

CHROMIUM = "/usr/bin/chromium"
ROBOTS = {"rassor.urdf": 1.65, "rassor_full.urdf": 1.65, "excavator_3dof.urdf": 9.81}
"""Shipped robot → gravity [m/s²]."""

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)),
        reason=f"{CHROMIUM} is absent (Debian: apt-get update && apt-get install -y chromium)",
    ),
]

T_EARLY, T_LATE = 0.4, 2.8
"""The two moments [s]: the arm is still far from q_d early on, near it later."""
MIN_PIXELS = 300
"""Fewest pixels of a link colour in an 800×600 shot for the link to count as drawn."""
MIN_MOVED = 200
"""Fewest pixels of the links' colours that must differ between the two shots."""


def screenshot(url: str, out: Path, budget_ms: int = 2500, live: bool = False) -> Path:
    """A headless-Chromium screenshot (800 × 600, software WebGL), killed on time-out. A
    ``live`` page (the viewer's websocket stays open) needs every compositor stage run before
    the shot, or the virtual clock never reaches its budget."""
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    args = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--enable-unsafe-swiftshader",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        f"--screenshot={out}",
        "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}",
        *(["--run-all-compositor-stages-before-draw"] if live else []),
        url,
    ]
    proc = subprocess.Popen(
        args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        _, err = proc.communicate(timeout=90)
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # any helper left behind
        shutil.rmtree(profile, ignore_errors=True)
    if not out.is_file():
        raise RuntimeError(f"no screenshot from chromium (exit {proc.returncode}): {err[-2000:]!r}")
    return out


def colour_mask(png: Path, rgb: tuple[float, ...], hue_tol_deg: float = 12.0) -> np.ndarray:
    """Pixels whose hue is within ``hue_tol_deg`` of ``rgb``'s and strongly coloured
    (shading changes brightness, not hue)."""
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0
    mx, mn = img.max(axis=2), img.min(axis=2)
    delta = mx - mn
    sat = np.where(mx > 0, delta / np.maximum(mx, 1e-9), 0.0)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    d = np.maximum(delta, 1e-9)
    hue = np.where(mx == r, ((g - b) / d) % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4))
    target = colorsys.rgb_to_hsv(*rgb[:3])[0] * 360.0
    diff = np.abs((hue * 60.0 - target + 180.0) % 360.0 - 180.0)
    return (diff < hue_tol_deg) & (sat > 0.5) & (mx > 0.25)


def link_colours(robot: RobotModel) -> list[tuple[float, ...]]:
    """The strongly coloured URDF colours of the moving links."""
    out: list[tuple[float, ...]] = []
    for go in robot.visual_model.geometryObjects:  # type: ignore[union-attr]
        rgb = tuple(float(c) for c in go.meshColor[:3])
        _, s, v = colorsys.rgb_to_hsv(*rgb)
        if go.parentJoint > 0 and s > 0.6 and v > 0.4 and rgb not in out:
            out.append(rgb)
    return out


def trajectory(robot: RobotModel) -> CosineTrajectory:
    if robot.paper is not None:
        return rp.paper_trajectory()
    lo, hi = robot.position_limits
    mid = np.where(np.isfinite(lo + hi), 0.5 * (lo + hi), 0.0)
    terms = [[(0.3, 1.5 + 0.3 * i, 0.0)] for i in range(robot.nv)]
    return CosineTrajectory.from_terms(mid, *terms)


@pytest.fixture(scope="module", params=list(ROBOTS))
def run(request: pytest.FixtureRequest) -> SimulationResult:
    robot = rp.load_model(request.param, ROBOTS[request.param])
    return rp.simulate(robot, trajectory(robot), duration=3.0)


@pytest.fixture(scope="module")
def page(run: SimulationResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_html(run, tmp_path_factory.mktemp("html") / "animation.html")


def _check_drawn_and_moved(robot: RobotModel, a: Path, b: Path) -> None:
    colours = link_colours(robot)
    assert colours, f"{robot.name} has no coloured moving link to look for"
    masks = {}
    for shot in (a, b):
        found = [colour_mask(shot, c) for c in colours]
        counts = [int(m.sum()) for m in found]
        assert max(counts) >= MIN_PIXELS, (
            f"{shot}: the links' colours {colours} are missing {counts}"
        )
        masks[shot] = np.logical_or.reduce(found)
    moved = int(np.logical_xor(masks[a], masks[b]).sum())
    assert moved >= MIN_MOVED, f"{robot.name} did not move between {a.name} and {b.name} ({moved})"


def _check_markers(late: Path) -> None:
    """Once the masses are identifiable, each link's magenta sphere and yellow ring show."""
    assert colour_mask(late, TRUE_RGB).sum() >= 40, f"{late}: no true-mass ring"
    assert colour_mask(late, EST_RGB).sum() >= 40, f"{late}: no mass sphere"


def test_exported_html_shows_the_robot_moving(
    run: SimulationResult, page: Path, tmp_path: Path
) -> None:
    early = screenshot(f"{page.as_uri()}#t={T_EARLY}", tmp_path / "html_early.png")
    late = screenshot(f"{page.as_uri()}#t={T_LATE}", tmp_path / "html_late.png")
    _check_drawn_and_moved(run.robot, early, late)
    _check_markers(late)


def test_exported_html_plays_by_itself(run: SimulationResult, page: Path, tmp_path: Path) -> None:
    """Without #t= the animation plays on opening (Chromium's virtual clock drives it)."""
    a = screenshot(page.as_uri(), tmp_path / "play_a.png", budget_ms=400)
    b = screenshot(page.as_uri(), tmp_path / "play_b.png", budget_ms=2600)
    _check_drawn_and_moved(run.robot, a, b)


def test_live_viewer_shows_the_robot_moving(run: SimulationResult, tmp_path: Path) -> None:
    with Viewer(run.robot) as viewer:
        viewer.show_at(run, T_EARLY)
        early = screenshot(viewer.url, tmp_path / "live_early.png", 2000, live=True)
        viewer.show_at(run, T_LATE)
        late = screenshot(viewer.url, tmp_path / "live_late.png", 2000, live=True)
    _check_drawn_and_moved(run.robot, early, late)
    _check_markers(late)


def test_the_paper_arm_shows_its_centres_of_mass(tmp_path: Path) -> None:
    """On the paper's arm the estimated centre of mass appears once θ̂ identifies it (θ̂ is
    still zero at T_EARLY, finite at T_LATE)."""
    robot = rp.load_model()
    res = rp.simulate(robot, rp.paper_trajectory(), duration=3.0)
    page = export_html(res, tmp_path / "paper.html")
    early = screenshot(f"{page.as_uri()}#t={T_EARLY}", tmp_path / "early.png")
    late = screenshot(f"{page.as_uri()}#t={T_LATE}", tmp_path / "late.png")
    assert colour_mask(early, TRUE_RGB).sum() >= 40  # the true centre of mass and ring
    assert colour_mask(late, EST_RGB).sum() > colour_mask(early, EST_RGB).sum()


def test_a_robot_without_geometry_shows_its_stick_model(tmp_path: Path) -> None:
    import re

    text = Path(rp.urdf_path("rassor_full.urdf")).read_text()
    bare = tmp_path / "bare.urdf"
    bare.write_text(re.sub(r"<visual\b.*?</visual>", "", text, flags=re.S))
    robot = rp.load_model(bare)
    res = rp.simulate(robot, trajectory(robot), duration=3.0)
    page = export_html(res, tmp_path / "stick.html")
    a = screenshot(f"{page.as_uri()}#t={T_EARLY}", tmp_path / "a.png")
    b = screenshot(f"{page.as_uri()}#t={T_LATE}", tmp_path / "b.png")
    orange = (0.95, 0.45, 0.10)  # the stick model's first body
    assert colour_mask(a, orange).sum() >= 100 and colour_mask(b, orange).sum() >= 100
    assert np.logical_xor(colour_mask(a, orange), colour_mask(b, orange)).sum() >= 50
