"""A streaming reader for ROS 1 bags (format 2.0: plain, bz2, lz4 chunks).

rosbags' reader builds a Python index entry per message when it opens a bag (about 170 bytes
each, 50 MB for 300k messages), more than the arrays we extract. This reader keeps only the
connection and chunk records of the bag's index section and walks the chunks in file order,
yielding the raw messages of the selected connections: memory stays at one decompressed chunk.
Chunks whose index says they hold none of the selected connections are not even decompressed.

A bag without a usable index (truncated, recording interrupted) is scanned linearly instead;
damaged chunks are skipped and counted, not fatal.
"""

from __future__ import annotations

import bz2
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Iterator

MAGIC = b"#ROSBAG V2.0\n"
OP_MSG, OP_BAG_HEADER, OP_INDEX, OP_CHUNK, OP_CHUNK_INFO, OP_CONN = 2, 3, 4, 5, 6, 7
_U32 = struct.Struct("<I")
# A record header or payload longer than this is a corrupt length field, not data.
MAX_RECORD = 1 << 31


class BagError(ValueError):
    """The bytes are not a readable ROS 1 bag."""


# What damaged bag bytes raise: our record parser (BagError, struct/key errors), bz2 (OSError),
# lz4.frame (RuntimeError), a cut file (EOFError).
DAMAGE_ERRORS = (BagError, struct.error, KeyError, OSError, ValueError, EOFError, RuntimeError)


@dataclass
class Connection:
    cid: int
    topic: str
    msgtype: str
    definition: str
    md5sum: str
    count: int = 0


@dataclass
class _ChunkInfo:
    pos: int
    start: int
    end: int
    conns: dict[int, int] = field(default_factory=dict)


def _fields(buf: bytes | memoryview) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos, n = 0, len(buf)
    while pos + 4 <= n:
        ln = _U32.unpack_from(buf, pos)[0]
        pos += 4
        if ln > n - pos:
            raise BagError("record header field runs past its end")
        f = bytes(buf[pos:pos + ln])
        pos += ln
        k = f.find(b"=")
        if k < 0:
            raise BagError("record header field without '='")
        out[f[:k].decode("ascii", "replace")] = f[k + 1:]
    return out


def _read_record(fh: BinaryIO) -> tuple[dict[str, bytes], bytes] | None:
    head = fh.read(4)
    if not head:
        return None
    if len(head) < 4:
        raise BagError("file ends inside a record")
    hlen = _U32.unpack(head)[0]
    if hlen > MAX_RECORD:
        raise BagError("implausible record header length")
    hdr = fh.read(hlen)
    raw = fh.read(4)
    if len(hdr) < hlen or len(raw) < 4:
        raise BagError("file ends inside a record")
    dlen = _U32.unpack(raw)[0]
    if dlen > MAX_RECORD:
        raise BagError("implausible record data length")
    data = fh.read(dlen)
    if len(data) < dlen:
        raise BagError("file ends inside a record")
    return _fields(hdr), data


def _op(fields: dict[str, bytes]) -> int:
    op = fields.get("op")
    if op is None or len(op) != 1:
        raise BagError("record without op code")
    return op[0]


def _u32(fields: dict[str, bytes], name: str) -> int:
    v = fields.get(name)
    if v is None or len(v) < 4:
        raise BagError(f"record without {name}")
    return _U32.unpack_from(v)[0]


def _time(v: bytes) -> int:
    sec, nsec = struct.unpack_from("<II", v)
    return sec * 1_000_000_000 + nsec


def _connection(fields: dict[str, bytes], data: bytes) -> Connection:
    cid = _u32(fields, "conn")
    d = _fields(data)
    topic = (fields.get("topic") or d.get("topic") or b"").decode("utf-8", "replace")
    return Connection(cid=cid, topic=topic,
                      msgtype=d.get("type", b"").decode("utf-8", "replace"),
                      definition=d.get("message_definition", b"").decode("utf-8", "replace"),
                      md5sum=d.get("md5sum", b"").decode("ascii", "replace"))


