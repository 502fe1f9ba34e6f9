"""The controller's hot path: a preallocated workspace, nothing allocated per step but
Pinocchio's own returned arrays, any :class:`Trajectory`, refused inputs that change nothing,
and the same torque as an independent evaluation of eq. (15)."""

from __future__ import annotations

import math
import sys
import tracemalloc

import numpy as np
import pinocchio as pin
import pytest

from rassor_pin.control.controller import Gains, ICLController
from rassor_pin.control.trajectory import CosineTrajectory, Trajectory, paper_trajectory
from rassor_pin.dynamics import paper
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.model.loading import load_model

LIVE_BYTES = 96
"""Traced memory [B] above the step's start, read just before each of the step's Pinocchio
calls and after the step: measured 48 B (interpreter transients: the probe's own integer). An
array the step allocated and still holds shows at once: a (2,) array is 128 B, a (2, 9) one
256."""
OVER_FRACTION = 0.01
"""Fraction of the steps allowed over :data:`LIVE_BYTES`: the interpreter now and then
allocates a small object once (a 64 B tuple when a free list runs dry, depending on the tests
run before); measured 0-0.1 %. An allocation per step is over in every step."""
PEAK_BYTES = 1024
"""Peak traced memory [B] above the start over all the steps, Pinocchio's returned array (one
alive at a time: 416 B for two joints, 1376 B for four) not counted: measured 620 B with
Pinocchio stubbed, 284 B with it (the test's own loop, the probe, the calls' argument
tuples)."""
NET_BLOCKS = 100
"""Net change of the interpreter's allocated blocks over the steps (measured 2): a leak of
one object per step would be >= :data:`STEPS`."""
STEPS = 2000
WARMUP = 500
"""Steps before the measurement (compile, fill the window, the stack)."""
ATOL_TAU = 1e-13
"""τ (and Y2) of the fused step against the independent evaluation, relative to their largest
entry (rounding of the same sums in another order; measured <= 2.2e-16)."""
ATOL_ROWS = 1e-12
"""The step's momentum and Y4 rows against the Regressor's, relative to their largest entry
(measured 0 under the same plan, <= 7e-15 direct against polar)."""


@pytest.fixture(scope="module")
def rassor_full():
    """Both drums: 4 joints, base parameters, the direct plan."""
    return load_model("rassor_full.urdf", with_geometry=False)


def _cosines(robot) -> CosineTrajectory:  # type: ignore[no-untyped-def]
    """Mid-range offsets and two cosines per joint at joint-specific frequencies, well inside
    the position and velocity limits."""
    lo, hi = robot.position_limits
    lo, hi = np.maximum(lo, -3.0), np.minimum(hi, 3.0)
    offsets, terms = [], []
    for i in range(robot.nv):
        w = (0.7 + 0.31 * i, 1.9 + 0.43 * i)
        a = min(0.2 * (hi[i] - lo[i]), 0.6 * robot.velocity_limit[i] / sum(w), 0.6)
        offsets.append(0.5 * (lo[i] + hi[i]))
        terms.append([(0.6 * a, w[0], 0.0), (0.4 * a, w[1], 0.3 * i)])
    return CosineTrajectory.from_terms(offsets, *terms)


def _paper_controller(robot, trajectory=None, **kw) -> ICLController:  # type: ignore[no-untyped-def]
    traj = paper_trajectory() if trajectory is None else trajectory
    return ICLController(robot, traj, Gains(), theta_hat0=robot.paper.theta, **kw)


def _controller(robot, trajectory=None, **kw) -> ICLController:  # type: ignore[no-untyped-def]
    """The paper's set-up on its robot, else the robot's defaults started at its θ."""
    if robot.paper is not None:
        return _paper_controller(robot, trajectory, **kw)
    reg = Regressor(robot)
    traj = _cosines(robot) if trajectory is None else trajectory
    return ICLController(robot, traj, regressor=reg, theta_hat0=reg.param.theta_of(robot), **kw)


