"""Bags for Foxglove, PlotJuggler and ``ros2 bag play``: a simulated run
(:func:`write_run_bag`: joint states, desired joint states, commands, excavation flags, on the
simulation's clock) and an estimate or a track (:func:`write_estimate_bag`: per payload link
``geometry_msgs/msg/InertiaStamped`` of the mass with the URDF's centre of mass and its inertia
scaled to that mass, its σ, the Cramér–Rao σ where computed, the history and the trips, on the
input's clock). Topics and contents: docs/ros2.md. Each is one MCAP file (ROS 2 Humble types)
written under a temporary name in the target's folder and renamed onto it when complete.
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
from .jsonio import jsonable, write_error

__all__ = ["COMMANDS_TOPIC", "DESIRED_TOPIC", "ESTIMATE_PREFIX", "write_estimate_bag"]
__all__ += ["write_joint_states", "write_run_bag"]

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

    def put(self, topic: str, ns: int, msgtype: str, *args: Any, **kwargs: Any) -> None:
        msg = self.msg(msgtype, *args, **kwargs)
        self.writer.write(self._conn(topic, msgtype), int(ns), self.ts.serialize_cdr(msg, msgtype))

    def rows(self, topic: str, kind: MessageKind, recv: Any, arrays: Any, template: Any) -> None:
        """Many messages shaped as ``template`` (encoded at once) with these arrays; a stamped
        kind is stamped with its receive times."""
        raw = bytes(self.ts.serialize_cdr(template, kind.type))
        des = partial(self.ts.deserialize_cdr, typename=kind.type)
        buf = encode(raw, kind, recv if kind.stamped else None, arrays, des)
        conn = self._conn(topic, kind.type)
        for ns, row in zip(recv.tolist(), buf, strict=True):
            self.writer.write(conn, ns, row.tobytes())

    def joint_states(self, topic: str, ns: Any, names: Sequence[str], arrays: Any) -> None:
        zeros = [np.zeros(np.shape(a)[1]) for a in arrays]
        self.rows(
            topic,
            JOINT_STATE,
            ns,
            arrays,
            self.msg(JOINT_STATE.type, self.header(0), list(names), *zeros),
        )

    def header(self, ns: int, frame_id: str = "") -> Any:
        sec, nsec = divmod(int(ns), 1_000_000_000)
        t = self.msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec)
        return self.msg("std_msgs/msg/Header", stamp=t, frame_id=frame_id)

    def msg(self, msgtype: str, *args: Any, **kwargs: Any) -> Any:
        return self.ts.types[msgtype](*args, **kwargs)


@contextlib.contextmanager
def _mcap(path: str | Path) -> Iterator[_Bag]:
    """A :class:`_Bag` whose MCAP file replaces ``path`` when the block succeeds."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        with Writer(tmp / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            yield _Bag(writer)
        os.replace(tmp / "bag" / "bag.mcap", path)
    except OSError as exc:
        raise write_error(path, exc) from exc
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _ns(t: Any, origin: int = 0) -> np.ndarray:
    return origin + np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def write_joint_states(
    path: str | Path, t: Any, q: Any, tau: Any, dq: Any = None, *, joints: Sequence[str],
    origin_ns: int = 0,
) -> Path:  # fmt: skip
    """A log's rows (as :func:`~rassor_pin.io.log_writing.write_log_arrays` takes them) as
    the ``/joint_states`` of the ``.mcap`` file ``path`` (replaced): stamps ``origin_ns`` + t,
    effort the torque held over each period (``effort="held"``), names ``joints``."""
    ns = _ns(t, origin_ns)
    with _mcap(path) as bag:
        bag.joint_states(
            JOINT_STATES_TOPIC, ns, joints, (q, np.zeros((len(ns), 0)) if dq is None else dq, tau)
        )
    return Path(path)


