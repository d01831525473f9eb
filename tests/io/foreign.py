"""Writers for logs as other people's tools write them (mcap's Writer with its options,
rosbags' ROS 1 / ROS 2 writers), for tests/io/test_foreign_logs.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np

T0 = 1_700_000_000 * 10**9
IMU = "sensor_msgs/msg/Imu"


def store():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_HUMBLE)


def imu_cdr(ts, t_ns: int, gz: float, stamp_ns: int | None = None) -> bytes:
    T = ts.types[IMU]
    Hdr, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    V3, Q = ts.types["geometry_msgs/msg/Vector3"], ts.types["geometry_msgs/msg/Quaternion"]
    sec, ns = divmod(t_ns if stamp_ns is None else stamp_ns, 10**9)
    m = T(header=Hdr(stamp=Time(sec=sec, nanosec=ns), frame_id="imu"),
          orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.zeros(9),
          angular_velocity=V3(x=0.0, y=0.0, z=gz), angular_velocity_covariance=np.zeros(9),
          linear_acceleration=V3(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9))
    return bytes(ts.serialize_cdr(m, IMU))


def write_mcap(path: Path, streams: list[tuple[str, str, list[int], list[bytes]]], *,
               encoding: str = "cdr", schema_encoding: str = "ros2msg", schema_text: str | None = None,
               **writer_opts) -> Path:
    """An MCAP file written by mcap's own Writer: streams of (topic, type, times ns, payloads)."""
    from mcap.writer import Writer
    ts = store()
    with path.open("wb") as f:
        w = Writer(f, **writer_opts)
        w.start(profile="ros2" if encoding == "cdr" else "", library="test")
        ids, events = [], []
        for k, (topic, msgtype, times, payloads) in enumerate(streams):
            text = schema_text if schema_text is not None else (
                ts.generate_msgdef(msgtype, ros_version=2)[0] if encoding == "cdr" else "")
            sid = w.register_schema(name=msgtype, encoding=schema_encoding, data=text.encode())
            ids.append(w.register_channel(topic=topic, message_encoding=encoding, schema_id=sid))
            events.extend((t, k, i) for i, t in enumerate(times))
        for t, k, i in sorted(events):
            w.add_message(channel_id=ids[k], log_time=t, publish_time=t, data=streams[k][3][i],
                          sequence=i)
        w.finish()
    return path


def imu_stream(n: int, period_ns: int = 10**7, topic: str = "/imu/data", t0: int = T0,
               times: list[int] | None = None) -> tuple[str, str, list[int], list[bytes]]:
    ts = store()
    times = times if times is not None else [t0 + i * period_ns for i in range(n)]
    return topic, IMU, times, [imu_cdr(ts, t, float(i)) for i, t in enumerate(times)]


def float64_stream(n: int, topic: str, period_ns: int, t0: int = T0):
    ts = store()
    F = ts.types["std_msgs/msg/Float64"]
    times = [t0 + i * period_ns for i in range(n)]
    return topic, "std_msgs/msg/Float64", times, [
        bytes(ts.serialize_cdr(F(data=float(i)), "std_msgs/msg/Float64")) for i in range(n)]


def _header(ts, t_ns: int):
    Hdr, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    sec, ns = divmod(t_ns, 10**9)
    return Hdr(stamp=Time(sec=sec, nanosec=ns), frame_id="")


def twist_stream(n: int, topic: str, wz: float, t0: int = T0):
    ts = store()
    T = ts.types["geometry_msgs/msg/TwistStamped"]
    V3, Tw = ts.types["geometry_msgs/msg/Vector3"], ts.types["geometry_msgs/msg/Twist"]
    times = [t0 + i * 5 * 10**7 for i in range(n)]
    out = []
    for t in times:
        m = T(header=_header(ts, t),
              twist=Tw(linear=V3(x=0.5, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=wz)))
        out.append(bytes(ts.serialize_cdr(m, "geometry_msgs/msg/TwistStamped")))
    return topic, "geometry_msgs/msg/TwistStamped", times, out


def joint_stream(n: int, effort: float, t0: int = T0):
    ts = store()
    J = ts.types["sensor_msgs/msg/JointState"]
    times = [t0 + i * 5 * 10**7 for i in range(n)]
    out = []
    for t in times:
        m = J(header=_header(ts, t), name=["left_wheel", "right_wheel"], position=np.zeros(2),
              velocity=np.array([1.0, 1.0]), effort=np.array([effort, -effort]))
        out.append(bytes(ts.serialize_cdr(m, "sensor_msgs/msg/JointState")))
    return "/joint_states", "sensor_msgs/msg/JointState", times, out


def write_ros2_bag(path: Path, streams, storage: str = "sqlite3", **conn_opts) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = store()
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer(path, version=9, storage_plugin=plugin) as w:
        events = []
        conns = []
        for k, (topic, msgtype, times, payloads) in enumerate(streams):
            conns.append(w.add_connection(topic, msgtype, typestore=ts, **conn_opts.get(topic, {})))
            events.extend((t, k, i) for i, t in enumerate(times))
        for t, k, i in sorted(events):
            w.write(conns[k], t, streams[k][3][i])
    return path
