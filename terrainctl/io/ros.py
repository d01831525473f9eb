"""ROS 1 bags, ROS 2 bags (sqlite3 / mcap storage, bare .db3) and MCAP files -> Log.

Reading plan, chosen for speed (per-message Python deserialization dominates):
1. open: one reader per file (``io/readers.py`` protocol; ``read_mcap.McapReader``,
   ``read_bags.Bag1Reader`` / ``Db3Reader``) lists every connection (topic, type, encoding,
   count, and why it cannot be decoded) without reading messages;
2. select: resolve the profile's mappings against the decodable topics
   (``fieldpath.select_mappings``);
3. accumulate: read each file once, only the connections of selected topics, as raw bytes, and
   decode them in bulk where a topic's messages share one byte layout (``io/accumulate.py``);
4. assemble: time base per topic, one channel per mapping that yields data (``io/assemble.py``).

``info`` describes the whole log: every topic of every file, decodable or not, the first to
last message time of the run, and rates as messages over each topic's span.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..log import Log, TopicInfo
from . import detect
from .accumulate import TopicData
from .assemble import add_channels, is_label, ns_to_s, topic_columns
from .fieldpath import Selection, normalize_type, select_mappings, validate_mappings
from .profiles import Profile, builtin_profiles, load_profile
from .readers import Connection, LogReader, ReadOptions
from .typestores import load_msg_dir

# Topics of these types are never decoded (large, and no canonical channel lives there).
SKIP_TYPES = {normalize_type(t) for t in (
    "sensor_msgs/Image", "sensor_msgs/CompressedImage", "sensor_msgs/PointCloud2",
    "sensor_msgs/PointCloud", "sensor_msgs/LaserScan", "theora_image_transport/Packet",
    "foxglove/CompressedImage", "foxglove/RawImage", "foxglove/PointCloud")}
DEFAULT_ROS_PROFILE = "generic-ros"
JOINT_EFFORT_TYPE = normalize_type("sensor_msgs/JointState")


@dataclass
class _Topic:
    """One topic over all files of the run."""

    name: str
    msgtype: str
    encoding: str
    count: int = 0
    reason: str = ""            # why none of its connections decodes ("" = decodable)


# -- 1. open -------------------------------------------------------------------------------

def open_readers(path: Path, fmt: str, opts: ReadOptions) -> list[LogReader]:
    from .read_bags import Bag1Reader, Db3Reader, open_ros2_folder
    from .read_mcap import McapReader
    if fmt == detect.MCAP:
        return [McapReader(path, opts)]
    if fmt == detect.ROS1_BAG:
        return [Bag1Reader(path, opts)]
    if fmt == detect.ROS2_BAG:
        return open_ros2_folder(path, opts)
    if fmt == detect.ROS2_DB3:
        return [Db3Reader(path, opts)]
    raise InputError(f"{path}: format {fmt} is not a bag or MCAP")


def list_topics(readers: list[LogReader]) -> dict[str, _Topic]:
    topics: dict[str, _Topic] = {}
    for r in readers:
        for c in r.connections:
            t = topics.get(c.topic)
            if t is None:
                t = topics[c.topic] = _Topic(c.topic, c.msgtype, c.encoding, reason=c.reason)
            elif c.decodable:
                t.reason = ""
            t.count += c.count
    for t in topics.values():
        if not t.reason and normalize_type(t.msgtype) in SKIP_TYPES:
            t.reason = "image / point cloud type, never decoded"
    return topics


# -- 2. select -----------------------------------------------------------------------------

def _auto_profile(topics: dict[str, tuple[str, int]]) -> Profile:
    best, best_hits = None, -1.0
    for prof in builtin_profiles():
        if prof.kind != "ros":
            continue
        sels, _ = select_mappings(prof.maps, topics)
        hits = len({x.mapping.channel for x in sels}) + (0.5 if prof.name == DEFAULT_ROS_PROFILE else 0)
        if hits > best_hits:
            best, best_hits = prof, hits
    return best if best is not None else load_profile(DEFAULT_ROS_PROFILE)


def select(topics: dict[str, _Topic], profile: Profile | None, log: Log
           ) -> tuple[Profile, list[Selection]]:
    readable = {t.name: (t.msgtype, t.count) for t in topics.values() if not t.reason}
    if profile is None:
        profile = _auto_profile(readable)
    log.meta["profile"] = profile.name
    sels, warns = select_mappings(profile.maps, readable)
    log.warnings.extend(warns)
    return profile, _effort_rule(sels, topics, profile, log)


def _effort_rule(sels: list[Selection], topics: dict[str, _Topic], profile: Profile,
                 log: Log) -> list[Selection]:
    """JointState ``effort`` is motor current only when the profile says so; many drivers put
    joint torque there. ``joint_effort = "torque"`` drops those mappings."""
    def from_effort(s: Selection) -> bool:
        return (s.mapping.channel.startswith("motor_current")
                and str(s.path).startswith("effort")
                and normalize_type(topics[s.topic].msgtype) == JOINT_EFFORT_TYPE)
    effort = [s for s in sels if from_effort(s)]
    if not effort or profile.joint_effort == "current":
        return sels
    if profile.joint_effort == "torque":
        log.warnings.append(f"profile {profile.name}: joint_effort = \"torque\": JointState "
                            "effort is not read as motor current")
        return [s for s in sels if not from_effort(s)]
    log.meta["effort_as_current"] = True
    return sels


# -- 3. accumulate -------------------------------------------------------------------------

def accumulate(readers: list[LogReader], sels: list[Selection]) -> dict[str, TopicData]:
    by_topic: dict[str, list[Selection]] = {}
    for s in sels:
        by_topic.setdefault(s.topic, []).append(s)
    data = {t: TopicData(t, "", ss, [is_label(x.mapping.channel) for x in ss])
            for t, ss in by_topic.items()}
    for r in readers:
        selected = [c for c in r.connections if c.topic in data and c.decodable]
        for conn, ts, raws in r.batches(selected):
            data[conn.topic].add_many(conn, ts, raws)
    for d in data.values():
        d.finish()
    return data


# -- the reader ----------------------------------------------------------------------------

def read_ros_run(paths: list[Path], fmts: list[str], profile: Profile | None,
                 msg_dir: str | Path | None = None, strict: bool = False) -> Log:
    """All ``paths`` (bags, bag folders, MCAP files) as one run."""
    opts = ReadOptions(msg_types=load_msg_dir(msg_dir), strict=strict)
    if profile is not None:
        validate_mappings(profile.maps)
    readers: list[LogReader] = []
    try:
        for p, f in zip(paths, fmts):
            readers.extend(open_readers(p, f, opts))
        return _read(paths, fmts, readers, profile)
    finally:
        for r in readers:
            r.close()


def _read(paths: list[Path], fmts: list[str], readers: list[LogReader],
          profile: Profile | None) -> Log:
    fmt = fmts[0] if len(set(fmts)) == 1 else "+".join(dict.fromkeys(fmts))
    log = Log(channels={}, format=fmt, paths=[str(p) for p in paths])
    topics = list_topics(readers)
    profile, sels = select(topics, profile, log)
    data = accumulate(readers, sels)
    for r in readers:
        log.warnings.extend(_undecodable_warnings(r))
        log.warnings.extend(r.warnings)
    results, spans = topic_columns(data, log)
    _count_warnings(topics, data, spans, log)
    add_channels(log, sels, results, profile)
    if log.meta.get("effort_as_current"):
        effort_chs = sorted(ch for ch, rule in log.meta["channel_rules"].items()
                            if ch.startswith("motor_current") and "effort" in rule)
        if effort_chs:
            log.warnings.append(
                f"{', '.join(effort_chs)}: read from sensor_msgs/JointState effort as motor "
                "current in A; many drivers put joint torque (N*m) there: say which with "
                f"joint_effort = \"current\" or \"torque\" in a profile (now {log.meta['profile']})")
    _describe(log, readers, topics, spans)
    if not log.channels:
        have = ", ".join(f"{t.name} ({t.msgtype or t.encoding})" for t in
                         sorted(topics.values(), key=lambda t: t.name)) or "none"
        log.warnings.append(f"profile {profile.name} maps no channel in this log (topics: {have})")
    return log


def _undecodable_warnings(r: LogReader) -> list[str]:
    out = []
    for c in r.connections:
        if c.decodable:
            continue
        if c.reason == "service-event topic":
            out.append(f"{r.path.name}: service-event topic {c.topic} ({c.msgtype}) skipped")
        else:
            out.append(f"{r.path.name}: topic {c.topic}: {c.reason}; skipped")
    return out


def _count_warnings(topics: dict[str, _Topic], data: dict[str, TopicData],
                    spans: dict[str, tuple], log: Log) -> None:
    """Fewer messages read than the index counts is always said."""
    for name, d in data.items():
        got = spans.get(name, (0, 0, 0))[2] + d.decode_errors
        want = topics[name].count
        if got < want:
            log.warnings.append(f"{name}: {got} of the {want} indexed messages found in the data")


def _describe(log: Log, readers: list[LogReader], topics: dict[str, _Topic],
              spans: dict[str, tuple]) -> None:
    """Topics, rates and the run's first-to-last message time (all files, all topics)."""
    starts = [r.start_ns for r in readers if r.start_ns is not None]
    ends = [r.end_ns for r in readers if r.end_ns is not None]
    t0 = min(starts) if starts else None
    t1 = max(ends) if ends else None
    if t0 is not None and t1 is not None:
        a, b = ns_to_s(np.array([t0, t1], dtype=np.int64))
        log.meta["log_span_s"] = (float(a), float(b))
    run_s = (t1 - t0) * 1e-9 if t0 is not None and t1 is not None else 0.0
    for name in sorted(topics):
        t = topics[name]
        if name in spans:
            first, last, n = spans[name]
            rate = (n - 1) / ((last - first) * 1e-9) if n > 1 and last > first else float("nan")
        else:
            rate = (t.count - 1) / run_s if t.count > 1 and run_s > 0 else float("nan")
        log.topics.append(TopicInfo(topic=name, type=t.msgtype, count=t.count, rate_hz=rate,
                                    encoding=t.encoding, reason=t.reason))
    skipped = sorted(n for n, t in topics.items() if t.reason)
    if skipped:
        log.meta["skipped_topics"] = skipped


__all__ = ["Connection", "read_ros_run", "SKIP_TYPES"]
