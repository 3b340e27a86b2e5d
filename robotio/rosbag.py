"""ROS 1 bags and ROS 2 bags (SQLite3 ``.db3`` or MCAP) → trials, with ``rosbags``.

``rosbags`` (pure Python, no ROS install) opens all three through ``AnyReader``; message
definitions come from the bag itself, or from the ROS 2 Humble type store when a ROS 2 bag
does not carry them. Topics (``ur_robot_driver`` defaults):

* joint states, ``sensor_msgs/JointState`` → q, dq, tau from position, velocity, effort,
  **reordered by name** into the UR chain order (ROS publishes them alphabetically;
  prefixed names such as ``ur5e_shoulder_pan_joint`` are matched by their suffix);
* wrench, ``geometry_msgs/WrenchStamped`` → fx … mz (in the message's ``frame_id``);
* FSR, any numeric ``std_msgs`` type (Float32, Float64, Int*/UInt*) → fsr (ADC counts).

Time is each message's header stamp; a message type without a header (the std_msgs
numbers) or a publisher that leaves stamps at zero falls back to the bag's receive time,
and the import says so in its notes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from physics.trial import JOINT_POSITIONS, JOINT_TORQUES, JOINT_VELOCITIES, LABEL, WRENCH
from robotio.errors import MessageTypeError, MissingTopicError, RobotIOError
from robotio.resample import Series

#: UR joints along the chain; a JointState name matches by suffix (``…shoulder_pan_joint``).
UR_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
NUMBERS = tuple(f"std_msgs/msg/{n}" for n in (
    "Float32", "Float64", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32",
    "UInt64", "Byte", "Char"))
DEFAULT_TOPICS = {"joint_states": "/joint_states",
                  "wrench": "/force_torque_sensor_broadcaster/wrench", "fsr": "/fsr"}


@dataclass
class BagStreams:
    """The streams read from a bag, ready for ``robotio.resample.align``."""

    series: list[Series]
    notes: list[str] = field(default_factory=list)
    source: dict[str, Any] = field(default_factory=dict)


def joint_order(names: list[str] | tuple[str, ...], *, topic: str, source: str,
                time_s: float) -> np.ndarray:
    """Indices that put a JointState's arrays into UR order; error if a UR joint is missing."""
    index = []
    for joint in UR_JOINTS:
        hits = [i for i, n in enumerate(names)
                if n == joint or n.endswith(f"{joint}_joint") or n.endswith(f"_{joint}")
                or n == f"{joint}_joint"]
        if len(hits) != 1:
            what = "no" if not hits else "several"
            raise RobotIOError(f"{what} joint named like {joint!r}_joint among {list(names)}",
                               source=source, topic=topic, time_s=time_s)
        index.append(hits[0])
    return np.asarray(index)


def _stamp(msg: Any) -> float:
    s = msg.header.stamp
    return float(s.sec) + 1e-9 * float(s.nanosec)


def _joint_row(msg: Any, cache: dict[tuple[str, ...], np.ndarray], *, topic: str,
               source: str, time_s: float) -> np.ndarray:
    names = tuple(msg.name)
    if names not in cache:
        cache[names] = joint_order(names, topic=topic, source=source, time_s=time_s)
    idx = cache[names]
    parts = []
    for field_name in ("position", "velocity", "effort"):
        values = np.asarray(getattr(msg, field_name), dtype=np.float64)
        if len(values) != len(names):
            raise RobotIOError(
                f"JointState.{field_name} has {len(values)} values for {len(names)} joints "
                "(q, dq and tau need position, velocity and effort)", source=source,
                topic=topic, time_s=time_s)
        parts.append(values[idx])
    return np.concatenate(parts)


def _wrench_row(msg: Any) -> np.ndarray:
    f, m = msg.wrench.force, msg.wrench.torque
    return np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=np.float64)


def _number_row(msg: Any) -> np.ndarray:
    return np.array([float(msg.data)])


def _read_topic(reader: Any, topic: str, expected: tuple[str, ...], columns: tuple[str, ...],
                row: Callable[[Any, float], np.ndarray], *, source: str,
                notes: list[str]) -> Series:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections))
        raise MissingTopicError(f"not in the bag; it has: {have or 'no topics'}",
                                source=source, topic=topic)
    wrong = [c.msgtype for c in conns if c.msgtype not in expected]
    if wrong:
        raise MessageTypeError(f"message type {wrong[0]}, expected "
                               + (expected[0] if len(expected) == 1
                                  else "a std_msgs number (" + ", ".join(
                                      e.rsplit("/", 1)[1] for e in expected) + ")"),
                               source=source, topic=topic)
    stamps, received, rows = [], [], []
    start_ns: int | None = None
    has_header = True
    for conn, ns, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        start_ns = ns if start_ns is None else start_ns
        rel = (ns - start_ns) * 1e-9
        has_header = hasattr(msg, "header")
        stamps.append(_stamp(msg) if has_header else ns * 1e-9)
        received.append(ns * 1e-9)
        rows.append(row(msg, rel))
    t = np.asarray(stamps)
    if not has_header:
        notes.append(f"{topic}: {expected[0].rsplit('/', 1)[1]}-like messages have no header; "
                     "timed by the bag's receive time (includes transport latency)")
    elif len(t) and not np.any(t):
        t = np.asarray(received)
        notes.append(f"{topic}: header stamps are all zero; timed by the bag's receive time")
    values = np.vstack(rows) if rows else np.empty((0, len(columns)))
    return Series(topic, t, values, columns)


def read_bag(path: Path, *, joint_states: str = DEFAULT_TOPICS["joint_states"],
             wrench: str = DEFAULT_TOPICS["wrench"],
             fsr: str | None = DEFAULT_TOPICS["fsr"]) -> BagStreams:
    """Read the three topics of a ROS 1 or ROS 2 bag into time-stamped series."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    source = path.name
    if not path.exists():
        raise RobotIOError("no such bag file or directory", source=str(path))
    notes: list[str] = []
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except AnyReaderError as exc:
        raise RobotIOError(f"not a readable ROS 1 or ROS 2 bag ({exc})", source=source) from exc
    try:
        cache: dict[tuple[str, ...], np.ndarray] = {}
        joints = _read_topic(
            reader, joint_states, (JOINT_STATE,),
            (*JOINT_POSITIONS, *JOINT_VELOCITIES, *JOINT_TORQUES),
            lambda m, rel: _joint_row(m, cache, topic=joint_states, source=source, time_s=rel),
            source=source, notes=notes)
        series = [joints,
                  _read_topic(reader, wrench, (WRENCH_STAMPED,), WRENCH,
                              lambda m, rel: _wrench_row(m), source=source, notes=notes)]
        if fsr:
            series.append(_read_topic(reader, fsr, NUMBERS, (LABEL,),
                                      lambda m, rel: _number_row(m), source=source,
                                      notes=notes))
        frames = sorted({_frame_id(reader, wrench)} - {""})
        orders = sorted({", ".join(k) for k in cache})
    finally:
        reader.close()
    if frames:
        notes.append(f"wrench frame_id: {', '.join(frames)}")
    kind = "ros1" if path.suffix == ".bag" else "ros2"
    return BagStreams(series=series, notes=notes, source={
        "kind": kind, "file": source, "topics": {"joint_states": joint_states,
                                                 "wrench": wrench, "fsr": fsr or None},
        "joint_names": orders})


def _frame_id(reader: Any, topic: str) -> str:
    conns = [c for c in reader.connections if c.topic == topic]
    for conn, _, raw in reader.messages(connections=conns):
        return str(reader.deserialize(raw, conn.msgtype).header.frame_id)
    return ""
