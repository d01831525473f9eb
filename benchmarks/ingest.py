"""Ingest benchmark: terrainctl vs rosbags' plain iterate-and-deserialize.

Writes a ROS 2 bag with mcap storage, a ROS 1 bag and a bare ROS 2 .mcap file, each with 200k sensor_msgs/Imu
(/imu/data, 200 Hz) and 100k sensor_msgs/JointState (/joint_states, 100 Hz, 2 wheels), then
times (best of --repeat runs):
  baseline: rosbags AnyReader over the same two topics, deserializing every message;
  terrainctl: load_log with the generic-ros profile (10 channels).
Prints the time ratio terrainctl/baseline and terrainctl's peak traced memory (tracemalloc) as
a multiple of the output arrays' size.

    python benchmarks/ingest.py [--imu 200000] [--joints 100000] [--repeat 3] [--keep DIR]
"""

from __future__ import annotations

import argparse
import gc
import shutil
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from terrainctl.io import load_log
from terrainctl.io.ros_write import _connections, _order, _serialize_stream, plan_streams
from terrainctl.log import Log


def make_log(n_imu: int, n_joint: int) -> Log:
    rng = np.random.default_rng(7)
    log = Log(channels={}, format="bench", paths=[])
    t0 = 1_700_000_000.0
    t = t0 + np.arange(n_imu) / 200.0
    for ch in ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"):
        log.add(ch, t, rng.normal(size=n_imu))
    tj = t0 + np.arange(n_joint) / 100.0
    for ch in ("wheel_omega_l", "wheel_omega_r", "motor_current_l", "motor_current_r"):
        log.add(ch, tj, rng.normal(size=n_joint))
    return log


def write_ros2_mcap_bag(log: Log, path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_HUMBLE)
    streams = plan_streams(log)
    payloads = [_serialize_stream(s, ts, ros1=False) for s in streams]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = _connections(streams, lambda s: w.add_connection(s.topic, s.msgtype, typestore=ts))
        for si, row in _order(streams):
            w.write(conns[si], int(streams[si].t_ns[row]), payloads[si][row])


def baseline(path: Path) -> float:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    t0 = time.perf_counter()
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic in ("/imu/data", "/joint_states")]
        n = 0
        for conn, _t, raw in r.messages(connections=conns):
            r.deserialize(raw, conn.msgtype)
            n += 1
    return time.perf_counter() - t0


def ours(path: Path) -> tuple[float, Log]:
    t0 = time.perf_counter()
    log = load_log([path], profile="generic-ros")
    return time.perf_counter() - t0, log


def peak_memory(path: Path) -> tuple[int, int]:
    gc.collect()
    tracemalloc.start()
    log = load_log([path], profile="generic-ros")
    _cur, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    arrays = {id(a): a for c in log.channels.values() for a in (c.t, c.v)}  # t is shared per topic
    out = sum(a.nbytes for a in arrays.values())
    return peak, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--imu", type=int, default=200_000)
    ap.add_argument("--joints", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", type=Path, default=None, help="write the bags here and keep them")
    a = ap.parse_args()
    work = a.keep or Path(tempfile.mkdtemp(prefix="terrainctl-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    log = make_log(a.imu, a.joints)
    bags = {"ros2 mcap bag": work / "bench_ros2_mcap", "ros1 bag": work / "bench.bag",
            "bare mcap": work / "bench.mcap"}
    t0 = time.perf_counter()
    if not bags["ros2 mcap bag"].exists():
        write_ros2_mcap_bag(log, bags["ros2 mcap bag"])
    if not bags["ros1 bag"].exists():
        from terrainctl.io.ros_write import write_ros
        write_ros(log, bags["ros1 bag"], "bag")
    if not bags["bare mcap"].exists():
        from terrainctl.io.ros_write import write_ros
        write_ros(log, bags["bare mcap"], "mcap")
    print(f"wrote {a.imu} Imu + {a.joints} JointState messages per bag in "
          f"{time.perf_counter() - t0:.1f} s ({work})")
    try:
        for name, p in bags.items():
            tb = min(baseline(p) for _ in range(a.repeat))
            runs = [ours(p) for _ in range(a.repeat)]
            to = min(r[0] for r in runs)
            got = runs[0][1]
            assert got["gyro_z"].n == a.imu and got["motor_current_r"].n == a.joints, "incomplete read"
            peak, out = peak_memory(p)
            print(f"{name:14s} rosbags iterate+deserialize {tb:6.2f} s | terrainctl {to:6.2f} s | "
                  f"ratio {to / tb:5.3f} | peak {peak / 1e6:6.1f} MB = {peak / out:4.2f} x output "
                  f"arrays ({out / 1e6:.1f} MB, {len(got.channels)} channels)")
    finally:
        if a.keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
