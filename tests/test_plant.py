"""The plant's RK4 step: its fast path (no Coulomb sign switch) is the general path."""

from __future__ import annotations

import numpy as np

from rassor_pin.sim.simulation import _Plant

H = 1e-3


def test_fast_path_equals_switching_path(robot, rng):
    """Bit for bit, for states that stay smooth, reverse, start at rest or stop."""
    plant = _Plant(robot)
    assert plant.has_coulomb
    cases = [
        (rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2), rng.uniform(-20, 20, 2)) for _ in range(50)
    ]
    cases += [(np.array([1.0, -2.5]), np.array([1e-4, -1e-4]), np.array([-30.0, 30.0]))]
    cases += [(np.array([1.0, -2.5]), np.array([0.0, 0.3]), np.array([5.0, 0.0]))]
    reversed_ = 0
    for q, v, tau in cases:
        fast = plant._step_one(q, v, tau, H)
        general = plant._step_switching(q, v, tau, H)
        for a, b in zip(fast, general, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"{q=} {v=} {tau=}")
        reversed_ += bool(np.any(np.sign(fast[1]) * np.sign(v) < 0) or np.any(v == 0))
    assert reversed_ >= 2, f"{reversed_=}"


def test_step_returns_fresh_arrays(robot):
    """The state handed back is the caller's to keep (not a view of the workspace)."""
    plant = _Plant(robot)
    q, v = plant.step(np.array([1.0, -2.5]), np.array([0.1, 0.2]), np.zeros(2), H, 1)
    q_keep, v_keep = q.copy(), v.copy()
    plant.step(q, v, np.array([3.0, 3.0]), H, 1)
    np.testing.assert_array_equal(q, q_keep)
    np.testing.assert_array_equal(v, v_keep)
