"""The plant's RK4 step: its fast path (no Coulomb sign switch) is the general path."""

from __future__ import annotations

import numpy as np
import pytest

from rassor_pin.model.loading import load_model
from rassor_pin.sim.plant import Plant

H = 1e-3


@pytest.fixture(scope="module")
def rassor_full():
    """Both drums: 4 joints in two chains (a tree)."""
    return load_model("rassor_full.urdf", with_geometry=False)


def _fast_equals_switching(robot, rng, rest_q: np.ndarray) -> None:
    """Bit for bit, for states that stay smooth, reverse, start at rest or stop."""
    plant = Plant(robot)
    assert plant.has_coulomb
    n = robot.nv
    cases = [
        (rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-20, 20, n)) for _ in range(50)
    ]
    small = np.where(np.arange(n) % 2 == 0, 1e-4, -1e-4)
    cases += [(rest_q, small, np.where(np.arange(n) % 2 == 0, -30.0, 30.0))]
    cases += [
        (
            rest_q,
            np.where(np.arange(n) % 2 == 0, 0.0, 0.3),
            np.full(n, 5.0) * (np.arange(n) % 2 == 0),
        )
    ]
    reversed_ = 0
    for q, v, tau in cases:
        fast = plant._step_one(q, v, tau, H)
        general = plant._step_switching(q, v, tau, H)
        for a, b in zip(fast, general, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"{q=} {v=} {tau=}")
        reversed_ += bool(np.any(np.sign(fast[1]) * np.sign(v) < 0) or np.any(v == 0))
    assert reversed_ >= 2, f"{reversed_=}"


def test_fast_path_equals_switching_path(robot, rng):
    _fast_equals_switching(robot, rng, np.array([1.0, -2.5]))


def test_fast_path_equals_switching_path_on_a_tree(rassor_full, rng):
    _fast_equals_switching(rassor_full, rng, np.array([1.0, -2.5, -1.0, 2.5]))


@pytest.mark.parametrize("which", ["paper", "rassor_full"])
def test_payload_masses_set_in_the_plant(which, robot, rassor_full, rng):
    """set_payload_masses gives the dynamics of the robot loaded with those masses, and
    leaves the robot's own model alone."""
    r = robot if which == "paper" else rassor_full
    masses = {link: 0.4 + 1.3 * k for k, link in enumerate(r.payload_links)}
    plant = Plant(r, variable_payload=True)
    plant.set_payload_masses(np.array([masses[link] for link in r.payload_links]))
    loaded = Plant(r.with_payload_masses(masses))
    original = Plant(r)
    n, differs = r.nv, 0
    for _ in range(10):
        q, v, tau = rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-20, 20, n)
        sgn = np.sign(v)
        a = plant.accel(q, v, tau, sgn)
        np.testing.assert_allclose(a, loaded.accel(q, v, tau, sgn), rtol=1e-12, atol=1e-12)
        differs += not np.allclose(a, original.accel(q, v, tau, sgn), rtol=1e-6)
    assert differs == 10
    assert r.payload_masses() == {link: 3.0 for link in r.payload_links}  # unchanged


def test_step_returns_fresh_arrays(robot):
    """The state handed back is the caller's to keep (not a view of the workspace)."""
    plant = Plant(robot)
    q, v = plant.step(np.array([1.0, -2.5]), np.array([0.1, 0.2]), np.zeros(2), H, 1)
    q_keep, v_keep = q.copy(), v.copy()
    plant.step(q, v, np.array([3.0, 3.0]), H, 1)
    np.testing.assert_array_equal(q, q_keep)
    np.testing.assert_array_equal(v, v_keep)