def _inputs(trajectory, n: int):  # type: ignore[no-untyped-def]
    """Per-step (t, q, q̇) near the trajectory, built before any measurement."""
    t = np.arange(n) * 1e-3
    qd, dqd, _ = trajectory.evaluate(t)
    q = qd + 1e-3 * np.sin(5.0 * t)[:, None]
    return [float(x) for x in t], [q[k].copy() for k in range(n)], [dqd[k].copy() for k in range(n)]


def _pinocchio_array_bytes(ctrl: ICLController) -> int:
    """Traced size [B] of one array returned by the step's Pinocchio call."""
    reg = ctrl.regressor
    ev = reg.polar_evals if reg.plan == "polar" else reg.direct_evals
    d, v, a = ev._items[0]
    config = reg.robot.config(np.zeros(reg.n))
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        out = pin.computeJointTorqueRegressor(reg.model, d, config, v, a)
        size = tracemalloc.get_traced_memory()[0] - before
        del out
    finally:
        tracemalloc.stop()
    assert size >= 8 * reg.n * 10 * reg.n, f"{size=}"  # its data at least
    return size


class _Probe:
    """Reads the traced memory from inside the step, just before each Pinocchio call (the
    step's only calls out of compiled code), and after the step, into preallocated arrays."""

    def __init__(self, ctrl: ICLController, steps: int, call_pinocchio: bool) -> None:
        reg = ctrl.regressor
        self.calls = reg.n_calls
        self.live = np.zeros((self.calls + 1) * steps, dtype=np.int64)
        self.pos = np.zeros(1, dtype=np.int64)
        self.start = 0
        real = pin.computeJointTorqueRegressor
        get = tracemalloc.get_traced_memory

        def regressor(m, d, q, v, a):  # type: ignore[no-untyped-def]
            self.live[self.pos[0]] = get()[0] - self.start
            self.pos[0] += 1
            if call_pinocchio:
                real(m, d, q, v, a)  # its returned array is dropped at once, as in the step

        # without Pinocchio the kernels read the regressors the last real call left: the
        # arithmetic is the same, only the numbers are stale
        if reg.plan == "polar":
            ctrl._pin_call = regressor
        else:
            reg.direct_evals.f = regressor

    def run(self, ctrl, ts, qs, dqs) -> tuple[float, int, int]:  # type: ignore[no-untyped-def]
        """(fraction of steps over LIVE_BYTES at a probe, peak bytes, net allocated blocks)."""
        get = tracemalloc.get_traced_memory
        tracemalloc.start()
        try:
            base = get()[0]
            tracemalloc.reset_peak()
            blocks = sys.getallocatedblocks()
            for t, q, dq in zip(ts, qs, dqs, strict=True):
                self.start = get()[0]
                ctrl.step(t, q, dq)
                self.live[self.pos[0]] = get()[0] - self.start
                self.pos[0] += 1
            peak = get()[1] - base
            net = sys.getallocatedblocks() - blocks
        finally:
            tracemalloc.stop()
        per_step = self.live[: self.pos[0]].reshape(len(ts), -1).max(axis=1)
        return float(np.mean(per_step > LIVE_BYTES)), peak, net


def _check(ctrl: ICLController, call_pinocchio: bool) -> None:
    traj = ctrl.trajectory
    ts, qs, dqs = _inputs(traj, STEPS + WARMUP)
    for k in range(WARMUP):  # compile, fill the window
        ctrl.step(ts[k], qs[k], dqs[k])
    assert ctrl.stack.points > 0
    pin_bytes = _pinocchio_array_bytes(ctrl) if call_pinocchio else 0
    probe = _Probe(ctrl, STEPS, call_pinocchio)
    over, peak, net = probe.run(ctrl, ts[WARMUP:], qs[WARMUP:], dqs[WARMUP:])
    assert probe.pos[0] == (probe.calls + 1) * STEPS
    assert over <= OVER_FRACTION, f"{over=} of the steps hold > {LIVE_BYTES} B"
    assert peak <= PEAK_BYTES + pin_bytes, f"{peak=} B ({pin_bytes=})"
    assert abs(net) <= NET_BLOCKS, f"{net=}"
    assert np.all(np.isfinite(ctrl.theta_hat)) and np.all(np.isfinite(ctrl.tau))


