"""Log -> ROS 2 MCAP, MCAP with JSON, ROS 1 bag, ROS 2 bag folder (sqlite3).

Canonical channels go to standard messages (header.stamp = sample time = log time):

| channels | topic | type |
|---|---|---|
| gyro_*, accel_* | /imu/data | sensor_msgs/Imu (angular_velocity, linear_acceleration) |
| odom_speed, odom_yaw_rate | /odom | nav_msgs/Odometry (twist.twist.linear.x, .angular.z) |
| cmd_speed, cmd_yaw_rate | /cmd_vel | geometry_msgs/TwistStamped (twist.linear.x, .angular.z) |
| wheel_omega_<w>, motor_current_<w> | /joint_states | sensor_msgs/JointState (velocity, effort by joint name) |
| other numeric channels | /<channel> | std_msgs/Float64 |
| labels (terrain, run, ...) | /<channel> | std_msgs/String |

A field with no sample at a message's stamp is written as NaN (null in JSON) and an IMU vector
that is absent altogether gets covariance[0] = -1 (REP 145), so every channel reads back on
exactly its own stamps with the generic-ros profile. Numeric messages are serialized in bulk:
one template message is serialized by rosbags, its byte layout walked, and the value columns
written into a tiled copy with numpy. Output bytes depend only on the log (values are written
exactly; `simulate` rounds its logs with `rounded_log` first, see there).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..channels import WHEELS
from ..errors import InputError, UsageError
from ..log import Log
from .atomic import atomic_path, is_ros2_bag
from .rawlayout import fill_column, walk

ROS_WRITE_FORMATS = ("mcap", "mcap-json", "bag", "ros2")
JOINT_NAMES = {"l": "left_wheel", "r": "right_wheel", "fl": "front_left_wheel",
               "fr": "front_right_wheel", "rl": "rear_left_wheel", "rr": "rear_right_wheel"}
IMU_FIELDS = {"gyro_x": ("angular_velocity", "x"), "gyro_y": ("angular_velocity", "y"),
              "gyro_z": ("angular_velocity", "z"), "accel_x": ("linear_acceleration", "x"),
              "accel_y": ("linear_acceleration", "y"), "accel_z": ("linear_acceleration", "z")}
ODOM_FIELDS = {"odom_speed": ("twist", "twist", "linear", "x"),
               "odom_yaw_rate": ("twist", "twist", "angular", "z")}
CMD_FIELDS = {"cmd_speed": ("twist", "linear", "x"), "cmd_yaw_rate": ("twist", "angular", "z")}
FRAMES = {"/imu/data": "imu_link", "/odom": "odom", "/cmd_vel": "base_link",
          "/joint_states": "base_link"}


@dataclass
class _Stream:
    topic: str
    msgtype: str                          # ROS 2 spelling, e.g. sensor_msgs/msg/Imu
    t_ns: np.ndarray
    columns: dict[tuple, np.ndarray] = field(default_factory=dict)  # leaf path -> values
    overrides: dict[tuple, Any] = field(default_factory=dict)       # constant template fields
    labels: np.ndarray | None = None     # std_msgs/String data
    header: bool = True


def _to_ns(t: np.ndarray, name: str) -> np.ndarray:
    if t.size and (not np.all(np.isfinite(t)) or t[0] < 0):
        raise InputError(f"channel {name}: time stamps must be finite and >= 0 to write a bag")
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _union(log: Log, names: list[str]) -> np.ndarray:
    return np.unique(np.concatenate([_to_ns(log.channels[n].t, n) for n in names]))


def _on(log: Log, name: str, t_ns: np.ndarray) -> np.ndarray:
    """Values of ``name`` at exactly ``t_ns`` (NaN where the channel has no sample)."""
    c = log.channels[name]
    own = _to_ns(c.t, name)
    idx = np.searchsorted(own, t_ns)
    idx_c = np.clip(idx, 0, max(own.size - 1, 0))
    hit = (idx < own.size) & (own[idx_c] == t_ns) if own.size else np.zeros(t_ns.shape, bool)
    out = np.full(t_ns.shape, np.nan)
    out[hit] = c.v[idx_c[hit]].astype(np.float64)
    return out


def ten_digits(v: np.ndarray) -> np.ndarray:
    """``v`` rounded to 10 significant digits: equal to ``float(f"{x:.10g}")`` for
    1e-12 <= |x| <= 1e30 (checked in the tests; powers of ten up to 1e22 are exact doubles) at a
    thirtieth of its cost. Rounding absorbs last-bit differences between installs, which made
    the sqlite sample bag differ in 1143 bytes on a fresh one."""
    v = np.asarray(v, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        shift = 9 - np.floor(np.log10(np.abs(v)))
        up = 10.0 ** np.abs(shift)
        rounded = np.where(shift >= 0, np.round(v * up) / up, np.round(v / up) * up)
    ok = np.isfinite(shift) & np.isfinite(up) & np.isfinite(rounded) & (v != 0)
    return np.where(ok, rounded, v)


def rounded_log(log: Log) -> Log:
    """A copy of ``log`` with every numeric value rounded to 10 significant digits, the precision
    the CSV writer prints. Simulated logs are rounded before they are written so that every
    format writes the same bytes on every install: the simulator's float64 values can differ in
    their last bits between two installs, and the binary formats store them exactly."""
    chans = {n: (c if c.is_label else replace(c, v=ten_digits(c.v))) for n, c in log.channels.items()}
    return replace(log, channels=chans)


def plan_streams(log: Log) -> list[_Stream]:
    """Which topics and messages ``log`` becomes (also used by docs and tests)."""
    streams: list[_Stream] = []
    done: set[str] = set()
    have = {n for n, c in log.channels.items() if c.n}

    imu = [n for n in IMU_FIELDS if n in have]
    if imu:
        t = _union(log, imu)
        s = _Stream("/imu/data", "sensor_msgs/msg/Imu", t)
        s.overrides[("orientation", "w")] = 1.0
        s.overrides[("orientation_covariance", 0)] = -1.0  # orientation not provided
        for vec in ("angular_velocity", "linear_acceleration"):
            names = [n for n, (v, _) in IMU_FIELDS.items() if v == vec]
            if not any(n in have for n in names):
                s.overrides[(f"{vec}_covariance", 0)] = -1.0
            for n in names:
                s.columns[IMU_FIELDS[n]] = _on(log, n, t) if n in have else np.full(t.shape, np.nan)
        streams.append(s)
        done.update(imu)
    for topic, msgtype, table in (("/odom", "nav_msgs/msg/Odometry", ODOM_FIELDS),
                                  ("/cmd_vel", "geometry_msgs/msg/TwistStamped", CMD_FIELDS)):
        names = [n for n in table if n in have]
        if not names:
            continue
        t = _union(log, names)
        s = _Stream(topic, msgtype, t)
        if topic == "/odom":
            s.overrides[("child_frame_id",)] = "base_link"
            s.overrides[("pose", "pose", "orientation", "w")] = 1.0
        for n in names:
            s.columns[table[n]] = _on(log, n, t)
        streams.append(s)
        done.update(names)
    joint = [n for w in WHEELS for n in (f"wheel_omega_{w}", f"motor_current_{w}") if n in have]
    # One JointState series per set of identical stamps, so no joint value is padded with NaN.
    groups: dict[bytes, list[str]] = {}
    for n in joint:
        groups.setdefault(_to_ns(log.channels[n].t, n).tobytes(), []).append(n)
    for members in groups.values():
        t = _to_ns(log.channels[members[0]].t, members[0])
        wheels = [w for w in WHEELS if f"wheel_omega_{w}" in members or f"motor_current_{w}" in members]
        s = _Stream("/joint_states", "sensor_msgs/msg/JointState", t)
        s.overrides[("name",)] = [JOINT_NAMES[w] for w in wheels]
        for arr, prefix in (("velocity", "wheel_omega_"), ("effort", "motor_current_")):
            if any(prefix + w in members for w in wheels):
                s.overrides[(arr,)] = np.zeros(len(wheels))
                for i, w in enumerate(wheels):
                    n = prefix + w
                    s.columns[(arr, i)] = (log.channels[n].v.astype(np.float64) if n in members
                                           else np.full(t.shape, np.nan))
        streams.append(s)
    done.update(joint)
    for n in sorted(have - done):
        c = log.channels[n]
        t = _to_ns(c.t, n)
        if c.is_label:
            streams.append(_Stream("/" + n, "std_msgs/msg/String", t, header=False,
                                   labels=np.array(["" if x is None else str(x) for x in c.v],
                                                   dtype=object)))
        else:
            streams.append(_Stream("/" + n, "std_msgs/msg/Float64", t, header=False,
                                   columns={("data",): c.v.astype(np.float64)}))
    return streams


# -- message construction ------------------------------------------------------------------

def _default(ts: Any, typename: str, overrides: dict[tuple, Any], prefix: tuple = ()) -> Any:
    """A message of ``typename`` with zeros/empty fields, except the given overrides."""
    _, flds = ts.fielddefs[typename]
    kwargs = {}
    for name, desc in flds:
        key = prefix + (name,)
        node = desc[0]
        if key in overrides:
            val = overrides[key]
            if node == 4 and desc[1][0][0] == 1 and desc[1][0][1][0] != "string":
                val = np.asarray(val, dtype=_np_base(desc[1][0][1][0]))
            kwargs[name] = val
            continue
        if node == 1:
            base = desc[1][0]
            kwargs[name] = "" if base == "string" else (False if base == "bool" else
                                                      0.0 if base.startswith("float") else 0)
        elif node == 2:
            kwargs[name] = _default(ts, desc[1], overrides, key)
        elif node == 3:
            sub, n = desc[1]
            if sub[0] == 1 and sub[1][0] != "string":
                arr = np.zeros(n, dtype=_np_base(sub[1][0]))
                for (k, i), v in ((k[-2:], v) for k, v in overrides.items()
                                  if len(k) == len(key) + 1 and k[:-1] == key):
                    arr[i] = v
                kwargs[name] = arr
            elif sub[0] == 1:
                kwargs[name] = [""] * n
            else:
                kwargs[name] = [_default(ts, sub[1], overrides, key + (i,)) for i in range(n)]
        else:
            sub = desc[1][0]
            kwargs[name] = np.zeros(0, dtype=_np_base(sub[1][0])) if sub[0] == 1 and \
                sub[1][0] != "string" else []
    return ts.types[typename](**kwargs)


def _np_base(base: str) -> Any:
    return {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8,
            "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16, "int32": np.int32,
            "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
            "float32": np.float32, "float64": np.float64}[base]


def _template_overrides(s: _Stream, ros1: bool) -> dict[tuple, Any]:
    ov = dict(s.overrides)
    if s.header:
        ov[("header", "frame_id")] = FRAMES.get(s.topic, "base_link")
    return ov


def _serialize_stream(s: _Stream, ts: Any, ros1: bool) -> list[bytes]:
    """Every message of ``s`` serialized (CDR or ROS 1), numeric fields filled in bulk."""
    n = s.t_ns.size
    if s.labels is not None:
        T = ts.types["std_msgs/msg/String"]
        ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
        return [bytes(ser(T(data=str(x)), "std_msgs/msg/String")) for x in s.labels]
    tmpl = _default(ts, s.msgtype, _template_overrides(s, ros1))
    raw = bytes(ts.serialize_ros1(tmpl, s.msgtype) if ros1 else ts.serialize_cdr(tmpl, s.msgtype))
    lay = walk(raw, s.msgtype, ts.fielddefs, cdr=not ros1)
    block = np.tile(np.frombuffer(raw, dtype=np.uint8), (n, 1))
    if s.header:
        sec, nsec = np.divmod(s.t_ns, 1_000_000_000)
        fill_column(block, *lay.locate(("header", "stamp", "sec")), sec)
        fill_column(block, *lay.locate(("header", "stamp", "nanosec")), nsec)
        if ros1:
            fill_column(block, *lay.locate(("header", "seq")), np.arange(n) % (1 << 32))
    for path, vals in s.columns.items():
        loc = lay.locate(path)
        if loc is None:
            raise UsageError(f"internal layout error: {s.msgtype} has no field {path}")
        fill_column(block, *loc, vals)
    return [r.tobytes() for r in block]


def _plain(obj: Any) -> Any:
    if is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in fields(obj)
                if not f.name.startswith("__")}
    if isinstance(obj, np.ndarray):
        return [_plain(x) for x in obj.tolist()]
    if isinstance(obj, (list, tuple)):
        return [_plain(x) for x in obj]
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


_SLOT = re.compile(r'"__slot(\d+)__"')


def _json_stream(s: _Stream, ts: Any) -> list[bytes]:
    if s.labels is not None:
        return [json.dumps({"data": str(x)}).encode() for x in s.labels]
    tmpl = _plain(_default(ts, s.msgtype, _template_overrides(s, False)))
    cols: list[np.ndarray] = []
    ints: list[bool] = []

    def put(path: tuple, col: np.ndarray, is_int: bool) -> None:
        node = tmpl
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = f"__slot{len(cols)}__"
        cols.append(col)
        ints.append(is_int)

    if s.header:
        sec, nsec = np.divmod(s.t_ns, 1_000_000_000)
        put(("header", "stamp", "sec"), sec, True)
        put(("header", "stamp", "nanosec"), nsec, True)
    for path, vals in s.columns.items():
        put(path, vals, False)
    parts = _SLOT.split(json.dumps(tmpl, separators=(",", ":")))
    lists = [c.tolist() for c in cols]
    out = []
    for i in range(s.t_ns.size):
        buf = []
        for j, p in enumerate(parts):
            if j % 2 == 0:
                buf.append(p)
            else:
                k = int(p)
                v = lists[k][i]
                buf.append(str(int(v)) if ints[k] else ("null" if v != v or v in (np.inf, -np.inf)
                                                        else repr(float(v))))
        out.append("".join(buf).encode())
    return out


def _json_schema(ts: Any, typename: str) -> dict:
    def of(desc: tuple) -> dict:
        node = desc[0]
        if node == 1:
            base = desc[1][0]
            if base == "string":
                return {"type": "string"}
            if base == "bool":
                return {"type": "boolean"}
            return {"type": "number" if base.startswith("float") else "integer"}
        if node == 2:
            return struct(desc[1])
        sub = desc[1][0]
        out = {"type": "array", "items": of(sub)}
        if node == 3:
            out["minItems"] = out["maxItems"] = desc[1][1]
        return out

    def struct(t: str) -> dict:
        _, flds = ts.fielddefs[t]
        return {"type": "object", "title": t, "properties": {n: of(d) for n, d in flds}}

    return struct(typename)


def _order(streams: list[_Stream]) -> list[tuple[int, int]]:
    """(stream, row) pairs in time order, ties by stream order: a stable, merged stream."""
    t = np.concatenate([s.t_ns for s in streams])
    sid = np.concatenate([np.full(s.t_ns.size, i) for i, s in enumerate(streams)])
    row = np.concatenate([np.arange(s.t_ns.size) for s in streams])
    o = np.lexsort((row, sid, t))
    return list(zip(sid[o].tolist(), row[o].tolist()))


def _connections(streams: list[_Stream], add: Any) -> list[Any]:
    """One connection per topic (several streams, e.g. JointState groups, may share a topic)."""
    by_topic: dict[str, Any] = {}
    out = []
    for s in streams:
        if s.topic not in by_topic:
            by_topic[s.topic] = add(s)
        out.append(by_topic[s.topic])
    return out


# -- writers --------------------------------------------------------------------------------

def write_ros(log: Log, path: str | Path, fmt: str, compression: str | None = None,
              replace_folder: bool = False) -> None:
    """Write ``log`` as ``fmt`` (mcap, mcap-json, bag, ros2) atomically.

    ``compression``: for "bag" one of None, "bz2", "lz4" (chunk compression); for MCAP
    "zstd" (default), "lz4" or "none"."""
    if fmt not in ROS_WRITE_FORMATS:
        raise UsageError(f"unknown ROS output format {fmt!r}; choose one of {', '.join(ROS_WRITE_FORMATS)}")
    streams = plan_streams(log)
    if not streams:
        raise InputError(f"{log.label}: no channel with samples to write")
    target = Path(path)
    folder = dict(suffix="", is_own_folder=is_ros2_bag, replace_folder=replace_folder) \
        if fmt == "ros2" else {}
    with atomic_path(target, **folder) as tmp:
        if fmt == "mcap":
            _write_mcap(streams, tmp, json_mode=False, compression=compression)
        elif fmt == "mcap-json":
            _write_mcap(streams, tmp, json_mode=True, compression=compression)
        elif fmt == "bag":
            _write_bag1(streams, tmp, compression)
        else:
            _write_ros2(streams, tmp)
            _rename_storage(tmp, target.name)


def _write_mcap(streams: list[_Stream], path: Path, json_mode: bool,
                compression: str | None) -> None:
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_HUMBLE)
    comp = {None: CompressionType.ZSTD, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    payloads = [(_json_stream(s, ts) if json_mode else _serialize_stream(s, ts, ros1=False))
                for s in streams]
    with path.open("wb") as f:
        w = Writer(f, compression=comp)
        w.start(profile="" if json_mode else "ros2", library="terrainctl")
        schema_ids: dict[str, int] = {}
        for s in streams:
            if s.msgtype not in schema_ids:
                if json_mode:
                    data = json.dumps(_json_schema(ts, s.msgtype), sort_keys=True).encode()
                    schema_ids[s.msgtype] = w.register_schema(s.msgtype, "jsonschema", data)
                else:
                    text = ts.generate_msgdef(s.msgtype, ros_version=2)[0]
                    schema_ids[s.msgtype] = w.register_schema(s.msgtype, "ros2msg", text.encode())
        chan_ids = _connections(streams, lambda s: w.register_channel(
            s.topic, "json" if json_mode else "cdr", schema_ids[s.msgtype]))
        seq = 0
        for si, row in _order(streams):
            t = int(streams[si].t_ns[row])
            w.add_message(chan_ids[si], log_time=t, data=payloads[si][row], publish_time=t,
                          sequence=seq)
            seq += 1
        w.finish()


def _write_bag1(streams: list[_Stream], path: Path, compression: str | None) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS1_NOETIC)
    payloads = [_serialize_stream(s, ts, ros1=True) for s in streams]
    w = Writer(path)
    if compression:
        try:
            w.set_compression({"bz2": Writer.CompressionFormat.BZ2,
                               "lz4": Writer.CompressionFormat.LZ4}[compression])
        except KeyError:
            raise UsageError(f"bag compression must be bz2 or lz4, not {compression!r}") from None
    with w:
        conns = _connections(streams, lambda s: w.add_connection(s.topic, s.msgtype, typestore=ts))
        for si, row in _order(streams):
            w.write(conns[si], int(streams[si].t_ns[row]), payloads[si][row])


def _rename_storage(folder: Path, name: str) -> None:
    """rosbags names the .db3 after the (temporary) folder; use the ROS 2 convention <name>_0.db3."""
    old = f"{folder.name}.db3"
    new = f"{name}_0.db3"
    if not re.fullmatch(r"[A-Za-z0-9_.\-]+", new) or not (folder / old).is_file():
        return
    (folder / old).rename(folder / new)
    meta = folder / "metadata.yaml"
    meta.write_text(meta.read_text(encoding="utf-8").replace(old, new), encoding="utf-8")


def _write_ros2(streams: list[_Stream], path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_HUMBLE)
    payloads = [_serialize_stream(s, ts, ros1=False) for s in streams]
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = _connections(streams, lambda s: w.add_connection(s.topic, s.msgtype, typestore=ts))
        for si, row in _order(streams):
            w.write(conns[si], int(streams[si].t_ns[row]), payloads[si][row])


def written_as() -> list[tuple[str, str, str, str, str]]:
    """(channel, SI unit, topic, message type, field path) for every canonical channel, as
    write_ros lays them out (the table in docs/profiles.md is generated from this)."""
    from ..channels import CHANNELS
    log = Log(channels={}, format="", paths=[])
    for n, spec in CHANNELS.items():
        v = np.array(["a", "b"], dtype=object) if spec.kind == "label" else np.zeros(2)
        log.add(n, np.array([1.0, 2.0]), v)
    rows = []
    rev = {v: k for k, v in JOINT_NAMES.items()}
    for s in plan_streams(log):
        if s.labels is not None:
            rows.append((s.topic[1:], "", s.topic, s.msgtype, "data"))
            continue
        for path in s.columns:
            if s.msgtype.endswith("JointState"):
                arr, i = path
                w = rev[s.overrides[("name",)][i]]
                ch = ("wheel_omega_" if arr == "velocity" else "motor_current_") + w
                field_path = f"{arr}[name={s.overrides[('name',)][i]}]"
            else:
                table = {**{v: k for k, v in IMU_FIELDS.items()}, **{v: k for k, v in ODOM_FIELDS.items()},
                         **{v: k for k, v in CMD_FIELDS.items()}}
                ch = table.get(path, s.topic[1:])
                field_path = ".".join(str(p) for p in path)
            rows.append((ch, CHANNELS[ch].unit, s.topic, s.msgtype, field_path))
    return sorted(rows)
