"""ROS 2 records read directly: a rosbag2 folder (sqlite3 or MCAP storage) or one .mcap or .db3
file, as the columns a CSV record gives (SI).

Read with `rosbags` (pure Python, no ROS installation, both storage formats and every ROS 2
distribution's message definitions; the `ros` extra): a force/torque topic of
``geometry_msgs/msg/WrenchStamped`` and a pose topic of ``geometry_msgs/msg/PoseStamped``. Each
message's time is its header stamp (the bag's receive time where a stamp is 0). The force
topic's stamps are the clock: the pose is interpolated onto them linearly (its position, and
its orientation as a rotation vector from the first pose), within the span both topics cover;
then the record is checked as a CSV is (a clock that is not uniform is resampled with a note).
Positions, forces and torques stay in the frames the messages give (their header's frame_id
is named in a note).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impedtool.core.errors import DataError

WRENCH = "geometry_msgs/msg/WrenchStamped"
POSE = "geometry_msgs/msg/PoseStamped"
SUFFIXES = (".mcap", ".db3")


@dataclass(frozen=True)
class BagTopics:
    """Which topics hold the force and the pose (None: the bag's only one of that type)."""

    force: str | None = None
    pose: str | None = None


def is_bag(path: Path) -> bool:
    """A rosbag2 folder (with its metadata.yaml) or an .mcap / .db3 file."""
    return path.suffix.lower() in SUFFIXES or (path.is_dir() and (path / "metadata.yaml").is_file())


def read_bag(file: str, path: Path, topics: BagTopics) -> tuple[list[str], NDArray[Any], list[str]]:
    """The bag's columns (t, x y z, rx ry rz, fx fy fz, tx ty tz) on the force topic's clock,
    and notes on what was read."""
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.rosbag2 import ReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise DataError(file, "reading a ROS 2 bag needs the rosbags package: pip install "
                              "'impedtool[ros]'") from None
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except (AnyReaderError, ReaderError, OSError, ValueError) as exc:
        raise DataError(file, f"cannot read as a ROS 2 bag: {str(exc)[:120]}") from None
    try:
        by_topic = {c.topic: c for c in reader.connections}
        force = _topic(file, by_topic, topics.force, WRENCH, "--force-topic")
        pose = _topic(file, by_topic, topics.pose, POSE, "--pose-topic")
        t_f, wrench, frame_f = _series(reader, force, _wrench)
        t_p, posed, frame_p = _series(reader, pose, _pose)
    finally:
        reader.close()
    if t_f.size < 2 or t_p.size < 2:
        raise DataError(file, f"expected messages on both topics, got {t_f.size} on "
                              f"{force.topic} and {t_p.size} on {pose.topic}")
    start, end = max(t_f[0], t_p[0]), min(t_f[-1], t_p[-1])
    keep = (t_f >= start) & (t_f <= end)
    if np.count_nonzero(keep) < 2:
        raise DataError(file, f"the topics {force.topic} and {pose.topic} do not overlap in time")
    first = t_f[keep][0]
    # Seconds from the clock's first stamp, differenced in integer nanoseconds (an epoch of
    # 1.7e9 s as a float keeps only 0.2 us).
    clock = (t_f[keep] - first).astype(float) * 1e-9
    pose_clock = (t_p - first).astype(float) * 1e-9
    positions = posed[:, :3]
    turned = _rotation_vectors(posed[:, 3:])
    names = ["t", "x", "y", "z", "rx", "ry", "rz", "fx", "fy", "fz", "tx", "ty", "tz"]
    columns = [clock, *(np.interp(clock, pose_clock, v) for v in (*positions.T, *turned.T)),
               *wrench[keep].T]
    constant = [n for n, c in zip(names[1:], columns[1:], strict=True) if np.ptp(c) == 0]
    kept = [(n, c) for n, c in zip(names, columns, strict=True) if n not in constant]
    names, columns = [n for n, _ in kept], [c for _, c in kept]
    notes = [f"{file}: force and torque from {force.topic} ({WRENCH}, frame "
             f"'{frame_f or '?'}'), pose from {pose.topic} ({POSE}, frame '{frame_p or '?'}'), "
             f"on the force topic's clock ({clock.size} messages); the pose interpolated "
             "linearly onto it, its orientation as a rotation vector from the first pose"]
    if constant:
        notes.append(f"{file}: {' '.join(constant)} constant in the bag: left out (nothing to "
                     "identify from them)")
    same = t_p.size == t_f.size and np.array_equal(t_p, t_f)
    if not same:
        notes.append(f"{file}: the pose's {t_p.size} messages and the force's {t_f.size} are "
                     "on different clocks: interpolation smooths the pose above a fraction of "
                     "its own rate")
    return names, np.column_stack(columns), notes


def _topic(file: str, by_topic: dict[str, Any], given: str | None, kind: str, option: str
           ) -> Any:
    listed = ", ".join(f"{t} ({c.msgtype})" for t, c in sorted(by_topic.items())) or "none"
    if given is not None:
        if given not in by_topic:
            raise DataError(file, f"no topic {given} ({option}); the bag has {listed}")
        found = by_topic[given]
        if found.msgtype != kind:
            raise DataError(file, f"topic {given} is {found.msgtype}: expected {kind} "
                                  f"({option})")
        return found
    candidates = [c for c in by_topic.values() if c.msgtype == kind]
    if len(candidates) != 1:
        which = "no" if not candidates else f"{len(candidates)}"
        raise DataError(file, f"{which} topics of {kind} in the bag: name one with {option} "
                              f"(the bag has {listed})")
    return candidates[0]


def _series(reader: Any, connection: Any, values: Any) -> tuple[NDArray[Any], NDArray[Any], str]:
    """Each message's stamp (ns, int64), its values, and the first message's frame_id."""
    stamps, rows, frame = [], [], ""
    for conn, received, raw in reader.messages(connections=[connection]):
        message = reader.deserialize(raw, conn.msgtype)
        stamp = message.header.stamp
        ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
        stamps.append(ns if ns else int(received))
        rows.append(values(message))
        frame = frame or str(message.header.frame_id)
    ns_array = np.asarray(stamps, dtype=np.int64)
    order = np.argsort(ns_array, kind="stable")
    return ns_array[order], np.asarray(rows, dtype=float).reshape(len(rows), -1)[order], frame


def _wrench(message: Any) -> tuple[float, ...]:
    f, t = message.wrench.force, message.wrench.torque
    return (f.x, f.y, f.z, t.x, t.y, t.z)


def _pose(message: Any) -> tuple[float, ...]:
    p, q = message.pose.position, message.pose.orientation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def _rotation_vectors(quaternions: NDArray[Any]) -> NDArray[Any]:
    """Each orientation relative to the first, as a rotation vector (rad)."""
    from scipy.spatial.transform import Rotation

    turns = Rotation.from_quat(quaternions)
    out: NDArray[Any] = (turns[0].inv() * turns).as_rotvec() if len(turns) else np.zeros((0, 3))
    return out
