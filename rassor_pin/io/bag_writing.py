"""Bags for Foxglove, PlotJuggler and ``ros2 bag play``: a simulated run
(:func:`write_run_bag`) and an estimate (:func:`write_estimate_bag`), each one MCAP file
(rosbag2's MCAP storage, ROS 2 Humble types), written under a temporary name in the target's
folder and renamed onto it when complete.

A run (``simulate --out DIR --bag`` → ``DIR/run.mcap``), stamps on the simulation's clock:

================================  ================================  ===========================
topic                             type                              content
================================  ================================  ===========================
``/joint_states``                 ``sensor_msgs/msg/JointState``    measured q, q̇; effort: the
                                                                    torque measured over
                                                                    [t_k, t_k+1) (held, the
                                                                    CSV log's rows)
``/desired_joint_states``         ``sensor_msgs/msg/JointState``    q_d, q̇_d (no effort)
``/effort_controller/commands``   ``std_msgs/msg/Float64MultiArray``  the controller's torques
                                                                    (before saturation),
                                                                    received 1 µs after the
                                                                    state they answer
``/excavating/<link>``            ``std_msgs/msg/Bool``             per payload link: at the
                                                                    start and at each change
================================  ================================  ===========================

An estimate (``estimate … --out DIR`` → ``DIR/estimate.mcap``), on the input's clock (a bag's
stamps; a CSV log's t), per payload link (frame_id: the link; topic names with characters
other than letters, digits and ``_`` replaced by ``_``):

* ``/rassor_pin/<link>/inertia`` (``geometry_msgs/msg/InertiaStamped``): the mass, with the
  URDF's centre of mass and its inertia about it scaled to that mass (only the mass is
  estimated), in the link's frame: the final estimate at the log's last sample, or, tracked
  (``--track``), each reading (10 Hz);
* ``/rassor_pin/<link>/mass_std`` and, where computed, ``/rassor_pin/<link>/mass_crb_std``
  (``std_msgs/msg/Float64``): its σ and the Cramér–Rao σ [kg];
* ``/rassor_pin/<link>/mass_history`` (InertiaStamped): the batch estimate as the log went on;
* tracked: ``/rassor_pin/<link>/trip`` (InertiaStamped: the mass dumped, at the dump) and
  ``/rassor_pin/trips`` (``std_msgs/msg/String``: each trip as JSON).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..model.inertia import inertia_from_parameters
from ..model.robot import RobotModel
from .bag_decoding import FLOAT64_ARRAY, JOINT_STATE, MessageKind, encode
from .bag_reading import EXCAVATING_TOPIC, JOINT_STATES_TOPIC
from .jsonio import jsonable

__all__ = [
    "COMMANDS_TOPIC",
    "DESIRED_TOPIC",
    "ESTIMATE_PREFIX",
    "write_estimate_bag",
    "write_joint_states",
    "write_run_bag",
]

DESIRED_TOPIC = "/desired_joint_states"
COMMANDS_TOPIC = "/effort_controller/commands"
ESTIMATE_PREFIX = "/rassor_pin"
COMMAND_LATENCY_NS = 1000
"""Receive time of a command after the joint state it answers [ns]."""


class _Bag:
    """An open rosbags writer with ROS 2 Humble types: one connection per topic."""

    def __init__(self, writer: Any) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.writer, self.ts = writer, get_typestore(Stores.ROS2_HUMBLE)
        self.conns: dict[str, Any] = {}

    def _conn(self, topic: str, msgtype: str) -> Any:
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.ts)
        return self.conns[topic]

    def put(self, topic: str, ns: int, msg: Any) -> None:
        conn = self._conn(topic, msg.__msgtype__)
        self.writer.write(conn, int(ns), self.ts.serialize_cdr(msg, msg.__msgtype__))

    def rows(
        self,
        topic: str,
        kind: MessageKind,
        recv: np.ndarray,
        arrays: Sequence[np.ndarray],
        template: Any,
        stamps: np.ndarray | None = None,
    ) -> None:
        """Many messages shaped as ``template`` (encoded at once) with these arrays."""
        raw = self.ts.serialize_cdr(template, kind.type)
        des = partial(self.ts.deserialize_cdr, typename=kind.type)
        buf = encode(bytes(raw), kind, stamps, arrays, des)
        conn = self._conn(topic, kind.type)
        for ns, row in zip(recv.tolist(), buf, strict=True):
            self.writer.write(conn, ns, row.tobytes())

    def header(self, ns: int, frame_id: str = "") -> Any:
        sec, nsec = divmod(int(ns), 1_000_000_000)
        t = self.ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        return self.ts.types["std_msgs/msg/Header"](stamp=t, frame_id=frame_id)

    def joint_state(self, names: Sequence[str], widths: Sequence[int]) -> Any:
        arrays = [np.zeros(w) for w in widths]
        return self.msg(JOINT_STATE.type, self.header(0), list(names), *arrays)

    def msg(self, msgtype: str, *args: Any, **kwargs: Any) -> Any:
        return self.ts.types[msgtype](*args, **kwargs)


@contextlib.contextmanager
def _mcap(path: Path) -> Iterator[_Bag]:
    """A :class:`_Bag` whose MCAP file replaces ``path`` when the block succeeds."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        with Writer(tmp / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            yield _Bag(writer)
        os.replace(tmp / "bag" / "bag.mcap", path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_joint_states(
    path: str | Path,
    t: np.ndarray,
    q: np.ndarray,
    tau: np.ndarray,
    dq: np.ndarray | None = None,
    *,
    joints: Sequence[str],
    origin_ns: int = 0,
) -> Path:
    """A log's rows as the ``/joint_states`` of a bag: stamps origin + t, effort the torque
    held over each period (read back with ``effort="held"``, the default).

    Args:
        path: The ``.mcap`` file (replaced if it exists).
        t, q, tau, dq: As :func:`~rassor_pin.io.log_writing.write_log_arrays`'s ((n,), (n, N)).
        joints: The joints' names (the URDF's).
        origin_ns: The bag time of t = 0 [ns].
    """
    path = Path(path)
    ns = origin_ns + np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
    with _mcap(path) as bag:
        _joint_states(
            bag,
            JOINT_STATES_TOPIC,
            ns,
            joints,
            (q, np.zeros((len(ns), 0)) if dq is None else dq, tau),
        )
    return path


def _joint_states(
    bag: _Bag, topic: str, ns: np.ndarray, joints: Sequence[str], arrays: Sequence[np.ndarray]
) -> None:
    widths = [np.asarray(a).shape[1] for a in arrays]
    bag.rows(topic, JOINT_STATE, ns, arrays, bag.joint_state(joints, widths), ns)


def write_run_bag(result: Any, path: str | Path) -> Path:
    """A simulation's signals as a bag (module docstring): the rows of
    :func:`~rassor_pin.io.log_writing.write_log` as joint states, with the desired
    trajectory, the commands and the excavation flags.

    Args:
        result: A :class:`~rassor_pin.sim.simulation.SimulationResult` (``t``, ``q_meas``,
            ``dq_meas``, ``tau_meas``, ``qd``, ``dqd``, ``tau_cmd``, ``excavating``,
            ``robot``).
        path: The ``.mcap`` file (replaced if it exists).
    """
    path, n = Path(path), len(result.t)
    if n < 2:
        raise ValueError("the simulation has fewer than two samples")
    m, robot = n - 1, result.robot
    names, N = list(robot.joint_names), robot.nv
    ns = np.round(np.asarray(result.t[:m]) * 1e9).astype(np.int64)
    with _mcap(path) as bag:
        measured = (result.q_meas[:m], result.dq_meas[:m], result.tau_meas[1:n])
        _joint_states(bag, JOINT_STATES_TOPIC, ns, names, measured)
        _joint_states(
            bag, DESIRED_TOPIC, ns, names, (result.qd[:m], result.dqd[:m], np.zeros((m, 0)))
        )
        layout = bag.msg("std_msgs/msg/MultiArrayLayout", dim=[], data_offset=0)
        command = bag.msg(FLOAT64_ARRAY.type, layout=layout, data=np.zeros(N))
        recv = ns + COMMAND_LATENCY_NS
        bag.rows(COMMANDS_TOPIC, FLOAT64_ARRAY, recv, (result.tau_cmd[:m],), command)
        flags = getattr(result, "excavating", None)
        for k, link in enumerate(robot.payload_links if flags is not None else ()):
            f = np.asarray(flags)[:m, k].astype(bool)
            for i in np.flatnonzero(np.diff(f, prepend=~f[:1])).tolist():
                msg = bag.msg("std_msgs/msg/Bool", data=bool(f[i]))
                bag.put(f"{EXCAVATING_TOPIC}/{link}", ns[i], msg)
    return path


def write_estimate_bag(path: str | Path, result: Any, log: Any, robot: RobotModel) -> Path:
    """An estimate (:class:`~rassor_pin.estimation.log_estimate.LogEstimate`) or a track
    (:class:`~rassor_pin.estimation.track.MassTrack`) of a log as a bag on the log's clock
    (module docstring).

    Args:
        path: The ``.mcap`` file (replaced if it exists).
        result: What :func:`estimate_log` or :func:`track_log` returned.
        log: The log estimated: ``t`` [s], and ``origin_ns`` (a bag's clock at t = 0) if any.
        robot: The robot (its payload links' centre of mass and inertia).
    """
    from ..estimation.track import MassTrack

    path = Path(path)
    origin = int(getattr(log, "origin_ns", 0))

    def clock(t: Any) -> np.ndarray:
        return origin + np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)

    with _mcap(path) as bag:
        if isinstance(result, MassTrack):
            _track(bag, result, robot, clock)
        else:
            _estimate(bag, result, robot, clock, float(log.t[-1]))
    return path


