"""The small protocol every log reader implements (one class per format, like rosbags'
AnyReader does for its backends), and the connection record they share.

A reader lists **every** connection of its file, decodable or not (``Connection.reason`` says
why not), the file's first and last message time, and yields raw payloads of selected
connections in batches. Decoding, channel selection and assembly happen elsewhere
(``io/accumulate.py``, ``io/assemble.py``), so a reader only knows its container format.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Protocol


@dataclass
class Connection:
    """One connection (topic + type) of one file."""

    topic: str
    msgtype: str
    count: int
    encoding: str                           # message encoding as the file names it
    kind: str = ""                          # decoder: "cdr", "ros1", "json", "protobuf"; "" = none
    reason: str = ""                        # why it cannot be decoded (kind == "")
    typename: str = ""                      # name inside ``store`` (cdr/ros1)
    store: Any = None                       # rosbags Typestore (cdr/ros1)
    decode_fn: Callable[[bytes], Any] | None = None  # json/protobuf
    handle: Any = None                      # reader-specific connection object / channel id

    @property
    def decodable(self) -> bool:
        return bool(self.kind)

    def decode(self, raw: bytes) -> Any:
        if self.kind == "cdr":
            return self.store.deserialize_cdr(raw, self.typename)
        if self.kind == "ros1":
            return self.store.deserialize_ros1(raw, self.typename)
        if self.decode_fn is None:
            raise ValueError(f"{self.topic}: no decoder ({self.reason})")
        return self.decode_fn(raw)

    @property
    def bulk(self) -> bool:
        return self.kind in ("cdr", "ros1")


Batch = tuple[Connection, list, list]  # (connection, log times ns, raw payloads)


class LogReader(Protocol):
    """An opened log file (or bag folder)."""

    path: Path
    fmt: str
    connections: list[Connection]
    start_ns: int | None                    # first message log time, None when empty
    end_ns: int | None
    warnings: list[str]

    def batches(self, selected: list[Connection]) -> Iterator[Batch]:
        """Raw payloads of ``selected`` connections (decodable ones of this reader)."""

    def close(self) -> None:
        """Release the file handles."""


@dataclass
class ReadOptions:
    """What every reader is opened with."""

    msg_types: dict = field(default_factory=dict)   # --msg-dir types
    strict: bool = False                            # refuse damaged files instead of recovering


def batched(items: Iterator[tuple[Connection, int, bytes]], size: int = 4096) -> Iterator[Batch]:
    """Group a per-message stream into per-connection batches."""
    buf: dict[int, tuple[Connection, list[int], list[bytes]]] = {}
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
