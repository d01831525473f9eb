"""Every ROS/MCAP input kind round-trips through load_log, `info --json` and `export`."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.io import load_log, write_log

from io_helpers import assert_same_channels, full_log, write_fixture

KINDS = ["mcap", "mcap-json", "bag", "bag-bz2", "bag-lz4", "ros2", "ros2-db3", "ros2-mcap-bag",
         "mcap-ros1"]
FORMAT_NAME = {"mcap": "mcap", "mcap-json": "mcap", "bag": "ros1-bag", "bag-bz2": "ros1-bag",
               "bag-lz4": "ros1-bag", "ros2": "ros2-bag", "ros2-db3": "ros2-db3",
               "ros2-mcap-bag": "ros2-bag", "mcap-ros1": "mcap"}


@pytest.fixture(scope="module")
def log():
    return full_log()


@pytest.mark.parametrize("kind", KINDS)
def test_roundtrip_load_log(kind, log, tmp_path):
    path = write_fixture(log, tmp_path, kind)
    back = load_log([path])
    assert back.format == FORMAT_NAME[kind]
    assert back.meta["profile"] == "generic-ros"
    assert_same_channels(log, back)
    assert set(back.channels) == set(log.channels)
    # Issue 12: JointState effort read as current is said (generic-ros does not know which).
    assert [w for w in back.warnings if "JointState effort" not in w] == []
    assert sum("JointState effort" in w for w in back.warnings) == 1
    # Header-stamped topics use header.stamp, Float64/String topics log time.
    assert back.time_base == "header.stamp+log_time"
    assert "/imu/data" in back.meta["time_base_topics"]["header.stamp"]
    topics = {t.topic: t for t in back.topics}
    assert topics["/imu/data"].count == 400
    assert topics["/imu/data"].rate_hz == pytest.approx(100.0, rel=1e-6)
    assert topics["/joint_states"].count == 80 + 40  # two stamp groups share the topic


@pytest.mark.parametrize("kind", KINDS)
def test_roundtrip_cli_info_and_export(kind, log, tmp_path):
    path = write_fixture(log, tmp_path, kind)
    r = CliRunner().invoke(app, ["info", str(path), "--json"])
    assert r.exit_code == 0, r.stderr
    assert "Traceback" not in r.stderr
    s = json.loads(r.stdout)
    for key in ("format", "duration_s", "time_base", "topics", "channels", "warnings"):
        assert key in s
    assert s["format"] == FORMAT_NAME[kind]
    assert s["duration_s"] == pytest.approx(log.duration_s, abs=1e-6)
    assert s["channels"]["gyro_z"]["n"] == 400
    assert s["channels"]["gyro_z"]["unit"] == "rad/s"
    assert s["channels"]["gyro_z"]["rate_hz"] == pytest.approx(100.0, rel=1e-6)
    assert s["channels"]["motor_current_rr"]["n"] == 40
    assert s["channels"]["terrain"]["n"] == 4
    assert {t["topic"] for t in s["topics"]} >= {"/imu/data", "/odom", "/cmd_vel", "/joint_states"}

    out = tmp_path / "out.parquet"
    r = CliRunner().invoke(app, ["export", str(path), "--channels", "gyro_z,accel_x,odom_speed",
                                 "-o", str(out)])
    assert r.exit_code == 0, r.stderr
    df = pd.read_parquet(out)
    assert list(df.columns) == ["t", "gyro_z", "accel_x", "odom_speed"]
    # On the IMU stamps inside the odometry span, gyro values are the written ones.
    ref = log["gyro_z"]
    idx = np.searchsorted(ref.t, df["t"].to_numpy())
    np.testing.assert_allclose(df["gyro_z"].to_numpy(), ref.v[idx], rtol=1e-12)
    assert df["t"].iloc[-1] <= log["odom_speed"].t[-1] + 1e-9  # no extrapolation
    csv_out = tmp_path / "out.csv"
    r = CliRunner().invoke(app, ["export", str(path), "-c", "terrain,cmd_speed", "-o", str(csv_out)])
    assert r.exit_code == 0, r.stderr
    df2 = pd.read_csv(csv_out)
    assert set(df2["terrain"].dropna()) <= {"sand", "grass", "ice"}


@pytest.mark.parametrize("fmt,name", [("mcap", "a.mcap"), ("mcap-json", "a.mcap"), ("bag", "a.bag"),
                                      ("ros2", "a_ros2")])
def test_written_bytes_are_deterministic(fmt, name, log, tmp_path):
    a, b = tmp_path / "1", tmp_path / "2"
    for d in (a, b):
        d.mkdir()
        write_log(log, d / name, fmt)

    def content(p):
        if p.is_dir():
            return {f.name: f.read_bytes() for f in sorted(p.iterdir())}
        return p.read_bytes()

    assert content(a / name) == content(b / name)


def test_several_bags_are_one_run(tmp_path):
    log = full_log(t0=50.0)
    first = full_log(seed=1, t0=10.0)
    p1 = write_fixture(first, tmp_path, "bag")
    (tmp_path / "second").mkdir()
    p2 = write_fixture(log, tmp_path / "second", "mcap")
    both = load_log([p1, p2])
    assert both["gyro_z"].n == 800
    assert np.all(np.diff(both["gyro_z"].t) > 0)
    assert both.format == "ros1-bag+mcap"


def test_writer_leaves_no_partial_file_on_error(tmp_path):
    from terrainctl.errors import InputError
    from terrainctl.log import Log
    bad = Log(channels={}, format="x", paths=[])
    bad.add("gyro_z", np.array([-1.0, 0.0]), np.array([1.0, 2.0]))
    out = tmp_path / "bad.mcap"
    with pytest.raises(InputError):
        write_log(bad, out, "mcap")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["mcap", "bag", "ros2"])
def test_simulated_log_starting_at_zero(kind, tmp_path):
    log = full_log(t0=0.0, n=50)
    back = load_log([write_fixture(log, tmp_path, kind)])
    assert_same_channels(log, back)
    assert [w for w in back.warnings if "JointState effort" not in w] == []
    assert back["gyro_z"].t[0] == 0.0


def test_gyro_in_degrees_warning_for_a_bag(tmp_path):
    from terrainctl.log import Log
    log = Log(channels={}, format="x", paths=[])
    t = 10 + np.arange(100) * 0.01
    log.add("gyro_z", t, 120.0 * np.sin(t))   # deg/s values logged as if rad/s
    p = write_fixture(log, tmp_path, "bag")
    r = CliRunner().invoke(app, ["info", str(p), "--json"])
    assert r.exit_code == 0
    assert any("deg/s" in w and "gyro_z" in w for w in json.loads(r.stdout)["warnings"])
