"""ROS 1 bags, ROS 2 bags (sqlite3 / mcap storage, bare .db3) and MCAP files -> Log.

Reading plan, chosen for speed (per-message Python deserialization dominates):
1. open every file and list its connections (topic, type, count) without reading messages;
2. resolve the profile's mappings against those topics (fieldpath.select_mappings);
3. read each file once, only the connections of selected topics, as raw bytes;
4. decode CDR / ROS 1 messages in bulk with numpy where a topic's messages share one byte
   layout (rawlayout), per message otherwise (and always for JSON and protobuf MCAP).

Bags go through rosbags' low-level readers with our own typestore per file, so a connection
whose definition does not parse (ROS 2 service events) is skipped instead of failing the bag.
MCAP files go through the ``mcap`` reader with decoding by schema encoding (ros2msg, ros2idl,
ros1msg via rosbags; jsonschema/json via json.loads; protobuf via mcap_protobuf).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from ..channels import CHANNELS
from ..errors import InputError
from ..log import Log, TopicInfo
from . import detect
from .fieldpath import (FieldMissing, Selection, normalize_type, parse_field_path,
                        resolve, select_mappings, to_float, validate_mappings)
from .profiles import Profile, builtin_profiles, load_profile
from .rawlayout import Layout, LayoutError, column, int_column, walk

# Topics of these types are never decoded (large, and no canonical channel lives there).
SKIP_TYPES = {normalize_type(t) for t in (
    "sensor_msgs/Image", "sensor_msgs/CompressedImage", "sensor_msgs/PointCloud2",
    "sensor_msgs/PointCloud", "sensor_msgs/LaserScan", "theora_image_transport/Packet",
    "foxglove/CompressedImage", "foxglove/RawImage", "foxglove/PointCloud")}
BATCH = 4096
# header.stamp is trusted when it is within this of the log time (median over the topic);
# further apart means simulated time or a clock that was never synchronised.
HEADER_OFFSET_LIMIT_S = 1.0
DEFAULT_ROS_PROFILE = "generic-ros"
_HEADER_STAMP = parse_field_path("header.stamp")


@dataclass
class _Conn:
    """One readable connection of one file."""

    topic: str
    msgtype: str
    count: int
    kind: str                               # "cdr", "ros1", "json", "protobuf"
    typename: str = ""                      # name inside ``store`` (cdr/ros1)
    store: Any = None                       # rosbags Typestore (cdr/ros1)
    decode_fn: Callable[[bytes], Any] | None = None  # json/protobuf
    handle: Any = None                      # reader-specific connection object / channel id

    def decode(self, raw: bytes) -> Any:
        if self.kind == "cdr":
            return self.store.deserialize_cdr(raw, self.typename)
        if self.kind == "ros1":
            return self.store.deserialize_ros1(raw, self.typename)
        assert self.decode_fn is not None
        return self.decode_fn(raw)

    @property
    def bulk(self) -> bool:
        return self.kind in ("cdr", "ros1")


@dataclass
class _Source:
    path: Path
    fmt: str
    conns: list[_Conn]
    duration_s: float
    iterate: Callable[[list[_Conn]], Iterator[Any]]
    close: Callable[[], None]
    warnings: list[str] = field(default_factory=list)


_Batch = tuple["_Conn", list, list]  # (connection, log times ns, raw payloads)


# -- typestores ----------------------------------------------------------------------------

def load_msg_dir(msg_dir: str | Path | None) -> dict:
    """Types from ``.msg`` files: DIR/pkg/msg/Name.msg (or DIR/pkg/Name.msg) -> pkg/msg/Name."""
    if msg_dir is None:
        return {}
    from rosbags.typesys import get_types_from_msg
    d = Path(msg_dir)
    if not d.is_dir():
        raise InputError(f"{d}: --msg-dir is not a folder")
    typs: dict = {}
    files = sorted(d.rglob("*.msg"))
    if not files:
        raise InputError(f"{d}: no .msg files found")
    for f in files:
        parent = f.parent
        pkg = parent.parent.name if parent.name == "msg" else parent.name
        if not pkg or parent == d and parent.name == "msg":
            pkg = d.name
        name = f"{pkg}/msg/{f.stem}"
        try:
            typs.update(get_types_from_msg(f.read_text(encoding="utf-8"), name))
        except Exception as exc:  # rosbags raises its own parser errors
            raise InputError(f"{f}: cannot parse message definition ({_first_line(exc)})") from None
    return typs


def _first_line(exc: BaseException) -> str:
    s = str(exc).strip()
    return s.splitlines()[0] if s else type(exc).__name__


def _types_from_definition(fmt: str, text: str, msgtype: str) -> dict:
    from rosbags.typesys import get_types_from_idl, get_types_from_msg
    if fmt == "idl":
        sep = "=" * 80 + "\n"
        typs: dict = {}
        if text.startswith(f"{sep}IDL: "):
            for part in text.split(sep)[1:]:
                _, idl = part.split("\n", 1)
                typs.update(get_types_from_idl(idl))
        else:
            typs.update(get_types_from_idl(text))
        return typs
    return get_types_from_msg(text, msgtype)


def _ros2_name(msgtype: str) -> str:
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msgtype


def _is_service_event(topic: str, msgtype: str) -> bool:
    return topic.endswith("/_service_event") or "/srv/" in msgtype


class _StoreBuilder:
    """A typestore per file: embedded definitions first; built-ins and --msg-dir for the rest."""

    def __init__(self, ros1: bool, msg_types: dict) -> None:
        from rosbags.typesys import Stores, get_typestore
        self.store = get_typestore(Stores.EMPTY)
        self.ros1 = ros1
        self.msg_types = msg_types
        self._fallback = None
        self._stores = Stores
        self._get = get_typestore

    def add_definition(self, msgtype: str, fmt: str, text: str) -> None:
        # register() itself refuses a type already present with a different definition.
        self.store.register(_types_from_definition(fmt, text, msgtype))

    def _register(self, typs: dict) -> None:
        new = {k: v for k, v in typs.items() if k not in self.store.fielddefs}
        if new:
            self.store.register(new)

    def ensure(self, msgtype: str) -> bool:
        """Make ``msgtype`` known without an embedded definition; False if nobody defines it."""
        if msgtype in self.store.fielddefs:
            return True
        if msgtype in self.msg_types:
            self._register(self.msg_types)
            return msgtype in self.store.fielddefs
        if self._fallback is None:
            self._fallback = self._get(self._stores.ROS1_NOETIC if self.ros1 else self._stores.ROS2_HUMBLE)
        if msgtype in self._fallback.fielddefs:
            self._register(dict(self._fallback.fielddefs))
            return True
        return False


# -- sources -------------------------------------------------------------------------------

def _open_bag1(path: Path, msg_types: dict) -> _Source:
    from .rosbag1 import Bag1
    try:
        bag = Bag1(path)
    except Exception as exc:  # BagError, struct/OS errors on damaged headers
        raise InputError(f"{path}: unreadable ros1-bag ({_first_line(exc)})") from None
    warnings: list[str] = []
    if not bag.indexed:
        note = f" ({bag.scan_error})" if bag.scan_error else ""
        warnings.append(f"{path.name}: bag without a usable index (truncated or unfinished "
                        f"recording); scanned linearly{note}")
    sb = _StoreBuilder(True, msg_types)
    conns: list[_Conn] = []
    for c in sorted(bag.connections.values(), key=lambda c: c.cid):
        typename = _ros2_name(c.msgtype)
        try:
            if c.definition.strip():
                sb.add_definition(typename, "msg", c.definition)
            if not sb.ensure(typename):
                warnings.append(f"{path.name}: topic {c.topic}: no definition of {c.msgtype} "
                                "(give its .msg files with --msg-dir); skipped")
                continue
        except Exception as exc:  # definition text that rosbags cannot parse
            warnings.append(f"{path.name}: topic {c.topic}: definition of {c.msgtype} does not "
                            f"parse ({_first_line(exc)}); skipped")
            continue
        conns.append(_Conn(topic=c.topic, msgtype=c.msgtype, count=c.count, kind="ros1",
                           typename=typename, store=sb.store, handle=c.cid))
    duration = max(0.0, (bag.end_ns - bag.start_ns) * 1e-9)
    src: _Source

    def iterate(selected: list[_Conn]) -> Iterator[_Batch]:
        by_id = {c.handle: c for c in selected}
        if not by_id:
            return
        for cid, ts, raws in bag.batches(set(by_id)):
            yield by_id[cid], ts, raws
        if bag.damaged:
            src.warnings.append(f"{path.name}: {bag.damaged} damaged chunk(s) skipped; partial read")
        if not bag.indexed and bag.scan_error:
            src.warnings.append(f"{path.name}: data ends early or is damaged; partial read")

    src = _Source(path, detect.ROS1_BAG, conns, duration, iterate, bag.close, warnings)
    return src


def _mcap_bag_files(folder: Path) -> list[Path]:
    """The storage files of a ROS 2 bag folder with uncompressed mcap storage, else []."""
    try:
        from ruamel.yaml import YAML
        meta = YAML(typ="safe").load((folder / "metadata.yaml").read_text(encoding="utf-8"))
        info = meta["rosbag2_bagfile_information"]
        if info.get("storage_identifier") != "mcap" or info.get("compression_mode"):
            return []
        files = [folder / str(x) for x in info.get("relative_file_paths") or []]
    except Exception:  # noqa: BLE001 - anything unusual: let rosbags judge the folder
        return []
    if not files or not all(f.suffix == ".mcap" and f.is_file() for f in files):
        return []
    def magic(f: Path) -> bytes:
        with f.open("rb") as fh:
            return fh.read(8)

    with contextlib.suppress(OSError):
        if all(magic(f) == detect.MCAP_MAGIC for f in files):
            return files
    return []


def _open_rosbags(path: Path, fmt: str, msg_types: dict) -> _Source:
    from rosbags.interfaces import MessageDefinitionFormat
    ros1 = fmt == detect.ROS1_BAG
    tmp_link: Path | None = None
    target = path
    if fmt == detect.ROS2_DB3 and path.suffix != ".db3":
        # rosbags picks the storage plugin by suffix; content detection said sqlite3.
        tdir = Path(tempfile.mkdtemp(prefix="terrainctl-db3-"))
        tmp_link = tdir / (path.name + ".db3")
        os.symlink(path.resolve(), tmp_link)
        target = tmp_link
    try:
        if ros1:
            from rosbags.rosbag1 import Reader
        else:
            from rosbags.rosbag2 import Reader
        reader = Reader(target)
        reader.open()
    except Exception as exc:  # rosbags ReaderError, sqlite3/yaml/struct errors on damage
        _cleanup_link(tmp_link)
        raise InputError(f"{path}: unreadable {fmt} ({_first_line(exc)})") from None

    warnings: list[str] = []
    sb = _StoreBuilder(ros1, msg_types)
    conns: list[_Conn] = []
    for c in reader.connections:
        msgtype = c.msgtype
        if _is_service_event(c.topic, msgtype):
            warnings.append(f"{path.name}: service-event topic {c.topic} ({msgtype}) skipped")
            continue
        fmtname = {MessageDefinitionFormat.MSG: "msg", MessageDefinitionFormat.IDL: "idl"}.get(
            c.msgdef.format, "")
        try:
            if fmtname and c.msgdef.data:
                sb.add_definition(msgtype, fmtname, c.msgdef.data)
            if not sb.ensure(msgtype):
                warnings.append(f"{path.name}: topic {c.topic}: no definition of {msgtype} "
                                "(give its .msg files with --msg-dir); skipped")
                continue
        except Exception as exc:  # definition text that rosbags cannot parse
            warnings.append(f"{path.name}: topic {c.topic}: definition of {msgtype} does not "
                            f"parse ({_first_line(exc)}); skipped")
            continue
        try:
            count = int(c.msgcount)
        except (TypeError, ValueError):
            raise InputError(f"{path.name}: damaged bag metadata (message count "
                             f"{str(c.msgcount)[:40]!r} of {c.topic})") from None
        conns.append(_Conn(topic=c.topic, msgtype=msgtype, count=count,
                           kind="ros1" if ros1 else "cdr", typename=msgtype, store=sb.store,
                           handle=c))
    try:
        duration = max(0.0, (reader.end_time - reader.start_time) * 1e-9) if conns else 0.0
    except Exception:  # empty bags have no start/end
        duration = 0.0

    def iterate(selected: list[_Conn]) -> Iterator[_Batch]:
        by_handle = {id(c.handle): c for c in selected}
        if not selected:
            return
        yield from _batched((by_handle[id(conn)], ts, raw) for conn, ts, raw
                            in reader.messages(connections=[c.handle for c in selected]))

    def close() -> None:
        with contextlib.suppress(Exception):
            reader.close()
        _cleanup_link(tmp_link)

    return _Source(path, fmt, conns, duration, iterate, close, warnings)


def _cleanup_link(link: Path | None) -> None:
    if link is not None:
        with contextlib.suppress(OSError):
            link.unlink()
            link.parent.rmdir()


def _json_decode(raw: bytes) -> Any:
    return json.loads(raw)


def _open_mcap(path: Path, msg_types: dict) -> _Source:
    from mcap.reader import make_reader
    try:
        fh = path.open("rb")
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    warnings: list[str] = []
    try:
        reader = make_reader(fh)
        header_profile = reader.get_header().profile
    except Exception as exc:
        fh.close()
        raise InputError(f"{path}: unreadable MCAP ({_first_line(exc)})") from None
    summary = None
    try:
        summary = reader.get_summary()
    except Exception:  # a damaged summary section: read the data section linearly instead
        summary = None
    counts: dict[int, int] = {}
    channels: dict[int, Any] = {}
    schemas: dict[int, Any] = {}
    duration = 0.0
    if summary is not None and summary.statistics is not None and summary.channels:
        channels, schemas = dict(summary.channels), dict(summary.schemas)
        counts = dict(summary.statistics.channel_message_counts)
        st = summary.statistics
        duration = max(0.0, (st.message_end_time - st.message_start_time) * 1e-9)
    else:
        # No index (truncated or written without summary): one counting pass first.
        warnings.append(f"{path.name}: MCAP without summary (truncated or unindexed); "
                        "read linearly")
        t0 = t1 = None
        try:
            for schema, channel, msg in reader.iter_messages(log_time_order=False):
                channels.setdefault(channel.id, channel)
                if schema is not None:
                    schemas.setdefault(schema.id, schema)
                counts[channel.id] = counts.get(channel.id, 0) + 1
                t0 = msg.log_time if t0 is None else min(t0, msg.log_time)
                t1 = msg.log_time if t1 is None else max(t1, msg.log_time)
        except Exception as exc:
            warnings.append(f"{path.name}: data ends early or is damaged after "
                            f"{sum(counts.values())} messages ({_first_line(exc)}); partial read")
        if t0 is not None:
            duration = (t1 - t0) * 1e-9
        if not channels:
            fh.close()
            raise InputError(f"{path}: MCAP holds no readable messages")

    stores: dict[int, Any] = {}
    conns: list[_Conn] = []
    for cid, ch in sorted(channels.items()):
        schema = schemas.get(ch.schema_id)
        msgtype = schema.name if schema is not None else ""
        enc = ch.message_encoding
        if _is_service_event(ch.topic, msgtype):
            warnings.append(f"{path.name}: service-event topic {ch.topic} ({msgtype}) skipped")
            continue
        try:
            conn = _mcap_conn(ch, schema, enc, stores, msg_types, header_profile)
        except Exception as exc:
            warnings.append(f"{path.name}: topic {ch.topic}: cannot decode {msgtype or enc} "
                            f"({_first_line(exc)}); skipped")
            continue
        if conn is None:
            warnings.append(f"{path.name}: topic {ch.topic}: unsupported encoding {enc!r}; skipped")
            continue
        conn.count = counts.get(cid, 0)
        conn.handle = cid
        conns.append(conn)

    damaged = [0]

    def iterate(selected: list[_Conn]) -> Iterator[_Batch]:
        by_id = {c.handle: c for c in selected}
        if not by_id:
            return
        if summary is not None and summary.chunk_indexes:
            yield from _mcap_chunks(fh, summary, by_id, damaged)
            if damaged[0]:
                warnings.append(f"{path.name}: {damaged[0]} damaged chunk(s) skipped; partial read")
            return
        topics = sorted({c.topic for c in selected})
        yield from _batched((by_id[ch.id], m.log_time, m.data) for _s, ch, m
                            in reader.iter_messages(topics=topics, log_time_order=False)
                            if ch.id in by_id)

    def close() -> None:
        fh.close()

    return _Source(path, detect.MCAP, conns, duration, iterate, close, warnings)


def _mcap_chunks(fh: Any, summary: Any, by_id: dict, damaged: list[int]) -> Iterator[_Batch]:
    """Messages of the selected channels, one chunk at a time in file order (the mcap reader's
    own iterator queues every message of the file first, 10x the output in memory, and parses
    records through a Python stream object, the slowest part of reading)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    wanted = set(by_id)
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if ci.message_index_offsets and not wanted & set(ci.message_index_offsets):
            continue
        try:
            fh.seek(ci.chunk_start_offset + 1 + 8)
            chunk = Chunk.read(ReadDataStream(fh))
            got = _mcap_chunk_messages(_mcap_decompress(chunk), wanted)
        except Exception:  # noqa: BLE001 - damaged chunk: skip it, keep the rest
            damaged[0] += 1
            continue
        for cid, (ts, raws) in got.items():
            yield by_id[cid], ts, raws


