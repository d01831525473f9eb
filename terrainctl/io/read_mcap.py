"""MCAP files (bare, or the storage files of a ROS 2 bag folder): ``McapReader``.

Two ways through a file:
* indexed: the summary lists every channel, the statistics count the messages and the chunk
  index locates the chunks: selected chunks are read directly (``io/mcap_chunks.py``);
* linear: anything else (summary without repeated channels, no chunk index, no statistics,
  truncated file, an empty file): mcap's ``StreamReader`` reads every record in order, once to
  list channels and count messages, once more to take the selected payloads. A truncated file
  keeps every complete message before the cut.

Chunk CRCs are checked on both ways; a damaged chunk is dropped with a warning naming its time
range, or the file refused with ``strict``. The data-section CRC (DataEnd record) is checked
when the file states one: a mismatch is a warning, or a refusal with ``strict``.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Iterator

from ..errors import InputError
from . import detect
from .mcap_chunks import (ChunkDamaged, ChunkSpan, chunk_messages, damage_errors,
                          data_section_crc_ok, decompress, inner_record, iter_chunks,
                          spans_from_summary)
from .readers import Batch, Connection, ReadOptions, batched
from .typestores import (StoreBuilder, decode_errors, definition_errors, first_line,
                         is_service_event, json_decode, ros2_name)

_FOOTER_AND_MAGIC = 1 + 8 + 20 + 8   # footer record (opcode, length, 3 fields) + magic


@dataclass
class _Scan:
    """What a linear pass found."""

    profile: str = ""
    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def add(self, cid: int, times: list[int]) -> None:
        if not times:
            return
        self.counts[cid] = self.counts.get(cid, 0) + len(times)
        lo, hi = min(times), max(times)
        self.start_ns = lo if self.start_ns is None else min(self.start_ns, lo)
        self.end_ns = hi if self.end_ns is None else max(self.end_ns, hi)


def _span_text(path: Path, start_ns: int, end_ns: int, reason: str) -> str:
    return (f"{path.name}: damaged chunk ({reason}) with messages from {start_ns * 1e-9:.3f} s "
            f"to {end_ns * 1e-9:.3f} s (log time) dropped")


class McapReader:
    """One MCAP file behind the ``LogReader`` protocol."""

    fmt = detect.MCAP

    def __init__(self, path: Path, opts: ReadOptions) -> None:
        self.path = path
        self.opts = opts
        self.warnings: list[str] = []
        self.connections: list[Connection] = []
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self._spans: list[ChunkSpan] | None = None   # None: linear reading
        try:
            self._fh: BinaryIO = path.open("rb")
        except OSError as exc:
            raise InputError(f"{path}: cannot read ({exc.strerror})") from None
        try:
            self._open()
        except BaseException:
            self._fh.close()
            raise

    def close(self) -> None:
        self._fh.close()

    @property
    def indexed(self) -> bool:
        """True when chunks are read through the summary's chunk index (the fast path)."""
        return self._spans is not None

    # -- opening ---------------------------------------------------------------------------
    def _open(self) -> None:
        self._check_data_section()
        summary = self._summary()
        if summary is not None:
            st = summary.statistics
            self._spans = spans_from_summary(summary)
            channels, schemas = dict(summary.channels), dict(summary.schemas)
            counts = dict(st.channel_message_counts)
            if st.message_count:
                self.start_ns, self.end_ns = st.message_start_time, st.message_end_time
        else:
            scan = self._scan()
            channels, schemas, counts = scan.channels, scan.schemas, scan.counts
            self.start_ns, self.end_ns = scan.start_ns, scan.end_ns
        stores: dict[Any, Any] = {}
        for cid, ch in sorted(channels.items()):
            conn = self._connection(ch, schemas.get(ch.schema_id), stores)
            conn.count = counts.get(cid, 0)
            conn.handle = cid
            self.connections.append(conn)

    def _check_data_section(self) -> None:
        """The data-section CRC covers what chunk CRCs do not (records between chunks, chunk
        headers, unchunked messages); a mismatch cannot say where, so it is one warning."""
        size = os.fstat(self._fh.fileno()).st_size
        if data_section_crc_ok(self._fh, size, len(detect.MCAP_MAGIC)) is not False:
            return
        text = (f"{self.path.name}: data section CRC mismatch (bytes changed somewhere in the "
                "file; damaged chunks are named separately)")
        if self.opts.strict:
            raise InputError(f"{self.path}: data section CRC mismatch (--strict)")
        self.warnings.append(text)

    def _summary(self) -> Any:
        """The summary when it indexes everything the fast path needs, else None."""
        from mcap.reader import SeekingReader
        size = os.fstat(self._fh.fileno()).st_size
        if size < 2 * len(detect.MCAP_MAGIC) + _FOOTER_AND_MAGIC:
            return None
        self._fh.seek(-len(detect.MCAP_MAGIC), io.SEEK_END)
        if self._fh.read(len(detect.MCAP_MAGIC)) != detect.MCAP_MAGIC:
            return None  # truncated: the file does not end in the magic
        try:
            self._fh.seek(0)  # the reader checks the leading magic where the handle is
            summary = SeekingReader(self._fh, record_size_limit=size).get_summary()
        except (*damage_errors(), OSError):
            return None  # damaged summary section: the data section is read linearly
        if summary is None or summary.statistics is None or not summary.chunk_indexes:
            return None
        known = set(summary.channels)
        if not known or set(summary.statistics.channel_message_counts) - known:
            return None  # channels not repeated in the summary (repeat_channels=False)
        if any(set(ci.message_index_offsets) - known for ci in summary.chunk_indexes):
            return None
        return summary

    def _records(self, wanted: set[int] | None) -> Iterator[tuple[str, Any]]:
        """(kind, record) of every record in file order, chunks opened and CRC-checked:
        kinds "schema", "channel", "message" (outside chunks), "chunk" (channel id -> (times,
        payloads) of the ``wanted`` channels, every channel without payloads for None),
        "damaged" ((reason, first, last message time) of a chunk that fails), "end" (the
        exception that stopped the read: truncation, garbage)."""
        from mcap.records import Channel, Chunk, Message, Schema
        from mcap.stream_reader import StreamReader
        size = os.fstat(self._fh.fileno()).st_size
        self._fh.seek(0)
        reader = StreamReader(self._fh, emit_chunks=True, validate_crcs=False,
                              record_size_limit=size)
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    inner: list[tuple[int, bytes]] = []
                    try:
                        got = chunk_messages(decompress(rec), wanted, inner)
                        records = [inner_record(op, body) for op, body in inner]
                    except (ChunkDamaged, *damage_errors()) as exc:
                        yield "damaged", (str(exc), rec.message_start_time, rec.message_end_time)
                        continue
                    for r in records:
                        yield ("schema" if isinstance(r, Schema) else "channel"), r
                    yield "chunk", got
                elif isinstance(rec, Message):
                    yield "message", rec
                elif isinstance(rec, Channel):
                    yield "channel", rec
                elif isinstance(rec, Schema):
                    yield "schema", rec
        except damage_errors() as exc:
            yield "end", exc

    def _scan(self) -> _Scan:
        scan = _Scan()
        for kind, rec in self._records(None):
            if kind == "message":
                scan.add(rec.channel_id, [rec.log_time])
            elif kind == "chunk":
                for cid, (ts, _) in rec.items():
                    scan.add(cid, ts)
            elif kind == "channel":
                scan.channels.setdefault(rec.id, rec)
            elif kind == "schema":
                scan.schemas.setdefault(rec.id, rec)
            elif kind == "damaged":
                self._damaged(*rec)
            elif kind == "end":
                n = sum(scan.counts.values())
                if self.opts.strict:
                    raise InputError(f"{self.path}: MCAP ends early or is damaged after {n} "
                                     f"messages ({first_line(rec)})")
                self.warnings.append(f"{self.path.name}: MCAP ends early or is damaged after "
                                     f"{n} messages ({first_line(rec)}); read linearly, every "
                                     "complete message kept")
        return scan

    def _damaged(self, reason: str, start_ns: int, end_ns: int) -> None:
        text = _span_text(self.path, start_ns, end_ns, reason)
        if self.opts.strict:
            raise InputError(text.replace(f"{self.path.name}: ", f"{self.path}: ", 1)
                             .replace(" dropped", " (--strict)"))
        self.warnings.append(text)

    def _connection(self, ch: Any, schema: Any, stores: dict) -> Connection:
        msgtype = schema.name if schema is not None else ""
        enc = ch.message_encoding
        conn = Connection(topic=ch.topic, msgtype=msgtype, count=0, encoding=enc)
        if is_service_event(ch.topic, msgtype):
            conn.reason = "service-event topic"
            return conn
        try:
            if enc in ("cdr", "ros1"):
                _ros_decoder(conn, schema, stores, self.opts.msg_types)
            elif enc == "json":
                conn.kind, conn.decode_fn = "json", json_decode
            elif enc == "protobuf":
                _protobuf_decoder(conn, schema)
            else:
                conn.reason = f"message encoding {enc!r} has no decoder"
        except definition_errors() as exc:
            conn.reason = f"definition of {msgtype or enc} does not parse ({first_line(exc)})"
        return conn

    # -- reading ---------------------------------------------------------------------------
    def _linear_batches(self, by_id: dict[int, Connection]) -> Iterator[Batch]:
        loose = []  # messages outside chunks (unchunked files)
        for kind, rec in self._records(set(by_id)):
            if kind == "chunk":
                for cid, (ts, raws) in rec.items():
                    yield by_id[cid], ts, raws
            elif kind == "message" and rec.channel_id in by_id:
                loose.append((by_id[rec.channel_id], rec.log_time, rec.data))
        yield from batched(iter(loose))

    def batches(self, selected: list[Connection]) -> Iterator[Batch]:
        by_id = {c.handle: c for c in selected}
        if not by_id:
            return
        if self._spans is None:
            yield from self._linear_batches(by_id)
            return
        for span, got in iter_chunks(self._fh, self._spans, set(by_id)):
            if isinstance(got, ChunkDamaged):
                self._damaged(str(got), span.start_ns, span.end_ns)
                continue
            for cid, (ts, raws) in got.items():
                yield by_id[cid], ts, raws


