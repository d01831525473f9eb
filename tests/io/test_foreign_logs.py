"""Issue 12: logs as other people's tools write them, each written here with the real writer
libraries (mcap's Writer and its options, rosbags' ROS 1 / ROS 2 writers)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.errors import InputError
from terrainctl.io import load_log
from terrainctl.io.summary import summarize

from foreign import (T0, float64_stream, imu_stream, joint_stream, store, twist_stream,
                     write_mcap, write_ros2_bag)

runner = CliRunner()


def _info(*args):
    r = runner.invoke(app, ["info", *map(str, args), "--json"])
    assert "Traceback" not in r.stderr
    return r


def _stream_count(path):
    """Messages mcap's own StreamReader reads before the file ends (the independent count)."""
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    n = 0
    with path.open("rb") as f:
        try:
            for rec in StreamReader(f).records:
                n += isinstance(rec, Message)
        except (McapError, struct.error):  # what the library raises at the cut
            pass
    return n


# 1. summary without repeated channel records --------------------------------------------
@pytest.mark.parametrize("opts", [dict(repeat_channels=False),
                                  dict(repeat_channels=False, repeat_schemas=False),
                                  dict(use_chunking=False), dict(use_statistics=False)])
def test_mcap_without_repeated_channels_reads_every_message(tmp_path, opts):
    p = write_mcap(tmp_path / "a.mcap", [imu_stream(50)], **opts)
    log = load_log([p])
    np.testing.assert_array_equal(log["gyro_z"].v, np.arange(50.0))
    assert [t.count for t in log.topics] == [50]


# 2. truncation ---------------------------------------------------------------------------
@pytest.mark.parametrize("frac", [0.3, 0.6, 0.95])
def test_truncated_mcap_keeps_every_complete_message(tmp_path, frac):
    full = write_mcap(tmp_path / "full.mcap", [imu_stream(400)], chunk_size=2048)
    data = full.read_bytes()
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: int(len(data) * frac)])
    want = _stream_count(p)
    assert 0 < want <= 400
    r = _info(p)
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["channels"]["gyro_z"]["n"] == want
    assert any("ends early" in w for w in s["warnings"])
    assert _info(p, "--strict").exit_code == 3


# 3. chunk CRC ----------------------------------------------------------------------------
@pytest.mark.parametrize("repeat", [True, False])
def test_flipped_byte_in_a_chunk_drops_it_with_its_time_range(tmp_path, repeat):
    from mcap.reader import make_reader
    from mcap.writer import CompressionType
    p = write_mcap(tmp_path / "a.mcap", [imu_stream(400)], chunk_size=4096,
                   compression=CompressionType.NONE, repeat_channels=repeat)
    with p.open("rb") as f:
        cis = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    ci = cis[1]
    bad = bytearray(p.read_bytes())
    # A byte inside the records of the second chunk (past its header), e.g. a value digit.
    bad[ci.chunk_start_offset + ci.chunk_length - 40] ^= 0x10
    p.write_bytes(bytes(bad))
    n_chunk = sum(ci.message_start_time <= t <= ci.message_end_time
                  for t in imu_stream(400)[2])
    r = _info(p)
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["channels"]["gyro_z"]["n"] == 400 - n_chunk
    span = f"from {ci.message_start_time * 1e-9:.3f} s to {ci.message_end_time * 1e-9:.3f} s"
    assert any("CRC" in w and span in w for w in s["warnings"]), s["warnings"]
    r = _info(p, "--strict")
    assert r.exit_code == 3 and "CRC" in r.stderr
    out = tmp_path / "out.csv"
    r = runner.invoke(app, ["export", str(p), "-c", "gyro_z", "-o", str(out), "--strict"])
    assert r.exit_code == 3 and not out.exists()