def test_paper_plan_makes_six_pinocchio_calls(robot, rassor_full):
    """Two joints: the polar plan's 1 + N + N(N+1)/2 = 6 calls; four: the direct 2N + 4."""
    assert _controller(robot).regressor.plan == "polar"
    assert _controller(robot).regressor.n_calls == 6
    reg = _controller(rassor_full).regressor
    assert reg.plan == "direct" and reg.n_calls == 12


def test_controller_arithmetic_allocates_nothing(robot):
    """Everything but Pinocchio (stubbed): trajectory, eq. (15), the clip, the ICL regressors,
    window, stack and update."""
    _check(_controller(robot, tau_limit=np.array([40.0, 40.0])), call_pinocchio=False)


def test_step_allocates_nothing_but_pinocchios_arrays(robot):
    _check(_controller(robot), call_pinocchio=True)


def test_direct_plan_arithmetic_allocates_nothing(rassor_full):
    _check(_controller(rassor_full, tau_limit=np.full(4, 80.0)), call_pinocchio=False)


def test_direct_plan_allocates_nothing_but_pinocchios_arrays(rassor_full):
    _check(_controller(rassor_full), call_pinocchio=True)


def test_compiled_code_allocates_nothing(robot, rassor_full, monkeypatch):
    """What tracemalloc cannot see: numba's own allocations. Per step, its runtime records
    exactly one allocation per array handed to a compiled call (the argument's wrapper), all
    freed by the end of the step: the kernels allocate nothing themselves."""
    nrt = pytest.importorskip("numba.core.runtime._nrt_python")
    from numba.core.runtime import rtsys

    from rassor_pin.control import _controller_kernels as kernels

    handed = np.zeros(1, dtype=np.int64)

    def counting(real):  # type: ignore[no-untyped-def]
        def counted(*args):  # type: ignore[no-untyped-def]
            handed[0] += sum(type(a) is np.ndarray for a in args)
            return real(*args)

        return counted

    for name in ("polar_step", "direct_pre", "direct_main"):
        monkeypatch.setattr(kernels, name, counting(getattr(kernels, name)))
    for r in (robot, rassor_full):
        ctrl = _controller(r)
        ts, qs, dqs = _inputs(ctrl.trajectory, 600)
        for k in range(WARMUP):
            ctrl.step(ts[k], qs[k], dqs[k])
        nrt.memsys_enable_stats()
        try:
            for k in range(WARMUP, 600):
                handed[0] = 0
                a = rtsys.get_allocation_stats()
                ctrl.step(ts[k], qs[k], dqs[k])
                b = rtsys.get_allocation_stats()
                assert handed[0] >= 6, f"{handed[0]=}"  # the compiled calls ran
                assert b.alloc - a.alloc == handed[0], f"{r.name} {k=} {a=} {b=} {handed[0]=}"
                assert b.free - a.free == b.alloc - a.alloc, f"{r.name} {k=} {a=} {b=}"
        finally:
            nrt.memsys_disable_stats()


def test_outputs_are_the_workspace(robot):
    """τ, e, r, q_d are the same arrays every step (views of one buffer), updated in place."""
    ctrl = _controller(robot)
    ts, qs, dqs = _inputs(paper_trajectory(), 3)
    ids = [id(a) for a in (ctrl.tau, ctrl.e, ctrl.r, ctrl.qd, ctrl.dqd, ctrl.applied)]
    taus = []
    for t, q, dq in zip(ts, qs, dqs, strict=True):
        tau = ctrl.step(t, q, dq)
        assert tau is ctrl.tau
        taus.append(tau.copy())
    assert ids == [id(a) for a in (ctrl.tau, ctrl.e, ctrl.r, ctrl.qd, ctrl.dqd, ctrl.applied)]
    assert ctrl.theta_hat is ctrl.estimator.theta_hat
    assert not np.array_equal(taus[0], taus[2])
    qd, dqd, _ = paper_trajectory()(ts[-1])
    np.testing.assert_array_equal(ctrl.qd, qd)
    np.testing.assert_array_equal(ctrl.dqd, dqd)
    np.testing.assert_array_equal(ctrl.e, qd - qs[-1])


