"""The robot as a person sees it: headless Chromium renders the exported HTML and the live viewer.

Each check takes two screenshots at two moments of a run and asserts that the robot is drawn
(the URDF's arm orange and drum blue are among the pixels, whatever the shading) and that it
moved between them. Needs Debian's ``chromium`` (``apt-get install -y chromium``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from replay_files import (
    ARM_ORANGE,
    CHROMIUM,
    DRUM_BLUE,
    EST_MAGENTA,
    TRUE_YELLOW,
    chromium_available,
    colour_mask,
    screenshot,
)

from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.model.loading import RobotModel, load_model
from rassor_pin.sim.simulation import SimulationResult, simulate
from rassor_pin.viz.visualization import Viewer, export_html

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not chromium_available(),
        reason=f"{CHROMIUM} is absent (Debian: apt-get update && apt-get install -y chromium)",
    ),
]

T_EARLY, T_LATE = 0.4, 2.8
"""The two moments [s]: the arm is still far from q_d early on, near it later."""
MIN_PIXELS = 400
"""Fewest pixels of each URDF colour in an 800×600 shot for the link to count as drawn."""
MIN_MOVED = 300
"""Fewest pixels of arm or drum colour that must differ between the two shots."""


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_model()


@pytest.fixture(scope="module")
def run(robot: RobotModel) -> SimulationResult:
    return simulate(robot, paper_trajectory(), duration=3.0)


@pytest.fixture(scope="module")
def page(run: SimulationResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_html(run, tmp_path_factory.mktemp("html") / "animation.html")


def _check_drawn_and_moved(a: Path, b: Path) -> None:
    masks = {}
    for shot in (a, b):
        orange = colour_mask(shot, ARM_ORANGE)
        blue = colour_mask(shot, DRUM_BLUE)
        assert orange.sum() >= MIN_PIXELS, f"{shot}: the arm's orange is missing ({orange.sum()})"
        assert blue.sum() >= MIN_PIXELS, f"{shot}: the drum's blue is missing ({blue.sum()})"
        masks[shot] = orange | blue
    moved = int(np.logical_xor(masks[a], masks[b]).sum())
    assert moved >= MIN_MOVED, f"the robot did not move between {a.name} and {b.name} ({moved})"


def _check_markers(early: Path, late: Path) -> None:
    """The true centre of mass is always marked; the estimate once eq. (17) is identifiable
    (θ̂ is still zero at T_EARLY, far from it but finite at T_LATE)."""
    for shot in (early, late):
        assert colour_mask(shot, TRUE_YELLOW).sum() >= 100, f"{shot}: no true-CoM marker"
    assert colour_mask(early, EST_MAGENTA).sum() == 0, "estimate shown before identifiable"
    assert colour_mask(late, EST_MAGENTA).sum() >= 20, "the estimated CoM marker is missing"


def test_exported_html_shows_the_robot_moving(page: Path, tmp_path: Path) -> None:
    early = screenshot(f"{page.as_uri()}#t={T_EARLY}", tmp_path / "html_early.png")
    late = screenshot(f"{page.as_uri()}#t={T_LATE}", tmp_path / "html_late.png")
    _check_drawn_and_moved(early, late)
    _check_markers(early, late)


def test_exported_html_plays_by_itself(page: Path, tmp_path: Path) -> None:
    """Without #t= the animation plays on opening (Chromium's virtual clock drives it)."""
    a = screenshot(page.as_uri(), tmp_path / "play_a.png", budget_ms=400)
    b = screenshot(page.as_uri(), tmp_path / "play_b.png", budget_ms=2600)
    _check_drawn_and_moved(a, b)


def test_live_viewer_shows_the_robot_moving(
    robot: RobotModel, run: SimulationResult, tmp_path: Path
) -> None:
    with Viewer(robot) as viewer:
        viewer.show_at(run, T_EARLY)
        early = screenshot(viewer.url, tmp_path / "live_early.png", budget_ms=2000)
        viewer.show_at(run, T_LATE)
        late = screenshot(viewer.url, tmp_path / "live_late.png", budget_ms=2000)
    _check_drawn_and_moved(early, late)
    _check_markers(early, late)
