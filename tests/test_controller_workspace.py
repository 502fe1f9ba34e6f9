"""The controller's hot path: a preallocated workspace, no array allocated per step, any
:class:`Trajectory`, and the same torque as the regressors it is built from."""

from __future__ import annotations

import itertools
import sys
import tracemalloc

import numpy as np
import pinocchio as pin

from rassor_pin.control.controller import Gains, ICLController
from rassor_pin.control.trajectory import Trajectory, paper_trajectory
from rassor_pin.dynamics.regressor import BASIS_INPUTS, Regressor

LIVE_BYTES = 96
"""Traced memory [B] above the step's start, read at each of the step's six regressor calls
and at its ICL update (both stubbed): measured 0-64 B (interpreter transients). An array
the step allocated and still holds shows at once: a (2,) array is 128 B, a (2, 9) one 256."""
OVER_FRACTION = 0.01
"""Fraction of the steps allowed over :data:`LIVE_BYTES`: the interpreter now and then
allocates a small object once (a 64 B tuple when a free list runs dry, depending on the tests
run before); measured 0-0.1 %. An allocation per step is over in every step."""
PEAK_BYTES = 1024
"""Peak traced memory [B] above the start over all the steps: measured 684-876 B, of which
236 B is the test's own loop, the rest argument tuples of the compiled calls."""
NET_BLOCKS = 100
"""Net change of the interpreter's allocated blocks over 2000 steps (measured 1-3): a leak
of one object per step would be >= 2000."""
STEPS = 2000


def _controller(robot, **kw):  # type: ignore[no-untyped-def]
    return ICLController(
        Regressor(robot), paper_trajectory(), Gains(), theta_hat0=robot.theta, **kw
    )


def _inputs(n: int):  # type: ignore[no-untyped-def]
    """Per-step (t, q, q̇) near the paper trajectory, built before any measurement."""
    t = np.arange(n) * 1e-3
    qd, dqd, _ = paper_trajectory().evaluate(t)
    q = qd + 1e-3 * np.sin(5.0 * t)[:, None]
    return [float(x) for x in t], [q[k] for k in range(n)], [dqd[k] for k in range(n)]


class _Probe:
    """Reads the traced memory from inside the step: at each (stubbed) regressor call and,
    optionally, at the (stubbed) ICL update, into preallocated arrays."""

    def __init__(self, ctrl, q: np.ndarray, n: int, stub_update: bool) -> None:  # type: ignore[no-untyped-def]
        reg = ctrl.regressor
        outs = [
            pin.computeJointTorqueRegressor(reg.pin_model, reg.pin_data, q, v, a)
            for v, a in BASIS_INPUTS
        ]
        self.live = np.zeros(8 * n, dtype=np.int64)
        self.pos = np.zeros(1, dtype=np.int64)
        self.start = 0
        cycle = itertools.cycle(outs)
        get = tracemalloc.get_traced_memory

        def regressor(m, d, q, v, a):  # type: ignore[no-untyped-def]
            self.live[self.pos[0]] = get()[0] - self.start
            self.pos[0] += 1
            return next(cycle)

        # Pinocchio's binding returns a new 2 × 20 array per call: the one allocation of a
        # step that is not the controller's.
        ctrl._torque_regressor = regressor
        if stub_update:
            theta = ctrl.theta_hat

            def update(*args):  # type: ignore[no-untyped-def]
                self.live[self.pos[0]] = get()[0] - self.start
                self.pos[0] += 1
                return theta

            ctrl.estimator.update = update

    def run(self, ctrl, ts, qs, dqs) -> tuple[float, int, int]:  # type: ignore[no-untyped-def]
        """(fraction of steps over LIVE_BYTES at a probe, peak bytes, net allocated blocks)."""
        tracemalloc.start()
        try:
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            blocks = sys.getallocatedblocks()
            for t, q, dq in zip(ts, qs, dqs, strict=True):
                self.start = tracemalloc.get_traced_memory()[0]
                ctrl.step(t, q, dq)
            peak = tracemalloc.get_traced_memory()[1] - base
            net = sys.getallocatedblocks() - blocks
        finally:
            tracemalloc.stop()
        per_step = self.live[: self.pos[0]].reshape(len(ts), -1).max(axis=1)
        return float(np.mean(per_step > LIVE_BYTES)), peak, net