def test_measured_torque_may_be_the_last_return(robot):
    """Passing the returned (workspace) τ back as the measured torque is the default path."""
    a, b = _controller(robot), _controller(robot)
    ts, qs, dqs = _inputs(paper_trajectory(), 300)
    tau_b = None
    for t, q, dq in zip(ts, qs, dqs, strict=True):
        a.step(t, q, dq)
        tau_b = b.step(t, q, dq, tau_b)
    np.testing.assert_array_equal(a.theta_hat, b.theta_hat)


def test_clipped_command_is_applied(robot):
    ctrl = _controller(robot, tau_limit=np.array([0.5, 0.25]))
    ts, qs, dqs = _inputs(paper_trajectory(), 2)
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


class _Wrapped:
    """A time-varying Trajectory that is no CosineTrajectory (the controller calls it)."""

    def __init__(self, trajectory: CosineTrajectory) -> None:
        self.trajectory = trajectory

    def evaluate_into(self, t: float, out: np.ndarray) -> None:
        self.trajectory.evaluate_into(t, out)


def test_any_trajectory_protocol_object(robot):
    hold = _Hold(np.array([1.0, -2.5]))
    assert isinstance(hold, Trajectory) and isinstance(paper_trajectory(), Trajectory)
    reg = Regressor(robot)
    ctrl = ICLController(robot, hold, Gains(), regressor=reg, theta_hat0=robot.paper.theta)
    z = np.zeros(2)
    tau = ctrl.step(0.0, hold.q, z)
    # on the set point, at rest: τ = G(q) + F (Coulomb sign 0) = the inverse dynamics
    np.testing.assert_allclose(tau, reg.rnea(hold.q, z, z) + reg.friction(z), atol=1e-12)


def test_protocol_trajectory_steps_like_the_compiled_one(robot, rassor_full):
    """The same trajectory through the protocol (evaluated in Python) and compiled into the
    step: the same τ and θ̂, bit for bit, under both plans."""
    for r in (robot, rassor_full):
        traj = paper_trajectory() if r.paper is not None else _cosines(r)
        a, b = _controller(r, traj), _controller(r, _Wrapped(traj))
        ts, qs, dqs = _inputs(traj, 400)
        for t, q, dq in zip(ts, qs, dqs, strict=True):
            np.testing.assert_array_equal(a.step(t, q, dq), b.step(t, q, dq))
        np.testing.assert_array_equal(a.theta_hat, b.theta_hat)
        assert a.stack.points == b.stack.points > 0


def test_evaluate_into_matches_call():
    traj = paper_trajectory()
    out = np.empty((3, 2))
    for t in (0.0, 0.37, 12.5):
        traj.evaluate_into(t, out)
        np.testing.assert_array_equal(out, np.array(traj(t)))


# --- eq. (15) against an independent evaluation -------------------------------------------------


class _RowsObserver:
    """An observer in the controller's columns: it is handed the step's (momentum, Y4)."""

    def __init__(self, param) -> None:  # type: ignore[no-untyped-def]
        self.param = param
        self.rows: tuple[np.ndarray, np.ndarray] | None = None

    def push(self, t, q, dq, tau_prev, excavating=None, regressors=None) -> None:  # type: ignore[no-untyped-def]
        assert regressors is not None
        self.rows = (regressors[0].copy(), regressors[1].copy())

    def mass_estimate(self, link=None):  # type: ignore[no-untyped-def]
        raise NotImplementedError