def _decompress(fields: dict[str, bytes], data: bytes) -> bytes:
    comp = fields.get("compression", b"none").decode("ascii", "replace")
    if comp == "none":
        return data
    if comp == "bz2":
        return bz2.decompress(data)
    if comp == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    raise BagError(f"unknown chunk compression {comp!r}")


class Bag1:
    """Open a bag: connections (with message counts) from the index, or a linear scan."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fh = path.open("rb")
        self.connections: dict[int, Connection] = {}
        self.chunks: list[_ChunkInfo] = []
        self.indexed = False
        self.damaged = 0            # chunks that could not be read
        self.scan_error = ""
        try:
            self._open()
        except BaseException:
            self.fh.close()
            raise

    def close(self) -> None:
        self.fh.close()

    @property
    def start_ns(self) -> int:
        return min((c.start for c in self.chunks), default=0)

    @property
    def end_ns(self) -> int:
        return max((c.end for c in self.chunks), default=0)

    def _open(self) -> None:
        fh = self.fh
        if fh.read(len(MAGIC)) != MAGIC:
            raise BagError("not a ROS 1 bag (format 2.0)")
        rec = _read_record(fh)
        if rec is None or _op(rec[0]) != OP_BAG_HEADER:
            raise BagError("bag header record missing")
        f = rec[0]
        index_pos = struct.unpack_from("<Q", f.get("index_pos", b"\0" * 8))[0]
        self._data_start = fh.tell()
        size = self.path.stat().st_size
        if index_pos == size:
            # Index section at the very end and empty: a bag without messages, not truncated.
            self.indexed = True
            return
        if 0 < index_pos < size:
            try:
                self._read_index(index_pos)
                self.indexed = bool(self.chunks) or not self.connections
            except (BagError, struct.error, UnicodeDecodeError):
                self.connections, self.chunks = {}, []
        if not self.indexed:
            self._scan()

    def _read_index(self, pos: int) -> None:
        fh = self.fh
        fh.seek(pos)
        while True:
            rec = _read_record(fh)
            if rec is None:
                break
            f, data = rec
            op = _op(f)
            if op == OP_CONN:
                c = _connection(f, data)
                self.connections[c.cid] = c
            elif op == OP_CHUNK_INFO:
                ci = _ChunkInfo(pos=struct.unpack_from("<Q", f["chunk_pos"])[0],
                                start=_time(f["start_time"]), end=_time(f["end_time"]))
                n = _u32(f, "count")
                if len(data) < 8 * n:
                    raise BagError("short chunk info")
                for k in range(n):
                    cid, cnt = struct.unpack_from("<II", data, 8 * k)
                    ci.conns[cid] = cnt
                self.chunks.append(ci)
        for ci in self.chunks:
            for cid, cnt in ci.conns.items():
                if cid in self.connections:
                    self.connections[cid].count += cnt
        self.chunks.sort(key=lambda c: c.pos)

    def _scan(self) -> None:
        """No index: find connections and counts by reading every chunk once."""
        counts: dict[int, int] = {}
        t0, t1 = None, None
        try:
            for f, data in self._linear_records():
                op = _op(f)
                if op == OP_CONN:
                    c = _connection(f, data)
                    self.connections.setdefault(c.cid, c)
                elif op == OP_MSG:
                    cid = _u32(f, "conn")
                    counts[cid] = counts.get(cid, 0) + 1
                    t = _time(f["time"])
                    t0 = t if t0 is None else min(t0, t)
                    t1 = t if t1 is None else max(t1, t)
        except DAMAGE_ERRORS as exc:
            self.scan_error = str(exc) or type(exc).__name__
        for cid, n in counts.items():
            if cid in self.connections:
                self.connections[cid].count = n
        if t0 is not None:
            self.chunks = [_ChunkInfo(pos=-1, start=t0, end=t1)]
        else:
            self.chunks = []

    def _linear_records(self) -> Iterator[tuple[dict[str, bytes], bytes]]:
        fh = self.fh
        fh.seek(self._data_start)
        while True:
            rec = _read_record(fh)
            if rec is None:
                return
            f, data = rec
            op = _op(f)
            if op == OP_CHUNK:
                yield from _chunk_records(_decompress(f, data))
            elif op in (OP_CONN, OP_MSG):
                yield f, data
            elif op in (OP_CHUNK_INFO,):
                return  # the index section begins

    def batches(self, cids: set[int]) -> Iterator[tuple[int, list[int], list[bytes]]]:
        """(connection id, log times ns, raw messages) of the selected connections, one batch
        per connection and chunk, in file order."""
        if not self.indexed:
            pending: dict[int, tuple[list[int], list[bytes]]] = {}
            try:
                for f, data in self._linear_records():
                    if _op(f) == OP_MSG:
                        cid = _u32(f, "conn")
                        if cid in cids:
                            slot = pending.setdefault(cid, ([], []))
                            slot[0].append(_time(f["time"]))
                            slot[1].append(data)
            except DAMAGE_ERRORS as exc:
                self.scan_error = self.scan_error or str(exc) or type(exc).__name__
            for cid, (ts, raws) in pending.items():
                yield cid, ts, raws
            return
        fh = self.fh
        for ci in self.chunks:
            if not any(c in cids for c in ci.conns):
                continue
            try:
                fh.seek(ci.pos)
                rec = _read_record(fh)
                if rec is None or _op(rec[0]) != OP_CHUNK:
                    raise BagError("chunk record expected")
                payload = _decompress(*rec)
                got: dict[int, tuple[list[int], list[bytes]]] = {}
                for cid, t, raw in _chunk_messages(payload, cids):
                    slot = got.get(cid)
                    if slot is None:
                        slot = got[cid] = ([], [])
                    slot[0].append(t)
                    slot[1].append(raw)
            except (*DAMAGE_ERRORS, MemoryError):
                self.damaged += 1
                continue
            for cid, (ts, raws) in got.items():
                yield cid, ts, raws


def _chunk_records(buf: bytes) -> Iterator[tuple[dict[str, bytes], bytes]]:
    mv = memoryview(buf)
    pos, n = 0, len(buf)
    while pos < n:
        if pos + 4 > n:
            raise BagError("chunk ends inside a record")
        hlen = _U32.unpack_from(mv, pos)[0]
        hs = pos + 4
        if hlen > n - hs - 4:
            raise BagError("chunk record header runs past the chunk")
        dlen = _U32.unpack_from(mv, hs + hlen)[0]
        ds = hs + hlen + 4
        if dlen > n - ds:
            raise BagError("chunk record data runs past the chunk")
        yield _fields(mv[hs:hs + hlen]), bytes(mv[ds:ds + dlen])
        pos = ds + dlen


def _chunk_messages(buf: bytes, cids: set[int]) -> Iterator[tuple[int, int, bytes]]:
    """Message records of a chunk, header fields parsed without building dicts (hot loop)."""
    mv = memoryview(buf)
    unpack = _U32.unpack_from
    pos, n = 0, len(buf)
    while pos < n:
        if pos + 4 > n:
            raise BagError("chunk ends inside a record")
        hlen = unpack(mv, pos)[0]
        hs = pos + 4
        he = hs + hlen
        if he + 4 > n:
            raise BagError("chunk record header runs past the chunk")
        dlen = unpack(mv, he)[0]
        ds = he + 4
        if dlen > n - ds:
            raise BagError("chunk record data runs past the chunk")
        op = -1
        cid = -1
        t = 0
        p = hs
        while p + 4 <= he:
            ln = unpack(mv, p)[0]
            fs = p + 4
            fe = fs + ln
            if fe > he:
                raise BagError("record header field runs past its end")
            # field names used in message records: op=, conn=, time=
            if buf[fs:fs + 3] == b"op=" and ln == 4:
                op = buf[fs + 3]
            elif buf[fs:fs + 5] == b"conn=" and ln == 9:
                cid = unpack(mv, fs + 5)[0]
            elif buf[fs:fs + 5] == b"time=" and ln == 13:
                sec, nsec = struct.unpack_from("<II", mv, fs + 5)
                t = sec * 1_000_000_000 + nsec
            p = fe
        if op == OP_MSG and cid in cids:
            yield cid, t, buf[ds:ds + dlen]
        pos = ds + dlen
