"""Fixture builders for the I/O tests: logs with every kind of channel, bags written in tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from terrainctl.io import write_log
from terrainctl.io.ros_write import write_ros
from terrainctl.log import Log

IMU = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
SLOW = ("odom_speed", "odom_yaw_rate", "cmd_speed", "cmd_yaw_rate", "wheel_omega_l",
        "wheel_omega_r", "motor_current_l", "motor_current_r", "wheel_speed_l", "wheel_speed_r",
        "battery_voltage", "motor_temperature")
TESTBED = ("wheel_torque", "normal_load", "sinkage", "wheel_omega", "carriage_speed",
           "drawbar_pull", "motor_current", "vertical_velocity", "pitch_rate", "roll_rate")
LABELS = ("terrain", "terrain_l", "terrain_r", "run")


def full_log(seed: int = 0, t0: float = 1000.0, n: int = 400) -> Log:
    """Every canonical channel kind: IMU at 100 Hz, wheels/commands at 20 Hz, a 4-wheel
    current at 10 Hz, testbed channels at 50 Hz, labels at 1 Hz."""
    rng = np.random.default_rng(seed)
    log = Log(channels={}, format="test", paths=[])
    t = t0 + np.arange(n) * 0.01
    for ch in IMU:
        log.add(ch, t, rng.normal(0.0, 1.0, t.size))
    t2 = t0 + np.arange(n // 5) * 0.05
    for ch in SLOW:
        log.add(ch, t2, rng.normal(0.0, 1.0, t2.size))
    t3 = t0 + 0.003 + np.arange(n // 10) * 0.1
    for ch in ("motor_current_fl", "motor_current_rr", "wheel_omega_fl"):
        log.add(ch, t3, rng.normal(0.0, 1.0, t3.size))
    t4 = t0 + np.arange(n // 2) * 0.02
    for ch in TESTBED:
        log.add(ch, t4, rng.normal(0.0, 1.0, t4.size))
    t5 = t0 + np.arange(4) * 1.0
    for ch in LABELS:
        log.add(ch, t5, np.array(["sand", "grass", "sand", "ice"], dtype=object))
    return log


def write_fixture(log: Log, tmp: Path, kind: str) -> Path:
    """Write ``log`` as one of the input kinds the reader supports; returns the path to read."""
    if kind in ("mcap", "mcap-json", "bag", "ros2"):
        out = tmp / {"mcap": "log.mcap", "mcap-json": "log.json.mcap", "bag": "log.bag",
                     "ros2": "log_ros2"}[kind]
        write_log(log, out, kind)
        return out
    if kind in ("bag-bz2", "bag-lz4"):
        out = tmp / f"log_{kind}.bag"
        write_ros(log, out, "bag", compression=kind.split("-")[1])
        return out
    if kind == "ros2-db3":
        folder = tmp / "for_db3"
        write_log(log, folder, "ros2")
        db3 = next(folder.glob("*.db3"))
        out = tmp / "bare.db3"
        db3.rename(out)
        return out
    if kind == "ros2-mcap-bag":
        return write_ros2_mcap_bag(log, tmp / "log_ros2_mcap")
    if kind == "mcap-ros1":
        return write_mcap_ros1(log, tmp / "log_ros1.mcap")
    raise ValueError(kind)


def write_ros2_mcap_bag(log: Log, path: Path) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from terrainctl.io.ros_write import _connections, _order, _serialize_stream, plan_streams
    ts = get_typestore(Stores.ROS2_HUMBLE)
    streams = plan_streams(log)
    payloads = [_serialize_stream(s, ts, ros1=False) for s in streams]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = _connections(streams, lambda s: w.add_connection(s.topic, s.msgtype, typestore=ts))
        for si, row in _order(streams):
            w.write(conns[si], int(streams[si].t_ns[row]), payloads[si][row])
    return path


def write_mcap_ros1(log: Log, path: Path) -> Path:
    """MCAP with profile ros1: ROS 1 serialized messages and ros1msg schemas."""
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    from terrainctl.io.ros_write import _connections, _order, _serialize_stream, plan_streams
    ts = get_typestore(Stores.ROS1_NOETIC)
    streams = plan_streams(log)
    payloads = [_serialize_stream(s, ts, ros1=True) for s in streams]
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros1", library="test")
        schemas: dict[str, int] = {}
        for s in streams:
            if s.msgtype not in schemas:
                text, _ = ts.generate_msgdef(s.msgtype)
                ros1_name = s.msgtype.replace("/msg/", "/")
                schemas[s.msgtype] = w.register_schema(ros1_name, "ros1msg", text.encode())
        chans = _connections(streams, lambda s: w.register_channel(s.topic, "ros1", schemas[s.msgtype]))
        for si, row in _order(streams):
            t = int(streams[si].t_ns[row])
            w.add_message(chans[si], log_time=t, publish_time=t, data=payloads[si][row])
        w.finish()
    return path


def assert_same_channels(a: Log, b: Log, names=None, rtol: float = 1e-12, atol_t: float = 2e-9) -> None:
    names = names or sorted(a.channels)
    for n in names:
        assert n in b.channels, f"{n} missing after round trip (have {sorted(b.channels)})"
        ca, cb = a.channels[n], b.channels[n]
        assert cb.t.size == ca.t.size, f"{n}: {cb.t.size} samples, expected {ca.t.size}"
        np.testing.assert_allclose(cb.t, ca.t, rtol=0, atol=atol_t, err_msg=n)
        if ca.is_label:
            assert list(cb.v) == list(ca.v), n
        else:
            np.testing.assert_allclose(cb.v, ca.v, rtol=rtol, atol=0, err_msg=n)


def ros2_store():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_HUMBLE)


def make_msg(ts, msgtype: str, **values):
    """A message with zeros everywhere except ``values`` (dotted field paths as keys, '__' for
    '.', e.g. header__stamp__sec=3)."""
    from terrainctl.io.ros_write import _default
    overrides = {tuple(k.split("__")): v for k, v in values.items()}
    return _default(ts, msgtype, overrides)


def write_mcap_messages(path: Path, items, ts=None) -> Path:
    """ROS 2 MCAP from (topic, msgtype, log_time_ns, message) items."""
    from mcap.writer import Writer
    ts = ts or ros2_store()
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        schemas, chans = {}, {}
        for topic, msgtype, t, msg in items:
            if msgtype not in schemas:
                schemas[msgtype] = w.register_schema(
                    msgtype, "ros2msg", ts.generate_msgdef(msgtype, ros_version=2)[0].encode())
            if topic not in chans:
                chans[topic] = w.register_channel(topic, "cdr", schemas[msgtype])
            w.add_message(chans[topic], log_time=t, publish_time=t,
                          data=bytes(ts.serialize_cdr(msg, msgtype)))
        w.finish()
    return path


def imu_items(n: int, log_ns, hdr_ns, seed: int = 0):
    ts = ros2_store()
    rng = np.random.default_rng(seed)
    gz = rng.normal(size=n)
    items = []
    for i in range(n):
        sec, nsec = divmod(int(hdr_ns[i]), 1_000_000_000)
        m = make_msg(ts, "sensor_msgs/msg/Imu", header__stamp__sec=sec, header__stamp__nanosec=nsec,
                     header__frame_id="imu", angular_velocity__z=float(gz[i]))
        items.append(("/imu/data", "sensor_msgs/msg/Imu", int(log_ns[i]), m))
    return items, gz