def _continuous_ur5() -> str:
    """UR5 with its shoulder pan and last wrist joints continuous (nq = 8, nv = 6) and a
    payload at the flange."""
    import xml.etree.ElementTree as ET

    from rassor_pin.model.files import example_robot_urdf

    root = ET.parse(example_robot_urdf("ur_description/urdf/ur5_robot.urdf")).getroot()
    for j in root.iter("joint"):
        if j.get("name") in ("shoulder_pan_joint", "wrist_3_joint"):
            j.set("type", "continuous")
        if j.get("type") in ("revolute", "continuous"):
            ET.SubElement(j, "dynamics", damping="0.4", friction="0.2")
    link = ET.SubElement(root, "link", name="payload")
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0.01 0.05", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value="1.5")
    ET.SubElement(inertial, "inertia", ixx="0.002", iyy="0.002", izz="0.002", ixy="0",
                  ixz="0", iyz="0")  # fmt: skip
    joint = ET.SubElement(root, "joint", name="payload_joint", type="fixed")
    ET.SubElement(joint, "parent", link="tool0")
    ET.SubElement(joint, "child", link="payload")
    return ET.tostring(root, encoding="unicode")


@pytest.fixture(scope="module")
def continuous_ur5():
    robot = load_model(urdf_string=_continuous_ur5(), gravity=9.81, with_geometry=False)
    assert robot.has_continuous and robot.model.nq == 8 and robot.nv == 6
    return robot


def _independent_check(robot, controller_regressor, reference_regressor, steps: int = 300) -> None:  # type: ignore[no-untyped-def]
    """Step a controller off its trajectory (θ̂ adapting) and compare every step with
    τ = Y2 θ̂ + e + K r, Y2 from ``reference_regressor.Y2``, θ̂ the estimate before the step,
    and its ICL rows with the reference's momentum and Y4."""
    obs = _RowsObserver(controller_regressor.param)
    traj = _cosines(robot) if robot.paper is None else paper_trajectory()
    ctrl = ICLController(robot, traj, regressor=controller_regressor, observer=obs)
    g = ctrl.gains
    k = g.k_vector(robot.nv)
    rng = np.random.default_rng(3)
    t_check = {0, 1, 57, 201, 202, steps - 1}
    checked = 0
    for i in range(steps):
        t = i * 1e-3
        qd, dqd, ddqd = traj(t)
        q = qd + 0.05 * rng.standard_normal(robot.nv)
        dq = dqd + 0.2 * rng.standard_normal(robot.nv)
        theta = ctrl.theta_hat.copy()
        tau = ctrl.step(t, q, dq)
        if i not in t_check:
            continue
        e = qd - q
        r = (dqd - dq) + g.alpha * e
        Y2 = reference_regressor.Y2(q, dq, qd, dqd, ddqd, g.alpha)
        expected = Y2 @ theta + e + k * r
        scale = np.abs(expected).max()
        np.testing.assert_allclose(tau, expected, rtol=0, atol=ATOL_TAU * scale, err_msg=f"{t=}")
        np.testing.assert_allclose(ctrl.Y2, Y2, rtol=0, atol=ATOL_TAU * np.abs(Y2).max())
        np.testing.assert_allclose(ctrl.e, e, rtol=0, atol=1e-15)
        np.testing.assert_allclose(ctrl.r, r, rtol=0, atol=1e-14)
        assert obs.rows is not None
        for got, want in zip(obs.rows, (reference_regressor.momentum(q, dq),
                                        reference_regressor.Y4(q, dq)), strict=True):  # fmt: skip
            np.testing.assert_allclose(got, want, rtol=0, atol=ATOL_ROWS * np.abs(want).max())
        checked += 1
    assert checked == len(t_check)
    assert np.any(ctrl.theta_hat != 0)  # θ̂ adapted: the checks saw θ̂ ≠ 0


