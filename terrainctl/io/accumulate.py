"""Accumulation: raw payloads of one topic -> time arrays and one value column per selection.

Messages that share one byte layout (CDR / ROS 1 with equal lengths and equal length prefixes)
are read as numpy columns at the offsets the first message's layout walk found
(``io/rawlayout.py``); every other message is deserialized one by one. Values are exact either
way (the same bytes, the same dtype).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .fieldpath import FieldMissing, Selection, parse_field_path, resolve, to_float
from .rawlayout import Layout, LayoutError, column, int_column, walk
from .readers import Connection
from .typestores import decode_errors, first_line

BATCH = 4096
HEADER_STAMP = parse_field_path("header.stamp")


@dataclass
class TopicData:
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
    conns: dict[int, Connection] = field(default_factory=dict)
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

    def add_many(self, conn: Connection, ts: list[int], raws: list[bytes]) -> None:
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

    def _layout(self, key: tuple[int, int], conn: Connection, raw: bytes):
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
                _, concrete = resolve(msg, HEADER_STAMP)
                sec = layout.locate(concrete + ("sec",))
                nsec = layout.locate(concrete + ("nanosec",))
                if sec is not None and nsec is not None:
                    stamp = (sec, nsec)
            except FieldMissing:
                stamp = None
            out = (layout, offsets, stamp)
        except (LayoutError, *decode_errors()):  # not a fixed layout: decode one by one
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

    def _emit_each(self, conn: Connection, t: np.ndarray, raws: list[bytes]) -> None:
        n = len(raws)
        hdr = np.full(n, -1, dtype=np.int64)
        cols: list[list[Any]] = [[None] * n for _ in self.sels]
        keep = np.ones(n, dtype=bool)
        for k, raw in enumerate(raws):
            try:
                msg = conn.decode(raw)
            except decode_errors() as exc:  # corrupt payloads are counted, not fatal
                keep[k] = False
                self.decode_errors += 1
                if not self.first_error:
                    self.first_error = first_line(exc)
                continue
            hdr[k] = header_ns(msg)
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


def header_ns(msg: Any) -> int:
    try:
        st = resolve(msg, HEADER_STAMP)[0]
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
