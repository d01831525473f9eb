"""The fast MCAP path: message records of selected channels, chunk by chunk, CRC-checked.

mcap's own readers are the reference (``tests/io/test_mcap_chunks.py`` compares with
``mcap.stream_reader.breakup_chunk`` and ``StreamReader``); this module exists for speed: the
library's seeking ``iter_messages`` queues every message of the file before yielding (10x the
output in memory) and parses each record through a Python stream object. Here one chunk is
decompressed, its CRC checked against the chunk record (``uncompressed_crc``, 0 = not written)
and its message records sliced out of the buffer with ``struct``.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass
from typing import Any, BinaryIO, Iterator

_MCAP_SCHEMA, _MCAP_CHANNEL, _MCAP_MESSAGE = 0x03, 0x04, 0x05
_MSG_HEAD = struct.Struct("<HIQQ")   # channel id, sequence, log time, publish time
_U64 = struct.Struct("<Q")
_RECORD_PREFIX = 1 + 8               # opcode + record length


class ChunkDamaged(ValueError):
    """A chunk that cannot be read, does not decompress, or fails its CRC."""


@dataclass(frozen=True)
class ChunkSpan:
    """Where a chunk is and which times it covers (from the summary's chunk index)."""

    offset: int
    start_ns: int
    end_ns: int
    channel_ids: frozenset[int]             # empty when the chunk has no message index


def damage_errors() -> tuple[type[BaseException], ...]:
    """What mcap's record parser and the decompressors raise on damaged bytes: mcap's
    McapError (EndOfFile, ...), struct/unicode errors of a garbled header, zstandard's
    ZstdError and lz4's RuntimeError."""
    from mcap.exceptions import McapError
    out: list[type[BaseException]] = [McapError, ValueError, struct.error, RuntimeError, EOFError]
    try:
        import zstandard
        out.append(zstandard.ZstdError)
    except ImportError:  # zstd chunks then fail with UnsupportedCompressionError (McapError)
        pass
    return tuple(out)


def spans_from_summary(summary: Any) -> list[ChunkSpan]:
    return sorted((ChunkSpan(ci.chunk_start_offset, ci.message_start_time, ci.message_end_time,
                             frozenset(ci.message_index_offsets))
                   for ci in summary.chunk_indexes), key=lambda s: s.offset)


def decompress(chunk: Any) -> bytes:
    """The records of one mcap ``Chunk`` record, size- and CRC-checked."""
    try:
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
            raise ChunkDamaged(f"unsupported chunk compression {chunk.compression!r}")
    except ChunkDamaged:
        raise
    except damage_errors() as exc:
        raise ChunkDamaged(f"does not decompress ({exc})") from None
    if len(out) != chunk.uncompressed_size:
        raise ChunkDamaged("size does not match its header")
    if chunk.uncompressed_crc and zlib.crc32(out) != chunk.uncompressed_crc:
        raise ChunkDamaged("CRC mismatch")
    return bytes(out)


def read_chunk(fh: BinaryIO, offset: int) -> Any:
    """The ``Chunk`` record at ``offset`` (mcap's own record parser)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    try:
        fh.seek(offset)
        head = fh.read(_RECORD_PREFIX)
        if len(head) != _RECORD_PREFIX or head[0] != 0x06:
            raise ChunkDamaged("no chunk record at its indexed offset")
        return Chunk.read(ReadDataStream(fh))
    except ChunkDamaged:
        raise
    except damage_errors() as exc:
        raise ChunkDamaged(f"unreadable ({exc})") from None


def chunk_messages(buf: bytes, wanted: set[int] | None,
                   inner: list[tuple[int, bytes]] | None = None
                   ) -> dict[int, tuple[list[int], list[bytes]]]:
    """Message records of one decompressed chunk: channel id -> (log times, payloads), for the
    channels in ``wanted`` (None: every channel, times only, payloads left empty). Schema and
    channel records inside the chunk go to ``inner`` as (opcode, record body) when given."""
    out: dict[int, tuple[list[int], list[bytes]]] = {}
    every = wanted is None
    unpack_len, unpack_head = _U64.unpack_from, _MSG_HEAD.unpack_from
    # Locals, not globals, in the per-record loop (the hot loop of MCAP ingest).
    prefix, head, body, message = _RECORD_PREFIX, _MSG_HEAD.size, _RECORD_PREFIX + _MSG_HEAD.size, _MCAP_MESSAGE
    pos, n = 0, len(buf)
    while pos < n:
        if pos + prefix > n:
            raise ChunkDamaged("chunk ends inside a record")
        op = buf[pos]
        end = pos + prefix + unpack_len(buf, pos + 1)[0]
        if end > n:
            raise ChunkDamaged("record runs past the chunk")
        if op == message:
            if end - pos - prefix < head:
                raise ChunkDamaged("short message record")
            cid, _seq, log_time, _pub = unpack_head(buf, pos + prefix)
            if every or cid in wanted:
                slot = out.get(cid)
                if slot is None:
                    slot = out[cid] = ([], [])
                slot[0].append(log_time)
                if not every:
                    slot[1].append(buf[pos + body:end])
        elif inner is not None and op in (_MCAP_SCHEMA, _MCAP_CHANNEL):
            inner.append((op, buf[pos + prefix:end]))
        pos = end
    return out


def inner_record(op: int, body: bytes) -> Any:
    """A schema or channel record found inside a chunk, parsed by mcap's record classes."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema
    stream = ReadDataStream(io.BytesIO(body))
    return Schema.read(stream) if op == _MCAP_SCHEMA else Channel.read(stream)


def iter_chunks(fh: BinaryIO, spans: list[ChunkSpan], wanted: set[int]
                ) -> Iterator[tuple[ChunkSpan, dict | ChunkDamaged]]:
    """(span, channel id -> (times, payloads)) per chunk holding a wanted channel, in file
    order; a damaged chunk yields its ``ChunkDamaged`` instead of messages."""
    for span in spans:
        if span.channel_ids and not wanted & span.channel_ids:
            continue
        try:
            got: dict | ChunkDamaged = chunk_messages(decompress(read_chunk(fh, span.offset)), wanted)
        except ChunkDamaged as exc:
            got = exc
        yield span, got


_DATA_END = 0x0F
_DATA_END_SIZE = 1 + 8 + 4           # opcode, record length, data_section_crc
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4     # opcode, record length, summary_start, summary_offset_start, crc


def data_section_crc_ok(fh: BinaryIO, size: int, magic_len: int = 8,
                        block: int = 1 << 22) -> bool | None:
    """Check the DataEnd record's CRC-32 of the data section (every byte before DataEnd).

    True/False when the file states a CRC; None when it cannot be checked: no DataEnd where
    the footer says it is, or a CRC of 0 ("not written"). Reading the whole data section
    costs a pass over the file (zlib.crc32 runs at GB/s, well below chunk decompression).
    """
    tail = size - magic_len - _FOOTER_SIZE
    if tail < magic_len:
        return None
    fh.seek(tail)
    footer = fh.read(_FOOTER_SIZE)
    if len(footer) != _FOOTER_SIZE or footer[0] != 0x02:
        return None
    summary_start = _U64.unpack_from(footer, 9)[0]
    end = (summary_start if summary_start else tail) - _DATA_END_SIZE
    if not magic_len <= end <= tail - _DATA_END_SIZE:
        return None  # the footer points outside the file: damage the chunk checks will meet
    fh.seek(end)
    rec = fh.read(_DATA_END_SIZE)
    if len(rec) != _DATA_END_SIZE or rec[0] != _DATA_END or _U64.unpack_from(rec, 1)[0] != 4:
        return None
    stated = struct.unpack_from("<I", rec, 9)[0]
    if stated == 0:
        return None
    fh.seek(0)
    crc, left = 0, end
    while left > 0:
        buf = fh.read(min(block, left))
        if not buf:
            return False
        crc = zlib.crc32(buf, crc)
        left -= len(buf)
    return crc == stated
