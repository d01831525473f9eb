"""Less common ROS inputs: time bases, plain Twist, Float32MultiArray, joint-name aliases,
service events, --msg-dir, protobuf and JSON MCAP, field paths in custom profiles."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.io import load_log
from terrainctl.io.profiles import parse_profile

from io_helpers import imu_items, make_msg, ros2_store, write_mcap_messages

T0 = 1_700_000_000 * 10**9


def test_header_stamp_preferred_when_plausible(tmp_path):
    n = 200
    hdr = T0 + np.arange(n) * 10_000_000                      # steady 100 Hz
    jitter = np.random.default_rng(1).uniform(0, 60e6, n)    # bursty receive times
    logt = hdr + jitter.astype(np.int64) + 20_000_000
    items, gz = imu_items(n, np.sort(logt), hdr)
    p = write_mcap_messages(tmp_path / "imu.mcap", items)
    log = load_log([p])
    assert log.time_base == "header.stamp"
    np.testing.assert_allclose(log["gyro_z"].t, hdr * 1e-9, rtol=0, atol=1e-6)
    assert log["gyro_z"].rate_hz == pytest.approx(100.0, rel=1e-6)
    assert not any("differ" in w for w in log.warnings)


def test_zero_header_stamps_fall_back_to_log_time(tmp_path):
    n = 50
    logt = T0 + np.arange(n) * 10_000_000
    items, _ = imu_items(n, logt, np.zeros(n))
    log = load_log([write_mcap_messages(tmp_path / "z.mcap", items)])
    assert log.time_base == "log_time"
    np.testing.assert_allclose(log["gyro_z"].t, logt * 1e-9, atol=1e-6, rtol=0)
    assert any("header stamps are zero" in w for w in log.warnings)


def test_sim_time_offset_warns_and_uses_log_time(tmp_path):
    n = 50
    logt = T0 + np.arange(n) * 10_000_000
    hdr = 5_000_000_000 + np.arange(n) * 10_000_000   # sim time: 5 s after start
    items, _ = imu_items(n, logt, hdr)
    log = load_log([write_mcap_messages(tmp_path / "s.mcap", items)])
    assert log.time_base == "log_time"
    assert any("sim time" in w for w in log.warnings)


def test_plain_twist_float32_multiarray_and_joint_aliases(tmp_path):
    ts = ros2_store()
    items = []
    for i in range(30):
        t = T0 + i * 50_000_000
        items.append(("/cmd_vel", "geometry_msgs/msg/Twist", t,
                      make_msg(ts, "geometry_msgs/msg/Twist", linear__x=0.1 * i, angular__z=-0.01 * i)))
        items.append(("/wheel_currents", "std_msgs/msg/Float32MultiArray", t,
                      make_msg(ts, "std_msgs/msg/Float32MultiArray",
                               data=np.array([1.1 * i, 2.2 * i, 7.0], dtype=np.float32))))
        sec, ns = divmod(t, 10**9)
        items.append(("/joint_states", "sensor_msgs/msg/JointState", t,
                      make_msg(ts, "sensor_msgs/msg/JointState", header__stamp__sec=sec,
                               header__stamp__nanosec=ns,
                               name=["arm_joint", "right_wheel_joint", "left_wheel_joint"],
                               velocity=np.array([9.0, 2.0 * i, 1.0 * i]),
                               effort=np.array([9.0, -0.5 * i, 0.5 * i]))))
    log = load_log([write_mcap_messages(tmp_path / "misc.mcap", items)])
    i = np.arange(30)
    np.testing.assert_allclose(log["cmd_speed"].v, 0.1 * i, rtol=1e-12)
    np.testing.assert_allclose(log["cmd_yaw_rate"].v, -0.01 * i, rtol=1e-12)
    # float32 payload: equal within float32 resolution
    np.testing.assert_allclose(log["motor_current_l"].v, 1.1 * i, rtol=2e-7, atol=1e-6)
    np.testing.assert_allclose(log["motor_current_r"].v, 2.2 * i, rtol=2e-7, atol=1e-6)
    np.testing.assert_allclose(log["wheel_omega_l"].v, 1.0 * i)
    np.testing.assert_allclose(log["wheel_omega_r"].v, 2.0 * i)
    assert "motor_current_fl" not in log.channels


def test_joint_states_changing_layout_fall_back_per_message(tmp_path):
    ts = ros2_store()
    items = []
    for i in range(40):
        t = T0 + i * 10_000_000
        sec, ns = divmod(t, 10**9)
        names = ["left_wheel", "right_wheel"] if i % 2 == 0 else ["right_wheel", "left_wheel"]
        vel = np.array([i, -i], dtype=float)
        items.append(("/joint_states", "sensor_msgs/msg/JointState", t,
                      make_msg(ts, "sensor_msgs/msg/JointState", header__stamp__sec=sec,
                               header__stamp__nanosec=ns, name=names, velocity=vel,
                               effort=np.zeros(0))))
    log = load_log([write_mcap_messages(tmp_path / "js.mcap", items)])
    i = np.arange(40)
    np.testing.assert_allclose(log["wheel_omega_l"].v, np.where(i % 2 == 0, i, -i))
    assert "motor_current_l" not in log.channels


def test_custom_profile_with_foxglove_paths(tmp_path):
    ts = ros2_store()
    items = []
    for i in range(20):
        t = T0 + i * 10_000_000
        sec, ns = divmod(t, 10**9)
        items.append(("/robot/odom", "nav_msgs/msg/Odometry", t,
                      make_msg(ts, "nav_msgs/msg/Odometry", header__stamp__sec=sec,
                               header__stamp__nanosec=ns, twist__twist__angular__z=float(i))))
        items.append(("/motors", "sensor_msgs/msg/JointState", t,
                      make_msg(ts, "sensor_msgs/msg/JointState", header__stamp__sec=sec,
                               header__stamp__nanosec=ns, name=["l", "r"],
                               effort=np.array([1000.0 * i, 2000.0]))))
    p = write_mcap_messages(tmp_path / "c.mcap", items)
    prof = tmp_path / "mine.toml"
    prof.write_text('name = "mine"\nkind = "ros"\n'
                    '[[map]]\nsource = "/robot/odom.twist.twist.angular.z"\nchannel = "gyro_z"\n'
                    'unit = "deg/s"\nscale = -1\n'
                    '[[map]]\nsource = \'/motors.effort[name=="l"]\'\nchannel = "motor_current_l"\n'
                    'unit = "mA"\n'
                    '[[map]]\nsource = "/motors.effort[1]"\nchannel = "motor_current_r"\nunit = "mA"\n')
    log = load_log([p], profile=str(prof))
    i = np.arange(20)
    np.testing.assert_allclose(log["gyro_z"].v, -np.deg2rad(i), rtol=1e-12)
    np.testing.assert_allclose(log["motor_current_l"].v, 1.0 * i)
    np.testing.assert_allclose(log["motor_current_r"].v, 2.0)


def test_bad_field_path_in_profile_is_exit_3(tmp_path):
    items, _ = imu_items(5, T0 + np.arange(5) * 10**7, T0 + np.arange(5) * 10**7)
    p = write_mcap_messages(tmp_path / "i.mcap", items)
    prof = tmp_path / "bad.toml"
    prof.write_text('name = "bad"\n[[map]]\nsource = "/imu/data.angular_velocity[x"\nchannel = "gyro_z"\n')
    r = CliRunner().invoke(app, ["info", str(p), "--profile", str(prof), "--json"])
    assert r.exit_code == 3
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def _ros2_bag_with_service_event(path, storage):
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = ros2_store()
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as w:
        imu = w.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=ts)
        srv = w.add_connection("/add_two_ints/_service_event",
                               "example_interfaces/srv/AddTwoInts_Event",
                               msgdef="int64 a\nint64 b\n---\nint64 sum\n",
                               rihs01="RIHS01_" + "0" * 64)
        for i in range(10):
            t = T0 + i * 10**7
            sec, ns = divmod(t, 10**9)
            m = make_msg(ts, "sensor_msgs/msg/Imu", header__stamp__sec=sec,
                         header__stamp__nanosec=ns, angular_velocity__z=float(i))
            w.write(imu, t, bytes(ts.serialize_cdr(m, "sensor_msgs/msg/Imu")))
            w.write(srv, t, b"\x00\x01\x00\x00garbage")
    return path


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_service_event_topics_are_skipped_with_a_warning(tmp_path, storage):
    p = _ros2_bag_with_service_event(tmp_path / f"srv_{storage}", storage)
    r = CliRunner().invoke(app, ["info", str(p), "--json"])
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["channels"]["gyro_z"]["n"] == 10
    assert any("service-event topic /add_two_ints/_service_event" in w for w in s["warnings"])


def test_msg_dir_for_bag_without_definitions(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_types_from_msg
    ts = ros2_store()
    text = "float64 left\nfloat64 right\n"
    ts.register(get_types_from_msg(text, "husky_msgs/msg/WheelCurrents"))
    bag = tmp_path / "custom"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/currents", "husky_msgs/msg/WheelCurrents", typestore=ts)
        T = ts.types["husky_msgs/msg/WheelCurrents"]
        for i in range(12):
            w.write(c, T0 + i * 10**8, bytes(ts.serialize_cdr(T(left=1.0 * i, right=-1.0 * i),
                                                              "husky_msgs/msg/WheelCurrents")))
    # Make it look like a Humble bag: no stored definitions.
    db = next(bag.glob("*.db3"))
    con = sqlite3.connect(db)
    con.execute("DELETE FROM message_definitions")
    con.commit()
    con.close()
    prof = tmp_path / "husky.toml"
    prof.write_text('name = "h"\n[[map]]\nsource = "/currents.left"\nchannel = "motor_current_l"\n'
                    '[[map]]\nsource = "/currents.right"\nchannel = "motor_current_r"\n')
    r = CliRunner().invoke(app, ["info", str(bag), "--profile", str(prof), "--json"])
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert "motor_current_l" not in s["channels"]
    assert any("--msg-dir" in w for w in s["warnings"])
    msgs = tmp_path / "msgs" / "husky_msgs" / "msg"
    msgs.mkdir(parents=True)
    (msgs / "WheelCurrents.msg").write_text(text)
    log = load_log([bag], profile=str(prof), msg_dir=tmp_path / "msgs")
    np.testing.assert_allclose(log["motor_current_r"].v, -np.arange(12.0))


def test_protobuf_mcap(tmp_path):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.writer import Writer

    fdp = descriptor_pb2.FileDescriptorProto(name="wheel.proto", package="demo", syntax="proto3")
    ts_msg = fdp.message_type.add(name="Stamp")
    ts_msg.field.add(name="sec", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_INT64)
    ts_msg.field.add(name="nanosec", number=2, type=descriptor_pb2.FieldDescriptorProto.TYPE_INT64)
    hdr = fdp.message_type.add(name="Header")
    hdr.field.add(name="stamp", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE,
                  type_name=".demo.Stamp")
    m = fdp.message_type.add(name="Wheels")
    m.field.add(name="header", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE,
                type_name=".demo.Header")
    m.field.add(name="current", number=2, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                label=descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    Wheels = message_factory.GetMessageClass(pool.FindMessageTypeByName("demo.Wheels"))
    fds = descriptor_pb2.FileDescriptorSet(file=[fdp])
    p = tmp_path / "pb.mcap"
    with p.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        sid = w.register_schema("demo.Wheels", "protobuf", fds.SerializeToString())
        cid = w.register_channel("/wheels", "protobuf", sid)
        for i in range(15):
            t = T0 + i * 10**8
            msg = Wheels(current=[0.5 * i, 0.25 * i])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 10**9)
            w.add_message(cid, log_time=t + 5_000_000, publish_time=t, data=msg.SerializeToString())
        w.finish()
    prof = tmp_path / "pb.toml"
    prof.write_text('name = "pb"\n[[map]]\ntype = "demo.Wheels"\nfield = "current[1]"\n'
                    'channel = "motor_current_r"\n')
    log = load_log([p], profile=str(prof))
    np.testing.assert_allclose(log["motor_current_r"].v, 0.25 * np.arange(15))
    assert log.time_base == "header.stamp"
    np.testing.assert_allclose(log["motor_current_r"].t, (T0 + np.arange(15) * 10**8) * 1e-9, atol=1e-6, rtol=0)


def test_auto_profile_is_generic_ros_and_profiles_lists_it():
    r = CliRunner().invoke(app, ["profiles", "--json"])
    assert r.exit_code == 0
    names = {p["name"] for p in json.loads(r.stdout)}
    assert {"generic-ros", "canonical-csv", "borealtc-husky"} <= names
    prof = parse_profile((__import__("importlib.resources").resources.files("terrainctl.io")
                          / "profiles" / "generic-ros.toml").read_text())
    assert prof.kind == "ros"
