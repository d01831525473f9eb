"""The fast MCAP chunk path against mcap's own readers (breakup_chunk, StreamReader)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.errors import InputError
from terrainctl.io.mcap_chunks import (ChunkDamaged, chunk_messages, decompress, read_chunk,
                                       spans_from_summary)

from foreign import float64_stream, imu_stream, write_mcap


@pytest.mark.parametrize("compression", ["NONE", "LZ4", "ZSTD"])
def test_chunk_messages_equal_mcap_breakup_chunk(tmp_path, compression):
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    from mcap.writer import CompressionType
    p = write_mcap(tmp_path / "a.mcap", [imu_stream(300), float64_stream(170, "/x", 17 * 10**6)],
                   chunk_size=3000, compression=getattr(CompressionType, compression))
    with p.open("rb") as f:
        spans = spans_from_summary(make_reader(f).get_summary())
        assert len(spans) > 3
        ours: list[tuple[int, int, bytes]] = []
        for span in spans:
            chunk = read_chunk(f, span.offset)
            got = chunk_messages(decompress(chunk), {1, 2})
            ours.extend((cid, t, bytes(raw)) for cid, (ts, raws) in got.items()
                        for t, raw in zip(ts, raws))
            ref = [(m.channel_id, m.log_time, bytes(m.data))
                   for m in breakup_chunk(chunk, validate_crc=True) if isinstance(m, Message)]
            mine = sorted((cid, t, bytes(r)) for cid, (ts, rs) in got.items() for t, r in zip(ts, rs))
            assert mine == sorted(ref)
    with p.open("rb") as f:
        stream = sorted((m.channel_id, m.log_time, bytes(m.data))
                        for m in StreamReader(f).records if isinstance(m, Message))
    assert sorted(ours) == stream and len(stream) == 470


def test_crc_mismatch_is_detected_like_mcap_does(tmp_path):
    from mcap.reader import make_reader
    from mcap.stream_reader import CRCValidationError, breakup_chunk
    from mcap.writer import CompressionType
    p = write_mcap(tmp_path / "a.mcap", [imu_stream(100)], chunk_size=2000,
                   compression=CompressionType.NONE)
    with p.open("rb") as f:
        span = spans_from_summary(make_reader(f).get_summary())[0]
        chunk = read_chunk(f, span.offset)
    data = bytearray(chunk.data)
    data[len(data) // 2] ^= 0x01
    chunk.data = bytes(data)
    with pytest.raises(CRCValidationError):
        breakup_chunk(chunk, validate_crc=True)
    with pytest.raises(ChunkDamaged, match="CRC"):
        decompress(chunk)


@pytest.mark.parametrize("opts, indexed", [({}, True), (dict(repeat_channels=False), False),
                                           (dict(use_chunking=False), False),
                                           (dict(use_statistics=False), False)])
def test_indexed_path_only_when_the_summary_indexes_everything(tmp_path, opts, indexed):
    from terrainctl.io.read_mcap import McapReader
    from terrainctl.io.readers import ReadOptions
    p = write_mcap(tmp_path / "a.mcap", [imu_stream(50)], **opts)
    r = McapReader(p, ReadOptions())
    try:
        assert r.indexed == indexed
        assert [c.count for c in r.connections] == [50]
    finally:
        r.close()


@settings(max_examples=40, deadline=None)
@given(sizes=st.lists(st.integers(0, 300), min_size=1, max_size=40),
       chunk_size=st.integers(64, 4096), cut=st.floats(0.05, 1.0),
       repeat=st.booleans(), compression=st.sampled_from(["NONE", "LZ4", "ZSTD"]))
def test_any_file_any_cut_reads_what_mcap_stream_reader_reads(tmp_path_factory, sizes, chunk_size,
                                                              cut, repeat, compression):
    """Property: for any payload sizes, chunking, compression and cut point, the messages read
    (topic counts) equal what mcap's own StreamReader yields before the damage."""
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType

    from terrainctl.io.read_mcap import McapReader
    from terrainctl.io.readers import ReadOptions
    d = tmp_path_factory.mktemp("prop")
    times = [10**9 + 10**6 * i for i in range(len(sizes))]
    payloads = [bytes((i + k) % 256 for k in range(n)) for i, n in enumerate(sizes)]
    p = write_mcap(d / "a.mcap", [("/raw", "x", times, payloads)], encoding="cbor",
                   schema_encoding="", chunk_size=chunk_size, repeat_channels=repeat,
                   compression=getattr(CompressionType, compression))
    data = p.read_bytes()
    p.write_bytes(data[: max(1, int(len(data) * cut))])
    want: list[tuple[int, bytes]] = []
    with p.open("rb") as f:
        try:
            want.extend((m.log_time, bytes(m.data)) for m in StreamReader(f).records
                        if isinstance(m, Message))
        except (McapError, struct.error, ValueError):
            pass
    try:
        r = McapReader(p, ReadOptions())
    except InputError:
        assert not want
        return
    try:
        got = sum((c.count for c in r.connections), 0)
        assert got == len(want)
        if r.connections:
            r.connections[0].kind = "json"  # a decoder kind, so batches() yields its payloads
            read = [(t, bytes(x)) for _c, ts, raws in r.batches(r.connections)
                    for t, x in zip(ts, raws)]
            assert sorted(read) == sorted(want)
    finally:
        r.close()