def _ros_decoder(conn: Connection, schema: Any, stores: dict, msg_types: dict) -> None:
    if schema is None:
        conn.reason = "no schema"
        return
    ros1 = conn.encoding == "ros1"
    if schema.id not in stores:
        text = schema.data.decode("utf-8", "replace")
        typename = ros2_name(schema.name)
        fmt = "idl" if schema.encoding == "ros2idl" else "msg"
        # One typestore per file and encoding (deserializers compile once per type); a schema
        # that conflicts with an earlier one of the same name gets its own.
        shared = stores.setdefault(("shared", conn.encoding), StoreBuilder(ros1, msg_types))
        try:
            stores[schema.id] = (_define(shared, typename, fmt, text), typename)
        except definition_errors():
            stores[schema.id] = (_define(StoreBuilder(ros1, msg_types), typename, fmt, text),
                                 typename)
    store, typename = stores[schema.id]
    if store is None:
        conn.reason = f"no definition of {schema.name} (give its .msg files with --msg-dir)"
        return
    conn.kind, conn.store, conn.typename = conn.encoding, store, typename


def _define(sb: StoreBuilder, typename: str, fmt: str, text: str) -> Any:
    """The store that knows ``typename``, or None. Empty schema text is a message without
    fields, unless the standard types or --msg-dir know the name."""
    if text.strip():
        sb.add_definition(typename, fmt, text)
    elif not sb.ensure(typename):
        sb.add_definition(typename, "msg", "")
    return sb.store if sb.ensure(typename) else None


def _protobuf_decoder(conn: Connection, schema: Any) -> None:
    from mcap.exceptions import McapError
    from mcap_protobuf.decoder import DecoderFactory
    try:
        dec = DecoderFactory().decoder_for("protobuf", schema)
    except (McapError, TypeError, *decode_errors()) as exc:
        conn.reason = f"protobuf schema does not load ({first_line(exc)})"
        return
    if dec is None:
        conn.reason = "protobuf without a schema"
        return
    conn.kind, conn.decode_fn = "protobuf", dec
