"""Shared fixtures: the shipped robot, a seeded generator, URDF files in tmp_path."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for `import urdf_factory`

import urdf_factory

from rassor_pin.model.loading import load_model
from rassor_pin.model.robot import RobotModel

SEED = 12345
N_STATES = 20
"""Random (q, q̇, q̈) per check."""

DOUBLE_PENDULUM_GRAVITY = 9.81
DOUBLE_PENDULUM_OFFSET = (math.pi / 2, 0.0)


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    """The shipped urdf/rassor.urdf (Table 1), lunar gravity, no geometry."""
    return load_model(with_geometry=False)


@pytest.fixture(scope="session")
def inertia_robot() -> RobotModel:
    """The yourdfpy variant with real inertias, a motor, other sizes and friction."""
    return load_model(urdf_string=urdf_factory.inertia_variant(), with_geometry=False)


@pytest.fixture(scope="session")
def double_pendulum() -> RobotModel:
    """example-robot-data's double pendulum, q_paper = q_urdf + (π/2, 0), g = 9.81."""
    return load_model(
        urdf_factory.DOUBLE_PENDULUM_URDF,
        DOUBLE_PENDULUM_GRAVITY,
        q_offset=DOUBLE_PENDULUM_OFFSET,
        with_geometry=False,
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(SEED)


@pytest.fixture
def write_urdf(tmp_path: Path) -> Callable[..., Path]:
    """``write_urdf(text, name="robot.urdf")`` writes a URDF into tmp_path, returns its path."""

    def write(text: str, name: str = "robot.urdf") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture
def states(rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """N_STATES random (q [rad], q̇ [rad/s], q̈ [rad/s²]), all quadrants and both signs."""
    return [
        (rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2))
        for _ in range(N_STATES)
    ]