def _check(robot, stub_update: bool, **kw) -> None:  # type: ignore[no-untyped-def]
    ctrl = _controller(robot, **kw)
    ts, qs, dqs = _inputs(STEPS + 500)
    for k in range(500):  # compile, fill the window
        ctrl.step(ts[k], qs[k], dqs[k])
    probe = _Probe(ctrl, qs[0], STEPS, stub_update)
    over, peak, net = probe.run(ctrl, ts[500:], qs[500:], dqs[500:])
    assert probe.pos[0] == (7 if stub_update else 6) * STEPS
    assert over <= OVER_FRACTION, f"{over=} of the steps hold > {LIVE_BYTES} B"
    assert peak <= PEAK_BYTES, f"{peak=} B"
    assert abs(net) <= NET_BLOCKS, f"{net=}"


def test_controller_arithmetic_allocates_nothing(robot):
    """Everything but Pinocchio and the ICL update (see the next test)."""
    _check(robot, stub_update=True, tau_limit=np.array([40.0, 40.0]))


def test_step_with_icl_update_allocates_nothing(robot):
    _check(robot, stub_update=False)


def test_outputs_are_the_workspace(robot):
    """τ, e, r, q_d are the same arrays every step (views of one buffer), updated in place."""
    ctrl = _controller(robot)
    ts, qs, dqs = _inputs(3)
    ids = [id(a) for a in (ctrl.tau, ctrl.e, ctrl.r, ctrl.qd, ctrl.dqd, ctrl.applied)]
    taus = []
    for t, q, dq in zip(ts, qs, dqs, strict=True):
        tau = ctrl.step(t, q, dq)
        assert tau is ctrl.tau
        taus.append(tau.copy())
    assert ids == [id(a) for a in (ctrl.tau, ctrl.e, ctrl.r, ctrl.qd, ctrl.dqd, ctrl.applied)]
    assert not np.array_equal(taus[0], taus[2])
    qd, dqd, _ = paper_trajectory()(ts[-1])
    np.testing.assert_array_equal(ctrl.qd, qd)
    np.testing.assert_array_equal(ctrl.dqd, dqd)
    np.testing.assert_array_equal(ctrl.e, qd - qs[-1])


def test_measured_torque_may_be_the_last_return(robot):
    """Passing the returned (workspace) τ back as the measured torque is the default path."""
    a, b = _controller(robot), _controller(robot)
    ts, qs, dqs = _inputs(300)
    tau_b = None
    for t, q, dq in zip(ts, qs, dqs, strict=True):
        a.step(t, q, dq)
        tau_b = b.step(t, q, dq, tau_b)
    np.testing.assert_array_equal(a.theta_hat, b.theta_hat)


def test_clipped_command_is_applied(robot):
    ctrl = _controller(robot, tau_limit=np.array([0.5, 0.25]))
    ts, qs, dqs = _inputs(2)
    ctrl.step(ts[1], qs[1] + 0.3, dqs[1])
    np.testing.assert_array_equal(ctrl.applied, np.clip(ctrl.tau, [-0.5, -0.25], [0.5, 0.25]))
    assert np.any(ctrl.applied != ctrl.tau), f"{ctrl.tau=}"


class _Hold:
    """A constant set point: a Trajectory that is no CosineTrajectory."""

    def __init__(self, q: np.ndarray) -> None:
        self.q = np.asarray(q, dtype=float)

    def evaluate_into(self, t: float, out: np.ndarray) -> None:
        out[0] = self.q
        out[1:] = 0.0


def test_any_trajectory_protocol_object(robot):
    hold = _Hold(np.array([1.0, -2.5]))
    assert isinstance(hold, Trajectory) and isinstance(paper_trajectory(), Trajectory)
    reg = Regressor(robot)
    ctrl = ICLController(reg, hold, Gains(), theta_hat0=robot.theta)
    z = np.zeros(2)
    tau = ctrl.step(0.0, hold.q, z)
    # on the set point, at rest: τ = G(q) + F (Coulomb sign 0) = the inverse dynamics
    np.testing.assert_allclose(tau, reg.rnea(hold.q, z, z) + reg.friction(z), atol=1e-12)


def test_evaluate_into_matches_call():
    traj = paper_trajectory()
    out = np.empty((3, 2))
    for t in (0.0, 0.37, 12.5):
        traj.evaluate_into(t, out)
        np.testing.assert_array_equal(out, np.array(traj(t)))