def test_step_is_eq15_paper_robot(robot):
    """The paper's robot (polar plan, θ); the reference also against the hand-written Y2."""
    _independent_check(robot, Regressor(robot), Regressor(robot))
    q, dq, qd, dqd, ddqd = (np.array(x) for x in ([1.0, -2.0], [0.3, -0.7], [1.1, -2.1],
                                                   [0.2, 0.1], [-0.5, 0.4]))  # fmt: skip
    np.testing.assert_allclose(
        Regressor(robot).Y2(q, dq, qd, dqd, ddqd, 1.0),
        paper.Y2(q, dq, qd, dqd, ddqd, 1.0),
        rtol=0,
        atol=1e-12,
    )


def test_step_is_eq15_with_a_joint_offset(double_pendulum):
    """q = q_urdf + offset: the step builds Pinocchio's configuration itself."""
    assert np.any(double_pendulum.q_offset != 0)
    _independent_check(double_pendulum, Regressor(double_pendulum), Regressor(double_pendulum))


def test_step_is_eq15_direct_plan(rassor_full):
    """Four joints, base parameters: the direct plan against the polar plan's Regressor."""
    direct = Regressor(rassor_full)
    assert direct.plan == "direct"
    _independent_check(rassor_full, direct, Regressor(rassor_full, direct.param, plan="polar"))


def test_step_is_eq15_continuous_joints(continuous_ur5):
    """Six joints, two of them continuous (Pinocchio's (cos, sin) configuration)."""
    direct = Regressor(continuous_ur5)
    _independent_check(continuous_ur5, direct, Regressor(continuous_ur5, direct.param, "polar"))


def test_on_the_trajectory_the_feedforward_is_the_inverse_dynamics(rassor_full):
    """θ̂ = θ, q = q_d, q̇ = q̇_d: τ = M q̈_d + C q̇_d + g + F (Pinocchio's RNEA)."""
    ctrl = _controller(rassor_full)
    reg = Regressor(rassor_full)
    for t in (0.0, 0.4, 1.3):
        qd, dqd, ddqd = ctrl.trajectory(t)
        ctrl.theta_hat[...] = reg.param.theta_of(rassor_full)
        tau = ctrl.step(t, qd, dqd)
        expected = reg.rnea(qd, dqd, ddqd) + reg.friction(dqd)
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-10 * np.abs(expected).max())


# --- refused inputs ---------------------------------------------------------------------------


def _state(ctrl: ICLController) -> dict[str, object]:
    """Everything a step can change: the controller's and the estimator's workspaces, the
    public views, the stack and the last time."""
    return {
        "ws": ctrl._ws.copy(),
        "icl_f": ctrl.estimator.ws.f.copy(),
        "icl_i": ctrl.estimator.ws.i.copy(),
        "views": [
            a.copy()
            for a in (
                ctrl.tau,
                ctrl.applied,
                ctrl.e,
                ctrl.r,
                ctrl.qd,
                ctrl.dqd,
                ctrl.theta_hat,
                ctrl.Y2,
            )
        ],
        "stack": (ctrl.stack.points, ctrl.stack.excitation_time, ctrl.stack.S.copy()),
        "t_last": ctrl._t_last,
    }


