"""A ROS 2 MCAP written by an independent writer (Foxglove's mcap-ros2-support, its own CDR
encoder and the standard message definitions) imports like the rosbags-written ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physics.trial import read_trial
from robotio.importers import import_rosbag
from tests.robotio.builders import T_START, UR_JOINTS, sines, stamps

SEP = "\n" + "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"
JOINT_STATE = SEP.join(["std_msgs/Header header\nstring[] name\nfloat64[] position\n"
                        "float64[] velocity\nfloat64[] effort", HEADER, TIME])
WRENCH_STAMPED = SEP.join([
    "std_msgs/Header header\ngeometry_msgs/Wrench wrench", HEADER, TIME,
    "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque",
    "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"])


def _stamp(t: float) -> dict[str, int]:
    ns = round((T_START + t) * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def write_foxglove_mcap(path: Path, duration: float = 3.0) -> Path:
    from mcap_ros2.writer import Writer

    names = sorted(UR_JOINTS)
    order = [UR_JOINTS.index(n) for n in names]
    sig = sines()
    msgs: list[tuple[int, str, str, dict[str, object]]] = []
    t = stamps(500.0, duration, seed=4)
    f = sig.features(t)
    for ti, fi in zip(t, f, strict=True):
        msgs.append((round((T_START + ti) * 1e9), "/joint_states", "js", {
            "header": {"stamp": _stamp(float(ti)), "frame_id": ""}, "name": names,
            "position": fi[0:6][order].tolist(), "velocity": fi[6:12][order].tolist(),
            "effort": fi[12:18][order].tolist()}))
        w = fi[18:24].tolist()
        msgs.append((round((T_START + ti) * 1e9), "/force_torque_sensor_broadcaster/wrench",
                     "ws", {"header": {"stamp": _stamp(float(ti)), "frame_id": "tool0"},
                            "wrench": {"force": dict(zip("xyz", w[:3], strict=True)),
                                       "torque": dict(zip("xyz", w[3:], strict=True))}}))
    tf = stamps(100.0, duration, jitter=0.0)
    for ti, yi in zip(tf, sig.fsr(tf), strict=True):
        msgs.append((round((T_START + ti) * 1e9), "/fsr", "fsr", {"data": float(yi)}))
    msgs.sort(key=lambda m: m[0])
    with path.open("wb") as fh:
        writer = Writer(fh)
        schemas = {"js": writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE),
                   "ws": writer.register_msgdef("geometry_msgs/msg/WrenchStamped",
                                                WRENCH_STAMPED),
                   "fsr": writer.register_msgdef("std_msgs/msg/Float32", "float32 data")}
        for ns, topic, kind, msg in msgs:
            writer.write_message(topic, schemas[kind], msg, log_time=ns, publish_time=ns)
        writer.finish()
    return path


def test_an_mcap_from_another_writer_imports_right(tmp_path: Path) -> None:
    bag = write_foxglove_mcap(tmp_path / "foxglove.mcap")  # a bare .mcap, no metadata.yaml
    (path,) = import_rosbag(bag, tmp_path / "out", surface="steel", tool="soft").files
    tr = read_trial(path)
    tt = tr.meta["segment"]["start_s"] + tr.frame["t"].to_numpy()
    inner = slice(30, -30)
    np.testing.assert_allclose(tr.features()[inner], sines().features(tt)[inner], atol=0.02)
    assert np.abs(tr.label() - sines().fsr(tt))[inner].max() <= 2.0
    assert tr.meta["source"]["joint_names"] == [", ".join(sorted(UR_JOINTS))]