def test_changed_byte_outside_chunks_fails_the_data_section_crc(tmp_path):
    # Unchunked messages carry no chunk CRC: only the DataEnd record's data-section CRC can
    # tell that a payload byte changed.
    p = write_mcap(tmp_path / "a.mcap", [imu_stream(200)], use_chunking=False,
                   enable_data_crcs=True)
    clean = _info(p)
    assert clean.exit_code == 0 and not any("CRC" in w for w in json.loads(clean.stdout)["warnings"])
    bad = bytearray(p.read_bytes())
    bad[len(bad) // 2] ^= 0x10
    p.write_bytes(bytes(bad))
    r = _info(p)
    assert r.exit_code == 0, r.stderr
    assert any("data section CRC" in w for w in json.loads(r.stdout)["warnings"])
    r = _info(p, "--strict")
    assert r.exit_code == 3 and "data section CRC" in r.stderr


def test_data_section_crc_matches_mcaps_own_check(tmp_path):
    from mcap.stream_reader import CRCValidationError, StreamReader

    from terrainctl.io.mcap_chunks import data_section_crc_ok
    p = write_mcap(tmp_path / "a.mcap", [imu_stream(300)], chunk_size=2048,
                   enable_data_crcs=True)
    data = bytearray(p.read_bytes())
    for flip in (None, 40, len(data) // 3, len(data) // 2):
        d = bytearray(data)
        if flip is not None:
            d[flip] ^= 0x01
        q = tmp_path / f"f{flip}.mcap"
        q.write_bytes(bytes(d))
        lib_ok = True
        try:
            with q.open("rb") as f:
                for _ in StreamReader(f, validate_crcs=True).records:
                    pass
        except CRCValidationError:
            lib_ok = False
        except Exception:  # noqa: BLE001 - a flip in a record header: not a CRC verdict
            continue
        with q.open("rb") as f:
            assert data_section_crc_ok(f, len(d)) in (lib_ok, None if lib_ok else False)


# 4. empty files, empty schema text, empty ROS 1 bag --------------------------------------
def test_empty_mcap_is_read_not_refused(tmp_path):
    p = write_mcap(tmp_path / "empty.mcap", [])
    r = _info(p)
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["topics"] == [] and s["channels"] == {} and s["duration_s"] == 0.0


def test_schema_with_empty_text_is_a_message_without_fields(tmp_path):
    ts = store()
    from rosbags.typesys import get_types_from_msg
    ts.register(get_types_from_msg("", "acme_msgs/msg/Tick"))
    raw = bytes(ts.serialize_cdr(ts.types["acme_msgs/msg/Tick"](), "acme_msgs/msg/Tick"))
    p = write_mcap(tmp_path / "tick.mcap", [("/tick", "acme_msgs/msg/Tick",
                                             [T0 + i * 10**8 for i in range(10)], [raw] * 10)],
                   schema_text="")
    s = summarize(load_log([p]))
    assert s["topics"][0]["decoded"] and s["topics"][0]["count"] == 10
    assert not any("definition" in w for w in s["warnings"])


def test_empty_ros1_bag_is_not_reported_truncated(tmp_path):
    from rosbags.rosbag1 import Writer
    p = tmp_path / "empty.bag"
    with Writer(p):
        pass
    r = _info(p)
    assert r.exit_code == 0, r.stderr
    assert not any("index" in w for w in json.loads(r.stdout)["warnings"])


# 5. ROS 2 sqlite3 folders ----------------------------------------------------------------
def _edit_metadata(bag, fn):
    from ruamel.yaml import YAML
    y = YAML()
    meta = y.load((bag / "metadata.yaml").read_text())
    fn(meta["rosbag2_bagfile_information"])
    with (bag / "metadata.yaml").open("w") as f:
        y.dump(meta, f)


def test_sqlite3_folder_with_other_qos_in_metadata_reads_every_message(tmp_path):
    bag = write_ros2_bag(tmp_path / "qos", [imu_stream(30)])

    def other_qos(info):
        for t in info["topics_with_message_count"]:
            t["topic_metadata"]["offered_qos_profiles"] = (
                "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n")
    _edit_metadata(bag, other_qos)
    log = load_log([bag])
    np.testing.assert_array_equal(log["gyro_z"].v, np.arange(30.0))


def test_sqlite3_folder_with_unknown_serialization_format_lists_the_topic(tmp_path):
    ts = store()
    F = ts.types["std_msgs/msg/Float64"]
    other = ("/other", "std_msgs/msg/Float64", [T0 + i * 10**8 for i in range(5)],
             [bytes(ts.serialize_cdr(F(data=1.0), "std_msgs/msg/Float64"))] * 5)
    bag = write_ros2_bag(tmp_path / "fmt", [imu_stream(20), other],
                         **{"/other": {"serialization_format": "json"}})
    r = _info(bag)
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    other_t = next(t for t in s["topics"] if t["topic"] == "/other")
    assert not other_t["decoded"] and "json" in other_t["reason"] and other_t["count"] == 5
    assert s["channels"]["gyro_z"]["n"] == 20


def test_fewer_messages_than_the_index_counts_is_a_warning(tmp_path):
    bag = write_ros2_bag(tmp_path / "cnt", [imu_stream(30)])

    def more(info):
        info["topics_with_message_count"][0]["message_count"] = 40
    _edit_metadata(bag, more)
    s = summarize(load_log([bag]))
    assert any("metadata.yaml counts 40" in w and "hold 30" in w for w in s["warnings"])


# 6. every topic, the log's real duration -------------------------------------------------
def test_info_lists_undecodable_topics_and_the_whole_duration(tmp_path):
    a = write_mcap(tmp_path / "a.mcap", [float64_stream(218, "/unmapped_thing", 10**8)])
    p = write_mcap(tmp_path / "b.mcap", [("/cbor", "x", [T0, T0 + 5 * 10**9], [b"\xa0", b"\xa0"])],
                   encoding="cbor", schema_encoding="")
    s = summarize(load_log([a]))
    assert s["channels"] == {}
    assert s["duration_s"] == pytest.approx(21.7, abs=1e-6)
    s = summarize(load_log([p]))
    t = s["topics"][0]
    assert (t["topic"], t["count"], t["encoding"], t["decoded"]) == ("/cbor", 2, "cbor", False)
    assert "cbor" in t["reason"] and s["duration_s"] == pytest.approx(5.0)


# 7. rates --------------------------------------------------------------------------------
def test_rate_over_a_run_of_several_files(tmp_path):
    paths = [write_mcap(tmp_path / f"part{k}.mcap",
                        [float64_stream(500, "/fast", 2 * 10**6, t0=T0 + k * 10**9)])
             for k in range(3)]
    log = load_log(paths)
    t = next(t for t in log.topics if t.topic == "/fast")
    assert t.count == 1500
    assert t.rate_hz == pytest.approx(500.0, rel=0.01)


def test_imu_delivered_in_pairs_has_its_nominal_rate_and_no_gaps(tmp_path):
    times = sorted(T0 + k * 2 * 10**7 + d for k in range(300) for d in (0, 400_000))
    log = load_log([write_mcap(tmp_path / "pairs.mcap", [imu_stream(0, times=times)])])
    c = log["gyro_z"]
    assert c.rate_hz == pytest.approx(100.0, rel=0.01)
    assert c.gaps() == []
    df = log.aligned(["gyro_z"], rate_hz=100.0)
    assert float(df["gyro_z"].isna().mean()) == 0.0
    t = next(t for t in log.topics if t.topic == "/imu/data")
    assert t.rate_hz == pytest.approx(100.0, rel=0.01)


# 8. mapping ------------------------------------------------------------------------------
def test_twiststamped_maps_to_commands_only_on_command_topics(tmp_path):
    p = write_mcap(tmp_path / "v.mcap", [twist_stream(20, "/velocity", 0.3),
                                         twist_stream(20, "/robot/cmd_vel_out", 0.7)])
    log = load_log([p])
    np.testing.assert_array_equal(log["cmd_yaw_rate"].v, np.full(20, 0.7))
    s = summarize(log)
    assert s["channels"]["cmd_yaw_rate"]["source"].startswith("/robot/cmd_vel_out.")
    assert "TwistStamped" in s["channels"]["cmd_yaw_rate"]["rule"]
    only = load_log([write_mcap(tmp_path / "m.mcap", [twist_stream(20, "/velocity", 0.3)])])
    assert "cmd_yaw_rate" not in only.channels and "cmd_speed" not in only.channels


PROFILE = """name = "wheels"
kind = "ros"
{effort}
[[map]]
type = "sensor_msgs/msg/JointState"
field = "effort[name=left_wheel]"
channel = "motor_current_l"
unit = "A"
"""


@pytest.mark.parametrize("effort", ["", 'joint_effort = "current"', 'joint_effort = "torque"'])
def test_joint_effort_warns_unless_the_profile_says_what_it_is(tmp_path, effort):
    p = write_mcap(tmp_path / "j.mcap", [joint_stream(10, 2.5)])
    prof = tmp_path / "wheels.toml"
    prof.write_text(PROFILE.format(effort=effort))
    log = load_log([p], profile=str(prof))
    warned = any("JointState effort as motor current" in w for w in log.warnings)
    if "torque" in effort:
        assert "motor_current_l" not in log.channels
    else:
        np.testing.assert_array_equal(log["motor_current_l"].v, np.full(10, 2.5))
        assert warned == (effort == "")


def test_topic_without_leading_slash_maps_by_source(tmp_path):
    p = write_mcap(tmp_path / "n.mcap", [imu_stream(10, topic="imu/data")])
    prof = tmp_path / "p.toml"
    prof.write_text('name = "p"\n[[map]]\nsource = "/imu/data.angular_velocity.z"\n'
                    'channel = "gyro_z"\nunit = "rad/s"\n')
    log = load_log([p], profile=str(prof))
    np.testing.assert_array_equal(log["gyro_z"].v, np.arange(10.0))


# 9. paths --------------------------------------------------------------------------------
def test_info_dot_inside_a_bag_folder(tmp_path, monkeypatch):
    bag = write_ros2_bag(tmp_path / "bag", [imu_stream(10)])
    monkeypatch.chdir(bag)
    r = _info(".")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["channels"]["gyro_z"]["n"] == 10


def test_plain_folder_of_logs_points_to_globs_and_batch(tmp_path):
    d = tmp_path / "logs"
    d.mkdir()
    for k in range(2):
        write_mcap(d / f"run{k}.mcap", [imu_stream(5)])
    r = _info(d)
    assert r.exit_code == 3
    assert "*.mcap" in r.stderr and "batch" in r.stderr and "without metadata" not in r.stderr
    with pytest.raises(InputError, match="folder of 2 log"):
        load_log([d])


def test_joint_effort_must_be_current_or_torque():
    from terrainctl.errors import ProfileError
    from terrainctl.io.profiles import parse_profile
    assert parse_profile('name = "a"\njoint_effort = "torque"\n').joint_effort == "torque"
    with pytest.raises(ProfileError, match="joint_effort"):
        parse_profile('name = "a"\njoint_effort = "Nm"\n')