def _mcap_decompress(chunk: Any) -> bytes:
    if chunk.compression == "zstd":
        import zstandard
        out = zstandard.ZstdDecompressor().decompress(chunk.data,
                                                      max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame
        out = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        out = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if len(out) != chunk.uncompressed_size:
        raise ValueError("chunk size does not match its header")
    return bytes(out)


_MCAP_MESSAGE = 0x05
_MCAP_MSG_HEAD = __import__("struct").Struct("<HIQQ")
_U64 = __import__("struct").Struct("<Q")


def _mcap_chunk_messages(buf: bytes, wanted: set[int]) -> dict[int, tuple[list[int], list[bytes]]]:
    """Message records of one decompressed chunk: channel id -> (log times, payloads)."""
    out: dict[int, tuple[list[int], list[bytes]]] = {}
    unpack_len, unpack_head = _U64.unpack_from, _MCAP_MSG_HEAD.unpack_from
    pos, n = 0, len(buf)
    while pos < n:
        if pos + 9 > n:
            raise ValueError("chunk ends inside a record")
        op = buf[pos]
        end = pos + 9 + unpack_len(buf, pos + 1)[0]
        if end > n:
            raise ValueError("record runs past the chunk")
        if op == _MCAP_MESSAGE:
            if end - pos - 9 < 22:
                raise ValueError("short message record")
            cid, _seq, log_time, _pub = unpack_head(buf, pos + 9)
            if cid in wanted:
                slot = out.get(cid)
                if slot is None:
                    slot = out[cid] = ([], [])
                slot[0].append(log_time)
                slot[1].append(buf[pos + 31:end])
        pos = end
    return out


def _batched(items: Iterator[tuple[_Conn, int, bytes]], size: int = 4096) -> Iterator[_Batch]:
    """Group a per-message stream into per-connection batches."""
    buf: dict[int, tuple[_Conn, list[int], list[bytes]]] = {}
    count = 0
    for c, t, raw in items:
        slot = buf.get(id(c))
        if slot is None:
            slot = buf[id(c)] = (c, [], [])
        slot[1].append(t)
        slot[2].append(raw)
        count += 1
        if count >= size:
            yield from buf.values()
            buf, count = {}, 0
    yield from buf.values()


def _mcap_conn(ch: Any, schema: Any, enc: str, stores: dict, msg_types: dict,
               header_profile: str) -> _Conn | None:
    msgtype = schema.name if schema is not None else ""
    if enc in ("cdr", "ros1"):
        if schema is None:
            raise ValueError("no schema")
        ros1 = enc == "ros1"
        key = schema.id
        if key not in stores:
            text = schema.data.decode("utf-8")
            typename = _ros2_name(msgtype)
            fmt = "idl" if schema.encoding == "ros2idl" else "msg"
            # One typestore per file and encoding (deserializers compile once per type); a
            # schema that conflicts with an earlier one of the same name gets its own.
            shared = stores.setdefault(("shared", enc), _StoreBuilder(ros1, msg_types))
            for sb in (shared, _StoreBuilder(ros1, msg_types)):
                try:
                    if text.strip():
                        sb.add_definition(typename, fmt, text)
                    if not sb.ensure(typename):
                        raise ValueError(f"no definition of {msgtype} (use --msg-dir)")
                    break
                except ValueError:
                    raise
                except Exception:  # noqa: BLE001 - conflicting definitions: retry alone
                    if sb is not shared:
                        raise
            stores[key] = (sb.store, typename)
        store, typename = stores[key]
        return _Conn(topic=ch.topic, msgtype=msgtype, count=0, kind=enc, typename=typename,
                     store=store)
    if enc == "json":
        return _Conn(topic=ch.topic, msgtype=msgtype, count=0, kind="json", decode_fn=_json_decode)
    if enc == "protobuf":
        from mcap_protobuf.decoder import DecoderFactory
        dec = DecoderFactory().decoder_for("protobuf", schema)
        if dec is None:
            return None
        return _Conn(topic=ch.topic, msgtype=msgtype, count=0, kind="protobuf", decode_fn=dec)
    return None


# -- accumulation and decoding -------------------------------------------------------------

@dataclass
class _TopicData:
    """What was read for one topic: times and one value column per selection."""

    topic: str
    msgtype: str
    sels: list[Selection]
    labels: list[bool]
    t_log: list[np.ndarray] = field(default_factory=list)
    t_hdr: list[np.ndarray] = field(default_factory=list)   # -1 where no header
    vals: list[list[np.ndarray]] = field(default_factory=list)
    pending: dict[tuple[int, int], tuple[list[int], list[bytes]]] = field(default_factory=dict)
    layouts: dict[tuple[int, int], tuple[Layout, list, Any] | None] = field(default_factory=dict)
    conns: dict[int, _Conn] = field(default_factory=dict)
    has_header: bool = False
    missing: list[int] = field(default_factory=list)  # per selection: messages without the field
    decode_errors: int = 0
    first_error: str = ""

    def __post_init__(self) -> None:
        self.vals = [[] for _ in self.sels]
        self.missing = [0 for _ in self.sels]

    @property
    def bulk_ok(self) -> bool:
        return not any(self.labels)

    def add_many(self, conn: _Conn, ts: list[int], raws: list[bytes]) -> None:
        cid = id(conn)
        self.conns[cid] = conn
        lens = list(map(len, raws))
        if lens and min(lens) == max(lens):
            groups = {lens[0]: (ts, raws)}
        else:
            groups = {}
            for t, raw, ln in zip(ts, raws, lens):
                g = groups.get(ln)
                if g is None:
                    g = groups[ln] = ([], [])
                g[0].append(t)
                g[1].append(raw)
        for ln, (gt, gr) in groups.items():
            key = (cid, ln)
            slot = self.pending.get(key)
            if slot is None:
                slot = self.pending[key] = ([], [])
            slot[0].extend(gt)
            slot[1].extend(gr)
            if len(slot[1]) >= BATCH:
                self._flush(key)

    def finish(self) -> None:
        for key in list(self.pending):
            self._flush(key)

    def _flush(self, key: tuple[int, int]) -> None:
        ts, raws = self.pending.pop(key)
        if not raws:
            return
        conn = self.conns[key[0]]
        t = np.asarray(ts, dtype=np.int64)
        if conn.bulk and self.bulk_ok:
            lay = self._layout(key, conn, raws[0])
            if lay is not None:
                layout, offsets, stamp = lay
                block = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(len(raws), key[1])
                ok = layout.uniform_rows(block)
                good = block[ok] if not ok.all() else block
                self._emit_bulk(t[ok], good, offsets, stamp)
                if not ok.all():
                    bad = np.nonzero(~ok)[0]
                    self._emit_each(conn, t[bad], [raws[i] for i in bad])
                return
        self._emit_each(conn, t, raws)

    def _layout(self, key: tuple[int, int], conn: _Conn, raw: bytes):
        if key in self.layouts:
            return self.layouts[key]
        out = None
        try:
            msg = conn.decode(raw)
            layout = walk(raw, conn.typename, conn.store.fielddefs, cdr=conn.kind == "cdr")
            offsets = []
            for s in self.sels:
                try:
                    _, concrete = resolve(msg, s.path)
                    offsets.append(layout.locate(concrete))
                except FieldMissing:
                    offsets.append(None)
            stamp = None
            try:
                _, concrete = resolve(msg, _HEADER_STAMP)
                sec = layout.locate(concrete + ("sec",))
                nsec = layout.locate(concrete + ("nanosec",))
                if sec is not None and nsec is not None:
                    stamp = (sec, nsec)
            except FieldMissing:
                stamp = None
            out = (layout, offsets, stamp)
        except (LayoutError, Exception):  # noqa: BLE001 - any surprise: decode one by one
            out = None
        self.layouts[key] = out
        return out

    def _emit_bulk(self, t: np.ndarray, block: np.ndarray, offsets: list, stamp: Any) -> None:
        if not t.size:
            return
        self.t_log.append(t)
        if stamp is not None:
            (so, sb), (no, nb) = stamp
            self.has_header = True
            self.t_hdr.append(int_column(block, so, sb) * 1_000_000_000 + int_column(block, no, nb))
        else:
            self.t_hdr.append(np.full(t.shape, -1, dtype=np.int64))
        for i, off in enumerate(offsets):
            if off is None:
                self.missing[i] += t.size
                self.vals[i].append(int(t.size))  # absent: materialised only if needed
            else:
                self.vals[i].append(column(block, *off))

    def _emit_each(self, conn: _Conn, t: np.ndarray, raws: list[bytes]) -> None:
        n = len(raws)
        hdr = np.full(n, -1, dtype=np.int64)
        cols: list[list[Any]] = [[None] * n for _ in self.sels]
        keep = np.ones(n, dtype=bool)
        for k, raw in enumerate(raws):
            try:
                msg = conn.decode(raw)
            except Exception as exc:  # noqa: BLE001 - corrupt payloads are counted, not fatal
                keep[k] = False
                self.decode_errors += 1
                if not self.first_error:
                    self.first_error = _first_line(exc)
                continue
            hdr[k] = _header_ns(msg)
            for i, s in enumerate(self.sels):
                try:
                    v = resolve(msg, s.path)[0]
                    cols[i][k] = _label(v) if self.labels[i] else to_float(v)
                except FieldMissing:
                    self.missing[i] += 1
                    cols[i][k] = None if self.labels[i] else float("nan")
        if not keep.any():
            return
        if (hdr >= 0).any():
            self.has_header = True
        self.t_log.append(t[keep])
        self.t_hdr.append(hdr[keep])
        for i in range(len(self.sels)):
            col = [c for c, k in zip(cols[i], keep) if k]
            if self.labels[i]:
                self.vals[i].append(np.array(col, dtype=object))
            else:
                self.vals[i].append(np.asarray(col, dtype=np.float64))


def _label(v: Any) -> str | None:
    if v is None:
        return None
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    return str(v)


def _header_ns(msg: Any) -> int:
    try:
        st = resolve(msg, _HEADER_STAMP)[0]
    except FieldMissing:
        return -1
    sec = _first_attr(st, ("sec", "secs", "seconds"))
    nsec = _first_attr(st, ("nanosec", "nsec", "nsecs", "nanos"))
    if sec is None:
        return -1
    try:
        ns = int(sec) * 1_000_000_000 + int(nsec or 0)
    except (TypeError, ValueError, OverflowError):
        return -1
    # A stamp beyond int64 nanoseconds (year 2262) is damage, read as "no header stamp".
    return ns if 0 <= ns < 2**63 else -1


def _first_attr(obj: Any, names: tuple[str, ...]) -> Any:
    for n in names:
        if isinstance(obj, dict):
            if n in obj:
                return obj[n]
        elif hasattr(obj, n):
            return getattr(obj, n)
    return None


# -- profile choice ------------------------------------------------------------------------

def _auto_profile(topics: dict[str, tuple[str, int]]) -> Profile:
    best, best_hits = None, -1
    for prof in builtin_profiles():
        if prof.kind != "ros":
            continue
        sels, _ = select_mappings(prof.maps, topics)
        hits = len({x.mapping.channel for x in sels}) + (0.5 if prof.name == DEFAULT_ROS_PROFILE else 0)
        if hits > best_hits:
            best, best_hits = prof, hits
    return best if best is not None else load_profile(DEFAULT_ROS_PROFILE)


# -- the reader ----------------------------------------------------------------------------

def read_ros_run(paths: list[Path], fmts: list[str], profile: Profile | None,
                 msg_dir: str | Path | None = None) -> Log:
    """All ``paths`` (bags, bag folders, MCAP files) as one run."""
    msg_types = load_msg_dir(msg_dir)
    if profile is not None:
        validate_mappings(profile.maps)
    sources: list[_Source] = []
    try:
        for p, f in zip(paths, fmts):
            if f == detect.MCAP:
                sources.append(_open_mcap(p, msg_types))
            elif f == detect.ROS1_BAG:
                sources.append(_open_bag1(p, msg_types))
            elif f == detect.ROS2_BAG and (files := _mcap_bag_files(p)):
                # mcap storage: the files are plain MCAP; our chunk reader is the fastest.
                sources.extend(_open_mcap(x, msg_types) for x in files)
            elif f in (detect.ROS2_BAG, detect.ROS2_DB3):
                sources.append(_open_rosbags(p, f, msg_types))
            else:
                raise InputError(f"{p}: format {f} is not a bag or MCAP")
        return _read_sources(paths, fmts, sources, profile)
    finally:
        for s in sources:
            s.close()


def _read_sources(paths: list[Path], fmts: list[str], sources: list[_Source],
                  profile: Profile | None) -> Log:
    fmt = fmts[0] if len(set(fmts)) == 1 else "+".join(dict.fromkeys(fmts))
    log = Log(channels={}, format=fmt, paths=[str(p) for p in paths])
    topics: dict[str, tuple[str, int]] = {}
    for s in sources:
        for c in s.conns:
            ty, n = topics.get(c.topic, (c.msgtype, 0))
            topics[c.topic] = (ty, n + c.count)
    if profile is None:
        profile = _auto_profile(topics)
    log.meta["profile"] = profile.name
    readable = {t: v for t, v in topics.items() if normalize_type(v[0]) not in SKIP_TYPES}
    sels, warns = select_mappings(profile.maps, readable)
    log.warnings.extend(warns)
    by_topic: dict[str, list[Selection]] = {}
    for s in sels:
        by_topic.setdefault(s.topic, []).append(s)
    data = {t: _TopicData(t, topics[t][0], ss, [_is_label(x.mapping.channel) for x in ss])
            for t, ss in by_topic.items()}

    for src in sources:
        selected = [c for c in src.conns if c.topic in data]
        n_read = 0
        try:
            for conn, ts, raws in src.iterate(selected):
                data[conn.topic].add_many(conn, ts, raws)
                n_read += len(raws)
        except (MemoryError, Exception) as exc:  # noqa: BLE001 - damaged file: keep what was read
            if n_read == 0 and not any(d.t_log or d.pending for d in data.values()):
                if selected:
                    raise InputError(f"{src.path}: unreadable ({_first_line(exc)})") from None
            log.warnings.append(f"{src.path.name}: data ends early or is damaged after {n_read} "
                                f"messages ({_first_line(exc)}); partial read")
    for d in data.values():
        d.finish()
    for src in sources:
        log.warnings.extend(src.warnings)

    dur = max((s.duration_s for s in sources), default=0.0)
    used_hdr, used_log = [], []
    measured_rate: dict[str, float] = {}
    results: dict[tuple[str, str, str], tuple] = {}
    for topic, d in data.items():
        if d.decode_errors:
            log.warnings.append(f"{topic}: {d.decode_errors} message(s) could not be decoded "
                                f"({d.first_error}); skipped")
        if not d.t_log:
            continue
        t_ns, order, which = _choose_time(d, log.warnings)
        (used_hdr if which == "header.stamp" else used_log).append(topic)
        t_sorted = t_ns[order]
        if t_sorted.size > 1:
            dt = np.diff(t_sorted)
            dt = dt[dt > 0]
            if dt.size:
                measured_rate[topic] = 1e9 / float(np.median(dt))
        t_s = _ns_to_s(t_sorted)
        t_s.flags.writeable = False  # shared by the topic's channels
        for i, s in enumerate(d.sels):
            chunks, d.vals[i] = d.vals[i], []
            if all(isinstance(c, int) for c in chunks):
                continue
            v = np.concatenate([np.full(c, np.nan) if isinstance(c, int) else c
                                for c in chunks])[order]
            del chunks
            ok = (np.array([x is not None for x in v], dtype=bool) if d.labels[i]
                  else np.isfinite(v))
            results[(s.mapping.channel, s.topic, str(s.path))] = (t_sorted, t_s, v, ok,
                                                                  d.missing[i], d.labels[i])
        d.t_log, d.t_hdr = [], []

    # Per channel, the first candidate (profile order) that yields data wins.
    for s in sels:
        ch = s.mapping.channel
        if ch in log.channels:
            continue
        key = (ch, s.topic, str(s.path))
        res = results.get(key)
        if res is None or not res[3].any():
            continue
        del results[key]
        t_ns, t_s, v, ok, missing, is_label = res
        nnan = int((~ok).sum()) - min(missing, int((~ok).sum()))
        if nnan and not is_label:
            log.warnings.append(f"channel {ch}: {nnan} NaN value(s) in {s.topic}.{s.path} dropped")
        # A channel needs strictly increasing stamps: keep the first of repeated ones.
        t_ok = t_ns[ok] if not ok.all() else t_ns
        first = np.ones(t_ok.size, dtype=bool)
        first[1:] = np.diff(t_ok) > 0
        del t_ok
        if not first.all():
            log.warnings.append(f"channel {ch}: {int((~first).sum())} sample(s) with a repeated "
                                f"time stamp on {s.topic} dropped")
            idx = np.nonzero(ok)[0][~first]
            ok = ok.copy()
            ok[idx] = False
        unit = profile.unit_of(ch)
        src = f"{s.topic}.{s.path}"
        full = bool(ok.all())
        t_ch = t_s if full else t_s[ok]
        v_ch = v if full else v[ok]
        del v
        if is_label:
            log.add(ch, t_ch, v_ch, unit="", source=src)
        else:
            fct, off = s.mapping.factor_offset(unit)
            if fct != 1.0 or off != 0.0:
                v_ch = v_ch * fct + off
            log.add(ch, t_ch, v_ch, unit=unit, source=src)
    results.clear()
    unmet: dict[str, list[str]] = {}
    for s in sels:
        if s.mapping.channel not in log.channels:
            unmet.setdefault(s.mapping.channel, []).append(
                "" if s.mapping.type else f"{s.topic}.{s.path}")
    for ch, srcs in unmet.items():
        # Type mappings are opportunistic (joint-name aliases); named topics are expectations.
        if all(srcs):
            log.warnings.append(f"channel {ch}: {' / '.join(srcs)} not found in the messages")

    for topic in sorted(topics):
        ty, n = topics[topic]
        rate = measured_rate.get(topic, (n - 1) / dur if n > 1 and dur > 0 else float("nan"))
        log.topics.append(TopicInfo(topic=topic, type=ty, count=n, rate_hz=rate))
    skipped = sorted(t for t, (ty, n) in topics.items() if normalize_type(ty) in SKIP_TYPES)
    if skipped:
        log.meta["skipped_topics"] = skipped
    if used_hdr and used_log:
        log.time_base = "header.stamp+log_time"
        log.meta["time_base_topics"] = {"header.stamp": sorted(used_hdr), "log_time": sorted(used_log)}
    elif used_hdr:
        log.time_base = "header.stamp"
    else:
        log.time_base = "log_time"
    if not log.channels:
        have = ", ".join(f"{t} ({ty})" for t, (ty, _) in sorted(topics.items())) or "none"
        log.warnings.append(f"profile {profile.name} maps no channel in this log (topics: {have})")
    return log


def _is_label(channel: str) -> bool:
    spec = CHANNELS.get(channel)
    return spec is not None and spec.kind == "label"


def _ns_to_s(t_ns: np.ndarray) -> np.ndarray:
    sec = t_ns // 1_000_000_000
    return sec.astype(np.float64) + (t_ns - sec * 1_000_000_000).astype(np.float64) * 1e-9


def _choose_time(d: _TopicData, warnings: list[str]) -> tuple[np.ndarray, np.ndarray, str]:
    """(stamps ns, stable sort order, "header.stamp" | "log_time") for one topic."""
    t_log = np.concatenate(d.t_log)
    t_hdr = np.concatenate(d.t_hdr)
    which = "log_time"
    t = t_log
    if d.has_header and (t_hdr >= 0).all():
        # A zero stamp is "unset" unless the log itself starts at zero (simulated logs do).
        zero = (t_hdr == 0) & (np.abs(t_log) > 1_000_000_000)
        off_s = (t_hdr - t_log) * 1e-9
        if zero.any():
            warnings.append(f"{d.topic}: {int(zero.sum())} of {zero.size} header stamps are zero; "
                            "using log time")
        elif abs(float(np.median(off_s))) > HEADER_OFFSET_LIMIT_S:
            warnings.append(f"{d.topic}: header.stamp differs from log time by "
                            f"{float(np.median(off_s)):.3g} s (median; sim time?); using log time")
        else:
            t, which = t_hdr, "header.stamp"
            mx = float(np.max(np.abs(off_s)))
            if mx > HEADER_OFFSET_LIMIT_S:
                warnings.append(f"{d.topic}: header.stamp and log time differ by up to {mx:.3g} s")
    elif d.has_header:
        warnings.append(f"{d.topic}: some messages lack a readable header.stamp; using log time")
    order = np.argsort(t, kind="stable")
    return t, order, which