def _topic(link: str, leaf: str) -> str:
    return f"{ESTIMATE_PREFIX}/{re.sub(r'[^A-Za-z0-9_]', '_', link)}/{leaf}"


def _inertias(bag: _Bag, robot: RobotModel, link: str, topic: str, ns: Any, kg: Any) -> None:
    """InertiaStamped messages of a link at masses ``kg`` (non-finite ones skipped)."""
    pl = robot.payload(link)
    unit = inertia_from_parameters(pl.nominal / pl.mass) if pl.mass > 0 else None
    com = np.zeros(3) if unit is None else np.asarray(unit.lever)
    J1 = np.zeros((3, 3)) if unit is None else np.asarray(unit.inertia)
    vec = bag.ts.types["geometry_msgs/msg/Vector3"]
    for t, m in zip(np.atleast_1d(ns).tolist(), np.atleast_1d(kg).tolist(), strict=True):
        if not np.isfinite(m):
            continue
        J = m * J1
        inertia = bag.msg(
            "geometry_msgs/msg/Inertia", m=m, com=vec(*com), ixx=J[0, 0], ixy=J[0, 1],
            ixz=J[0, 2], iyy=J[1, 1], iyz=J[1, 2], izz=J[2, 2],
        )  # fmt: skip
        bag.put(topic, t, bag.msg("geometry_msgs/msg/InertiaStamped", bag.header(t, link), inertia))


