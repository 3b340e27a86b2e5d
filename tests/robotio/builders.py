"""Real recordings for the robotio tests: ROS bags written with rosbags' own writers and
RTDE CSV logs laid out as ur_rtde's recorder writes them, from known signals.

Signals are functions of time (s from the recording start) returning the 24 trial-format
features (UR joint order) and the FSR, so a test can compare an import with the truth.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from physics.trial import FEATURES, Trial

UR_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint")
OFFSETS = np.array([0.1, -1.57, 1.57, -1.57, -1.57, 0.3])
T_START = 1_765_000_000.25  # header stamps are wall-clock epoch seconds


@dataclass(frozen=True)
class Signals:
    """Known channels: features(t) → (n, 24), fsr(t) → (n,), t in s from the start."""

    features: Callable[[np.ndarray], np.ndarray]
    fsr: Callable[[np.ndarray], np.ndarray]


def sines() -> Signals:
    """Smooth, distinct sines on every channel (each joint its own frequency and offset)."""
    freqs = 0.4 + 0.3 * np.arange(6)

    def features(t: np.ndarray) -> np.ndarray:
        tt = t[:, None]
        q = OFFSETS + 0.2 * np.sin(2 * np.pi * freqs * tt + np.arange(6))
        dq = 0.2 * 2 * np.pi * freqs * np.cos(2 * np.pi * freqs * tt + np.arange(6))
        tau = (np.arange(6) + 1.0) * (1 + 0.3 * np.sin(2 * np.pi * 2.0 * tt))
        wrench = np.column_stack([
            1.0 + 0.5 * np.sin(2 * np.pi * 5.0 * t), -2.0 + 0.0 * t,
            -10.0 + 3.0 * np.sin(2 * np.pi * 17.0 * t), 0.1 * np.cos(2 * np.pi * 1.0 * t),
            0.05 + 0.0 * t, -0.02 + 0.01 * np.sin(2 * np.pi * 4.0 * t)])
        return np.column_stack([q, dq, tau, wrench])

    def fsr(t: np.ndarray) -> np.ndarray:
        return np.round(300.0 + 150.0 * np.sin(2 * np.pi * 0.7 * t))

    return Signals(features, fsr)


def from_trial(trial: Trial) -> Signals:
    """The channels of a 300 Hz trial, interpolated (cubic) to any stamps."""
    from scipy.interpolate import CubicSpline

    t = trial.frame["t"].to_numpy()
    t = t - t[0]
    feat = CubicSpline(t, trial.features().astype(np.float64), axis=0)
    label = CubicSpline(t, trial.label().astype(np.float64))

    return Signals(lambda x: np.asarray(feat(x)), lambda x: np.round(np.asarray(label(x))))


def stamps(rate: float, duration: float, *, jitter: float = 2e-5, seed: int = 0,
           gaps: Sequence[tuple[float, float]] = ()) -> np.ndarray:
    """Stamps at a rate with jitter, leaving out the gap intervals (s from the start)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    t = t + rng.uniform(-jitter, jitter, len(t))
    t[0] = max(t[0], 0.0)
    for lo, hi in gaps:
        t = t[(t < lo) | (t > hi)]
    return t


@dataclass
class BagSpec:
    """What to put in a bag; the defaults are ur_robot_driver's topics at 500 Hz."""

    duration: float = 3.0
    signals: Signals = field(default_factory=sines)
    joint_rate: float = 500.0
    wrench_rate: float = 500.0
    fsr_rate: float = 100.0
    joint_names: Sequence[str] = tuple(sorted(UR_JOINTS))  # ROS publishes alphabetically
    joint_topic: str = "/joint_states"
    wrench_topic: str = "/force_torque_sensor_broadcaster/wrench"
    fsr_topic: str = "/fsr"
    fsr_type: str = "std_msgs/msg/Float32"
    joint_type: str = "sensor_msgs/msg/JointState"
    joint_gaps: Sequence[tuple[float, float]] = ()
    joint_stamp_hook: Callable[[np.ndarray], np.ndarray] | None = None
    latency: float = 0.0015  # receive time = stamp + latency
    topics: tuple[str, ...] = ("joint", "wrench", "fsr")


