"""Bags for the tests, written message by message with rosbags' own serializers and writers
(rosbag2 MCAP or sqlite3, ROS 1), independently of rassor_pin's encoder.

``joint_state_bag(path, storage, t, q, tau, dq, joints=...)`` writes a log's rows as
``sensor_msgs/msg/JointState`` (efforts as given: the torque held over each period); options
add joints the model lacks, shuffle the names per message, override stamps and receive times,
and add other topics. ``write_bag(path, storage, topics)`` writes any messages.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

STORAGES = ("mcap", "sqlite3", "ros1")
ROS2 = get_typestore(Stores.ROS2_HUMBLE)
ROS1 = get_typestore(Stores.ROS1_NOETIC)
JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
BOOL = "std_msgs/msg/Bool"


def store(storage: str) -> Any:
    return ROS1 if storage == "ros1" else ROS2


def bag_path(folder: Path, name: str, storage: str) -> Path:
    """A rosbag2 folder for mcap/sqlite3, a ``.bag`` file for ROS 1."""
    return folder / (f"{name}.bag" if storage == "ros1" else name)


def joint_state(storage: str, stamp_ns: int, names, pos, vel=(), eff=(), frame_id="", seq=0):
    ts = store(storage)
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    extra = {"seq": seq} if storage == "ros1" else {}
    header = ts.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id, **extra)
    return ts.types[JOINT_STATE](
        header=header,
        name=list(names),
        position=np.asarray(pos, dtype=float),
        velocity=np.asarray(vel, dtype=float),
        effort=np.asarray(eff, dtype=float),
    )


def float_array(storage: str, data) -> Any:
    ts = store(storage)
    layout = ts.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    return ts.types[FLOAT64_ARRAY](layout=layout, data=np.asarray(data, dtype=float))


def bool_msg(storage: str, value: bool) -> Any:
    return store(storage).types[BOOL](data=bool(value))


def write_bag(
    path: Path, storage: str, topics: Iterable[tuple[str, str, Iterable[tuple[int, Any]]]]
) -> Path:
    """Write (topic, type, [(receive time ns, message)]) with rosbags' writer."""
    ts = store(storage)
    if storage == "ros1":
        writer: Any = Writer1(path)
        serialize = ts.serialize_ros1
    else:
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
        serialize = ts.serialize_cdr
    with writer:
        for topic, msgtype, messages in topics:
            conn = writer.add_connection(topic, msgtype, typestore=ts)
            for recv, msg in messages:
                writer.write(conn, int(recv), serialize(msg, msgtype))
    return path


def joint_state_bag(
    path: Path,
    storage: str,
    t: np.ndarray,
    q: np.ndarray,
    tau: np.ndarray | None,
    dq: np.ndarray | None = None,
    *,
    joints: Sequence[str],
    extra: Sequence[str] = (),
    shuffle: np.random.Generator | None = None,
    origin_ns: int = 1_700_000_000_000_000_000,
    stamp_ns: np.ndarray | None = None,
    recv_ns: np.ndarray | None = None,
    topic: str = "/joint_states",
    more: Iterable[tuple[str, str, Iterable[tuple[int, Any]]]] = (),
) -> Path:
    """A log's rows as JointState messages (stamps origin + t unless ``stamp_ns``; receive
    times the stamps plus 0.1 ms unless ``recv_ns``); ``extra`` joints get other values, and
    ``shuffle`` permutes each message's names; ``more`` adds topics."""
    stamps = (
        origin_ns + np.round(np.asarray(t) * 1e9).astype(np.int64) if stamp_ns is None else stamp_ns
    )
    recv = stamps + 100_000 if recv_ns is None else recv_ns
    names = [*joints, *extra]
    n_all = len(names)

    def messages():
        for k in range(len(t)):
            pos = np.concatenate([q[k], np.arange(len(extra)) + 0.5])
            vel = () if dq is None else np.concatenate([dq[k], np.zeros(len(extra))])
            eff = () if tau is None else np.concatenate([tau[k], np.ones(len(extra))])
            perm = shuffle.permutation(n_all) if shuffle is not None else np.arange(n_all)

            def pick(a, p=perm):
                return () if len(a) == 0 else np.asarray(a)[p]

            yield (
                int(recv[k]),
                joint_state(
                    storage,
                    stamps[k],
                    [names[i] for i in perm],
                    pick(pos),
                    pick(vel),
                    pick(eff),
                    seq=k,
                ),
            )

    return write_bag(path, storage, [(topic, JOINT_STATE, messages()), *more])
