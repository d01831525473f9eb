"""Byte layout of serialized ROS messages, for decoding many messages at once with numpy.

Per-message Python deserialization dominates ingest time. Messages of one topic usually have
one layout (same frame_id, same joint names), so walking the first message once gives the byte
offset of every numeric field; the other messages of the same length are then checked (all
length prefixes and all strings inside arrays byte-identical, so name filters resolve alike)
and their fields read as strided numpy columns.

Both ROS 1 (packed, little-endian, strings without terminator) and CDR (little-endian,
natural alignment relative to the payload after the 4-byte encapsulation header) are walked.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

_SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
          "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
_DTYPES = {"bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1",
           "int16": "<i2", "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8",
           "uint64": "<u8", "float32": "<f4", "float64": "<f8"}
_NODE_BASE, _NODE_NAME, _NODE_ARRAY, _NODE_SEQUENCE = 1, 2, 3, 4
# A message with more leaves than this (an image, a cloud) is not worth a layout walk.
MAX_LEAVES = 20000


class LayoutError(ValueError):
    """The bytes do not follow the definition (corrupt message, big-endian CDR, ...)."""


@dataclass
class Layout:
    size: int
    leaves: dict[tuple, tuple[int, str]] = field(default_factory=dict)   # path -> (offset, base)
    arrays: dict[tuple, tuple[int, int, str]] = field(default_factory=dict)  # path -> (off, n, base)
    checks: list[tuple[int, int]] = field(default_factory=list)          # byte ranges to compare

    def locate(self, concrete: tuple) -> tuple[int, str] | None:
        hit = self.leaves.get(concrete)
        if hit is not None:
            return hit
        if concrete and isinstance(concrete[-1], int):
            arr = self.arrays.get(concrete[:-1])
            if arr is not None:
                off, n, base = arr
                i = concrete[-1]
                if 0 <= i < n:
                    return off + i * _SIZES[base], base
        return None

    def uniform_rows(self, block: np.ndarray) -> np.ndarray:
        """Rows of ``block`` (n x size uint8) whose layout equals the first row's."""
        ok = np.ones(block.shape[0], dtype=bool)
        ref = block[0]
        for a, b in self.checks:
            ok &= np.all(block[:, a:b] == ref[a:b], axis=1)
        return ok


class _Walker:
    """One pass over one serialized message: positions of its leaves, arrays and the bytes
    (string and sequence lengths) that must match in every row of a block."""

    def __init__(self, buf: memoryview, fielddefs: dict, cdr: bool) -> None:
        self.buf, self.fielddefs, self.cdr = buf, fielddefs, cdr
        self.base0 = 4 if cdr else 0
        self.lay = Layout(size=len(buf))
        self.count = 0

    def u32(self, pos: int) -> int:
        if pos + 4 > len(self.buf):
            raise LayoutError("message shorter than its definition")
        return struct.unpack_from("<I", self.buf, pos)[0]

    def align(self, pos: int, n: int) -> int:
        if not self.cdr or n <= 1:
            return pos
        rel = pos - self.base0
        return self.base0 + ((rel + n - 1) // n) * n

    def string(self, pos: int, in_array: bool) -> int:
        pos = self.align(pos, 4)
        n = self.u32(pos)
        end = pos + 4 + n
        if end > len(self.buf) or (self.cdr and n < 1):
            raise LayoutError("bad string length")
        self.lay.checks.append((pos, end if in_array else pos + 4))
        return end

    def prim(self, base: str, pos: int, key: tuple) -> int:
        size = _SIZES.get(base)
        if size is None:
            raise LayoutError(f"unsupported base type {base}")
        pos = self.align(pos, size)
        if pos + size > len(self.buf):
            raise LayoutError("message shorter than its definition")
        self.lay.leaves[key] = (pos, base)
        self.count += 1
        if self.count > MAX_LEAVES:
            raise LayoutError("too many fields")
        return pos + size

    def element(self, desc: tuple, pos: int, key: tuple, in_array: bool) -> int:
        node = desc[0]
        if node == _NODE_BASE:
            base = desc[1][0]
            if base in ("string", "wstring"):
                if base == "wstring":
                    raise LayoutError("wstring")
                return self.string(pos, in_array)
            return self.prim(base, pos, key)
        if node == _NODE_NAME:
            return self.struct(desc[1], pos, key, in_array)
        if node == _NODE_ARRAY:
            sub, n = desc[1]
            return self.items(sub, n, pos, key)
        if node == _NODE_SEQUENCE:
            sub = desc[1][0]
            pos = self.align(pos, 4)
            n = self.u32(pos)
            self.lay.checks.append((pos, pos + 4))
            return self.items(sub, n, pos + 4, key)
        raise LayoutError(f"unknown node type {node}")

    def items(self, sub: tuple, n: int, pos: int, key: tuple) -> int:
        if sub[0] == _NODE_BASE and sub[1][0] in _SIZES:
            size = _SIZES[sub[1][0]]
            if n:
                pos = self.align(pos, size)
            if pos + n * size > len(self.buf):
                raise LayoutError("array longer than the message")
            self.lay.arrays[key] = (pos, n, sub[1][0])
            return pos + n * size
        if n > MAX_LEAVES:
            raise LayoutError("too many elements")
        for i in range(n):
            pos = self.element(sub, pos, key + (i,), True)
        return pos

    def struct(self, typ: str, pos: int, key: tuple, in_array: bool) -> int:
        try:
            _, fields = self.fielddefs[typ]
        except KeyError:
            raise LayoutError(f"type {typ} not defined") from None
        for name, desc in fields:
            pos = self.element(desc, pos, key + (name,), in_array)
        return pos


def walk(raw: bytes | memoryview, typename: str, fielddefs: dict, cdr: bool) -> Layout:
    """Layout of one serialized message of ``typename`` (fielddefs of a rosbags typestore)."""
    buf = memoryview(raw)
    if cdr and (len(buf) < 4 or buf[1] != 1):
        raise LayoutError("not little-endian CDR")
    w = _Walker(buf, fielddefs, cdr)
    if cdr:
        w.lay.checks.append((0, 4))
    end = w.struct(typename, w.base0, (), False)
    # CDR payloads may carry up to 3 bytes of trailing padding.
    if end > len(buf) or len(buf) - end > (3 if cdr else 0):
        raise LayoutError("message length does not match its definition")
    return w.lay


def column(block: np.ndarray, offset: int, base: str) -> np.ndarray:
    """One field of every row of ``block`` (n x size uint8) as float64."""
    size = _SIZES[base]
    raw = np.ascontiguousarray(block[:, offset:offset + size])
    return raw.view(np.dtype(_DTYPES[base])).reshape(-1).astype(np.float64)


def int_column(block: np.ndarray, offset: int, base: str) -> np.ndarray:
    size = _SIZES[base]
    raw = np.ascontiguousarray(block[:, offset:offset + size])
    return raw.view(np.dtype(_DTYPES[base])).reshape(-1).astype(np.int64)


def fill_column(block: np.ndarray, offset: int, base: str, values: np.ndarray) -> None:
    """Write ``values`` into one field of every row (used by the writers' template fill)."""
    dt = np.dtype(_DTYPES[base])
    arr = np.asarray(values).astype(dt)
    block[:, offset:offset + dt.itemsize] = arr.view(np.uint8).reshape(-1, dt.itemsize)