def _messages(spec: BagSpec, typestore: object, ros1: bool) -> list[tuple[str, int, object]]:
    types = typestore.types  # type: ignore[attr-defined]
    Time, Header = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    Vector3 = types["geometry_msgs/msg/Vector3"]

    def header(t: float, frame: str = "") -> object:
        sec = int(np.floor(T_START + t))
        ns = round((T_START + t - sec) * 1e9)
        if ns >= 1_000_000_000:
            sec, ns = sec + 1, ns - 1_000_000_000
        stamp = Time(sec=sec, nanosec=ns)
        return Header(seq=0, stamp=stamp, frame_id=frame) if ros1 else Header(
            stamp=stamp, frame_id=frame)

    out: list[tuple[str, int, object]] = []

    def recv(t: float) -> int:
        return round((T_START + t + spec.latency) * 1e9)

    # Map UR-order features into the bag's name order.
    bases = [n.removeprefix("ur5e_") for n in spec.joint_names]
    order = [UR_JOINTS.index(b) if b in UR_JOINTS else i for i, b in enumerate(bases)]
    if "joint" in spec.topics:
        t = stamps(spec.joint_rate, spec.duration, seed=1, gaps=spec.joint_gaps)
        f = spec.signals.features(t)
        t_stamp = spec.joint_stamp_hook(t) if spec.joint_stamp_hook else t
        if spec.joint_type == "sensor_msgs/msg/JointState":
            JointState = types["sensor_msgs/msg/JointState"]
            for i, ti in enumerate(t):
                msg = JointState(header=header(float(t_stamp[i])), name=list(spec.joint_names),
                                 position=f[i, 0:6][order], velocity=f[i, 6:12][order],
                                 effort=f[i, 12:18][order])
                out.append((spec.joint_topic, recv(float(ti)), msg))
        else:  # a wrong type on the joint topic
            Float64 = types["std_msgs/msg/Float64"]
            for ti in t:
                out.append((spec.joint_topic, recv(float(ti)), Float64(data=1.0)))
    if "wrench" in spec.topics:
        t = stamps(spec.wrench_rate, spec.duration, seed=2)
        f = spec.signals.features(t)
        Wrench, WrenchStamped = types["geometry_msgs/msg/Wrench"], types[
            "geometry_msgs/msg/WrenchStamped"]
        for i, ti in enumerate(t):
            w = f[i, 18:24]
            msg = WrenchStamped(header=header(float(ti), "tool0"), wrench=Wrench(
                force=Vector3(x=w[0], y=w[1], z=w[2]), torque=Vector3(x=w[3], y=w[4], z=w[5])))
            out.append((spec.wrench_topic, recv(float(ti)), msg))
    if "fsr" in spec.topics:
        t = stamps(spec.fsr_rate, spec.duration, seed=3, jitter=0.0)
        y = spec.signals.fsr(t)
        Number = types[spec.fsr_type]
        integer = "Int" in spec.fsr_type
        for ti, yi in zip(t, y, strict=True):
            out.append((spec.fsr_topic, round((T_START + ti) * 1e9),
                        Number(data=int(yi) if integer else float(yi))))
    out.sort(key=lambda m: m[1])
    return out


def _msgtype(spec: BagSpec, topic: str) -> str:
    return {spec.joint_topic: spec.joint_type, spec.wrench_topic:
            "geometry_msgs/msg/WrenchStamped", spec.fsr_topic: spec.fsr_type}[topic]


def write_bag(path: Path, storage: str, spec: BagSpec | None = None) -> Path:
    """Write a bag with rosbags' writer: storage ``ros1``, ``sqlite3`` or ``mcap``."""
    from rosbags.typesys import Stores, get_typestore

    spec = spec or BagSpec()
    if storage == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        store = get_typestore(Stores.ROS1_NOETIC)
        msgs = _messages(spec, store, ros1=True)
        with Writer1(path) as w1:
            conns = {topic: w1.add_connection(topic, _msgtype(spec, topic), typestore=store)
                     for topic in sorted({m[0] for m in msgs})}
            for topic, ns, msg in msgs:
                w1.write(conns[topic], ns, store.serialize_ros1(msg, _msgtype(spec, topic)))
        return path
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    msgs = _messages(spec, store, ros1=False)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w2:
        conns2 = {topic: w2.add_connection(topic, _msgtype(spec, topic), typestore=store)
                  for topic in sorted({m[0] for m in msgs})}
        for topic, ns, msg in msgs:
            w2.write(conns2[topic], ns, store.serialize_cdr(msg, _msgtype(spec, topic)))
    return path


def rtde_header(*, wrench: str = "actual_TCP_force", fsr: str | None = "fsr",
                pose: bool = False) -> list[str]:
    """ur_rtde's recorder header: each vector variable as name_0 … name_5."""
    cols = ["timestamp"]
    for name in ("actual_q", "actual_qd", "target_moment", wrench):
        cols += [f"{name}_{i}" for i in range(6)]
    if pose:
        cols += [f"actual_TCP_pose_{i}" for i in range(6)]
    if fsr:
        cols.append(fsr)
    return cols


def write_rtde_csv(path: Path, *, duration: float = 3.0, rate: float = 500.0,
                   signals: Signals | None = None, fsr: str | None = "fsr",
                   wrench: str = "actual_TCP_force", rotvec: Sequence[float] | None = None,
                   gaps: Sequence[tuple[float, float]] = (), controller_t0: float = 4711.5,
                   rename: dict[str, str] | None = None,
                   rows_hook: Callable[[np.ndarray], np.ndarray] | None = None) -> Path:
    """An RTDE log as ur_rtde writes it (6 decimals, controller time in s).

    With ``rotvec`` the log carries actual_TCP_pose and the wrench is written in the base
    frame (R · tool-frame wrench), as RTDE reports actual_TCP_force.
    """
    signals = signals or sines()
    t = stamps(rate, duration, jitter=0.0, gaps=gaps)
    f = signals.features(t)
    w = f[:, 18:24]
    pose_cols: list[np.ndarray] = []
    if rotvec is not None:
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_rotvec(np.asarray(rotvec))
        w = np.column_stack([rot.apply(w[:, :3]), rot.apply(w[:, 3:])])
        pose_cols = [np.column_stack([np.full((len(t), 3), 0.4), np.tile(rotvec, (len(t), 1))])]
    data = np.column_stack([controller_t0 + t, f[:, :18], w, *pose_cols,
                            *([signals.fsr(t)] if fsr else [])])
    if rows_hook is not None:
        data = rows_hook(data)
    header = rtde_header(wrench=wrench, fsr=fsr, pose=rotvec is not None)
    if rename:
        header = [rename.get(h, h) for h in header]
    lines = [",".join(header)] + [",".join(f"{v:.6f}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


FEATURE_INDEX = {c: i for i, c in enumerate(FEATURES)}