def write_run_bag(result: Any, path: str | Path) -> Path:
    """A :class:`~rassor_pin.sim.simulation.SimulationResult` as the ``.mcap`` file ``path``
    (replaced): the rows of :func:`~rassor_pin.io.log_writing.write_log` as joint states, the
    desired trajectory, the commands and the excavation flags (at the start and each change)."""
    n = len(result.t)
    if n < 2:
        raise ValueError("the simulation has fewer than two samples")
    m, robot, ns = n - 1, result.robot, _ns(result.t[: n - 1])
    names = robot.joint_names
    with _mcap(path) as bag:
        bag.joint_states(
            JOINT_STATES_TOPIC,
            ns,
            names,
            (result.q_meas[:m], result.dq_meas[:m], result.tau_meas[1:]),
        )
        bag.joint_states(
            DESIRED_TOPIC, ns, names, (result.qd[:m], result.dqd[:m], np.zeros((m, 0)))
        )
        layout = bag.msg("std_msgs/msg/MultiArrayLayout", dim=[], data_offset=0)
        command = bag.msg(FLOAT64_ARRAY.type, layout=layout, data=np.zeros(robot.nv))
        bag.rows(
            COMMANDS_TOPIC, FLOAT64_ARRAY, ns + COMMAND_LATENCY_NS, (result.tau_cmd[:m],), command
        )
        flags = result.excavating
        for k, link in enumerate(robot.payload_links if flags is not None else ()):
            f = np.asarray(flags)[:m, k].astype(bool)
            for i in np.flatnonzero(np.diff(f, prepend=~f[:1])).tolist():
                bag.put(f"{EXCAVATING_TOPIC}/{link}", ns[i], "std_msgs/msg/Bool", data=bool(f[i]))
    return Path(path)


def write_estimate_bag(path: str | Path, result: Any, log: Any, robot: RobotModel) -> Path:
    """What :func:`~rassor_pin.estimation.log.estimate_log` or
    :func:`~rassor_pin.estimation.track.track_log` returned for ``log`` as the ``.mcap`` file
    ``path`` (replaced), on the log's clock (``log.origin_ns`` + t: a bag's; t for a CSV log)."""
    from ..estimation.track import MassTrack

    origin = int(getattr(log, "origin_ns", 0))
    with _mcap(path) as bag:
        if isinstance(result, MassTrack):
            ns = _ns(result.t, origin)
            for k, link in enumerate(result.links):
                _inertias(bag, robot, link, "inertia", ns, result.kg[:, k])
                _floats(bag, link, "mass_std", ns, result.std_kg[:, k])
            for trip in result.trips:
                t = _ns(trip.t_dump_s, origin)
                _inertias(bag, robot, trip.link, "trip", t, trip.dumped_kg)
                text = json.dumps(jsonable(trip.to_dict()))
                bag.put(f"{ESTIMATE_PREFIX}/trips", int(t), "std_msgs/msg/String", data=text)
            return Path(path)
        end, hist = _ns(log.t[-1], origin), _ns(result.history["t"], origin)
        for k, (link, m) in enumerate(result.payloads.items()):
            if m.identifiable:
                _inertias(bag, robot, link, "inertia", end, m.kg)
                _floats(bag, link, "mass_std", end, m.std_kg)
                _floats(bag, link, "mass_crb_std", end, m.crb_std_kg)
            _inertias(bag, robot, link, "mass_history", hist, result.history["m_ls"][:, k])
    return Path(path)


def _topic(link: str, leaf: str) -> str:
    return f"{ESTIMATE_PREFIX}/{re.sub(r'[^A-Za-z0-9_]', '_', link)}/{leaf}"


def _inertias(bag: _Bag, robot: RobotModel, link: str, leaf: str, ns: Any, kg: Any) -> None:
    """InertiaStamped messages of a link at masses ``kg`` (non-finite ones skipped)."""
    pl = robot.payload(link)
    unit = inertia_from_parameters(pl.nominal / pl.mass) if pl.mass > 0 else None
    com = np.zeros(3) if unit is None else np.asarray(unit.lever)
    J1 = np.zeros((3, 3)) if unit is None else np.asarray(unit.inertia)
    vec = bag.ts.types["geometry_msgs/msg/Vector3"]
    for t, m in zip(np.atleast_1d(ns).tolist(), np.atleast_1d(kg).tolist(), strict=True):
        if np.isfinite(m):
            J = m * J1
            inertia = bag.msg(
                "geometry_msgs/msg/Inertia", m=m, com=vec(*com), ixx=J[0, 0], ixy=J[0, 1],
                ixz=J[0, 2], iyy=J[1, 1], iyz=J[1, 2], izz=J[2, 2],
            )  # fmt: skip
            bag.put(
                _topic(link, leaf),
                t,
                "geometry_msgs/msg/InertiaStamped",
                bag.header(t, link),
                inertia,
            )


def _floats(bag: _Bag, link: str, leaf: str, ns: Any, values: Any) -> None:
    for t, v in zip(np.atleast_1d(ns).tolist(), np.atleast_1d(values).tolist(), strict=True):
        if np.isfinite(v):
            bag.put(_topic(link, leaf), t, "std_msgs/msg/Float64", data=float(v))