def _floats(bag: _Bag, topic: str, ns: Any, values: Any) -> None:
    for t, v in zip(np.atleast_1d(ns).tolist(), np.atleast_1d(values).tolist(), strict=True):
        if v is not None and np.isfinite(v):
            bag.put(topic, t, bag.msg("std_msgs/msg/Float64", data=float(v)))


def _estimate(bag: _Bag, est: Any, robot: RobotModel, clock: Any, t_end: float) -> None:
    end, hist_ns = clock(t_end), clock(est.history["t"])
    for k, (link, m) in enumerate(est.payloads.items()):
        if m.identifiable:
            _inertias(bag, robot, link, _topic(link, "inertia"), end, m.kg)
            _floats(bag, _topic(link, "mass_std"), end, m.std_kg)
            _floats(bag, _topic(link, "mass_crb_std"), end, getattr(m, "crb_std_kg", None))
        hist = est.history["m_ls"][:, k]
        _inertias(bag, robot, link, _topic(link, "mass_history"), hist_ns, hist)


def _track(bag: _Bag, track: Any, robot: RobotModel, clock: Any) -> None:
    ns = clock(track.t)
    for k, link in enumerate(track.links):
        _inertias(bag, robot, link, _topic(link, "inertia"), ns, track.kg[:, k])
        _floats(bag, _topic(link, "mass_std"), ns, track.std_kg[:, k])
    for trip in track.trips:
        t = clock(trip.t_dump_s)
        _inertias(bag, robot, trip.link, _topic(trip.link, "trip"), t, trip.dumped_kg)
        text = json.dumps(jsonable(trip.to_dict()))
        bag.put(f"{ESTIMATE_PREFIX}/trips", int(t), bag.msg("std_msgs/msg/String", data=text))