def _assert_same_state(a: dict[str, object], b: dict[str, object]) -> None:
    for key in ("ws", "icl_f", "icl_i"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for x, y in zip(a["views"], b["views"], strict=True):  # type: ignore[call-overload]
        np.testing.assert_array_equal(x, y)
    assert a["stack"][:2] == b["stack"][:2]  # type: ignore[index]
    np.testing.assert_array_equal(a["stack"][2], b["stack"][2])  # type: ignore[index]
    assert a["t_last"] == b["t_last"]


NAN, INF = math.nan, math.inf


def _bad_calls(n: int, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray):  # type: ignore[no-untyped-def]
    """(argument name, pattern its message must show, step arguments) of refused calls."""

    def hit(x: np.ndarray, i: int, v: float) -> np.ndarray:
        y = x.copy()
        y[i] = v
        return y

    out = [
        ("t", r"t=nan", (NAN, q, dq, tau)),
        ("t", r"t=inf", (INF, q, dq, tau)),
        ("t", r"t=-inf", (-INF, q, dq, tau)),
        ("t", r"t=.*backwards", (t - 0.01, q, dq, tau)),
        ("t", r"t=.*finite number", (True, q, dq, tau)),
        ("t", r"t=.*finite number", ("0.5", q, dq, tau)),
        ("dq", rf"dq=.*{n} numbers.*\(5,\)", (t, q, np.zeros(5), tau)),
        ("q", rf"q=.*{n} numbers", (t, q[:-1], dq, tau)),
        ("q", rf"q=.*{n} numbers.*\({n}, 1\)", (t, q[:, None], dq, tau)),
        ("q", rf"q=.*{n} numbers", (t, "ab", dq, tau)),
        ("tau_measured", rf"tau_measured=.*{n} numbers", (t, q, dq, np.zeros(n + 1))),
        ("tau_measured", rf"tau_measured=.*{n} numbers", (t, q, dq, np.zeros((1, n)))),
    ]
    for i in (0, n - 1):
        for v in (NAN, INF, -INF):
            text = "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
            for name, args in (
                ("q", (t, hit(q, i, v), dq, tau)),
                ("dq", (t, q, hit(dq, i, v), tau)),
                ("tau_measured", (t, q, dq, hit(tau, i, v))),
            ):
                # the message shows the argument with its non-finite entry
                out.append((name, rf"\b{name}=\[[^\]]*(?<![\w.]){text}\b", args))
    return out


@pytest.mark.parametrize("which", ["paper", "rassor_full"])
def test_bad_inputs_are_refused_and_change_nothing(which, robot, rassor_full):
    """Each refused call raises a ValueError naming the argument; the controller is as it
    was (every workspace bit), and its next steps equal a twin's that never saw the call."""
    r = robot if which == "paper" else rassor_full
    ctrl, twin = _controller(r), _controller(r)
    traj = ctrl.trajectory
    ts, qs, dqs = _inputs(traj, 400)
    for t, q, dq in zip(ts[:300], qs[:300], dqs[:300], strict=True):
        ctrl.step(t, q, dq)
        twin.step(t, q, dq)
    assert ctrl.stack.points > 0
    n = r.nv
    tau = ctrl.applied.copy() + 0.1
    calls = _bad_calls(n, ts[300], qs[300], dqs[300], tau)
    for name, pattern, args in calls:
        before = _state(ctrl)
        with pytest.raises(ValueError, match=pattern) as info:
            ctrl.step(*args)
        assert f"{name}=" in str(info.value), f"{name}: {info.value}"
        _assert_same_state(before, _state(ctrl))
    for t, q, dq in zip(ts[300:], qs[300:], dqs[300:], strict=True):
        np.testing.assert_array_equal(ctrl.step(t, q, dq), twin.step(t, q, dq))
    np.testing.assert_array_equal(ctrl.theta_hat, twin.theta_hat)


def test_refused_step_keeps_the_desired_state(robot):
    """With a trajectory evaluated through the protocol, a refused step leaves q_d, q̇_d as
    they were (the last accepted step's), like every other output."""
    ctrl = _paper_controller(robot, _Wrapped(paper_trajectory()))
    qd, dqd, _ = paper_trajectory()(0.0)
    ctrl.step(0.0, qd, dqd)
    before = _state(ctrl)
    with pytest.raises(ValueError, match=r"q=\[nan"):
        ctrl.step(0.5, np.array([NAN, qd[1]]), dqd)
    _assert_same_state(before, _state(ctrl))


def test_lists_and_ints_are_converted(robot):
    """q, q̇ and the measured torque may be lists or integers: converted, the same step."""
    ctrl, twin = _controller(robot), _controller(robot)
    qd, dqd, _ = paper_trajectory()(0.0)
    np.testing.assert_array_equal(ctrl.step(0.0, list(qd), list(dqd)), twin.step(0.0, qd, dqd))
    np.testing.assert_array_equal(
        ctrl.step(0.001, qd.tolist(), [0, 0], [1, 2]),
        twin.step(0.001, qd, np.zeros(2), np.array([1.0, 2.0])),
    )
