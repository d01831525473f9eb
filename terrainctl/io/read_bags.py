"""ROS 1 bags (``Bag1Reader``, our streaming reader in io/rosbag1.py) and ROS 2 sqlite3 storage
(``Db3Reader``, rosbags' ``rosbag2.Reader``), each behind the ``LogReader`` protocol.

A ROS 2 bag folder is opened by ``open_ros2_folder``: mcap storage files go to ``McapReader``,
uncompressed sqlite3 storage files are read one by one as bare ``.db3`` (rosbags' folder reader
matches the .db3 connections to metadata.yaml on type, serialization format *and* QoS, and
finds zero messages when a recorder wrote the QoS differently in the two places); compressed
storage goes through rosbags' folder reader, which decompresses.
"""

from __future__ import annotations

import os
import struct
import tempfile
from pathlib import Path
from typing import Any, Iterator

from ..errors import InputError
from . import detect
from .readers import Batch, Connection, LogReader, ReadOptions, batched
from .typestores import StoreBuilder, definition_errors, first_line, is_service_event, ros2_name


def _define(sb: StoreBuilder, conn: Connection, fmt: str, text: str) -> None:
    """Give ``conn`` its decoder, or a reason why it has none."""
    try:
        if fmt and text.strip():
            sb.add_definition(conn.typename, fmt, text)
        if not sb.ensure(conn.typename):
            conn.reason = f"no definition of {conn.msgtype} (give its .msg files with --msg-dir)"
            return
    except definition_errors() as exc:
        conn.reason = f"definition of {conn.msgtype} does not parse ({first_line(exc)})"
        return
    conn.kind, conn.store = ("ros1" if sb.ros1 else "cdr"), sb.store


class Bag1Reader:
    """A ROS 1 bag."""

    fmt = detect.ROS1_BAG

    def __init__(self, path: Path, opts: ReadOptions) -> None:
        from .rosbag1 import Bag1, BagError
        self.path = path
        self.warnings: list[str] = []
        try:
            self._bag = Bag1(path)
        except (BagError, struct.error, OSError, UnicodeDecodeError, KeyError) as exc:
            raise InputError(f"{path}: unreadable ros1-bag ({first_line(exc)})") from None
        bag = self._bag
        if not bag.indexed:
            note = f" ({bag.scan_error})" if bag.scan_error else ""
            self._damage(f"bag without a usable index (truncated or unfinished recording); "
                         f"scanned linearly{note}", opts.strict)
        self._strict = opts.strict
        sb = StoreBuilder(True, opts.msg_types)
        self.connections: list[Connection] = []
        for c in sorted(bag.connections.values(), key=lambda c: c.cid):
            conn = Connection(topic=c.topic, msgtype=c.msgtype, count=c.count, encoding="ros1",
                              typename=ros2_name(c.msgtype), handle=c.cid)
            _define(sb, conn, "msg", c.definition)
            self.connections.append(conn)
        self.start_ns = bag.start_ns if bag.chunks else None
        self.end_ns = bag.end_ns if bag.chunks else None

    def _damage(self, text: str, strict: bool) -> None:
        if strict:
            raise InputError(f"{self.path}: {text} (--strict)")
        self.warnings.append(f"{self.path.name}: {text}")

    def batches(self, selected: list[Connection]) -> Iterator[Batch]:
        by_id = {c.handle: c for c in selected}
        if not by_id:
            return
        bag = self._bag
        for cid, ts, raws in bag.batches(set(by_id)):
            yield by_id[cid], ts, raws
        if bag.damaged:
            self._damage(f"{bag.damaged} damaged chunk(s) skipped; partial read", self._strict)
        if not bag.indexed and bag.scan_error:
            self._damage("data ends early or is damaged; partial read", self._strict)

    def close(self) -> None:
        self._bag.close()


class Db3Reader:
    """ROS 2 sqlite3 storage: a bare ``.db3`` file, or a compressed bag folder (rosbags
    decompresses); ``fmt`` is ros2-db3 or ros2-bag."""

    def __init__(self, path: Path, opts: ReadOptions, fmt: str = detect.ROS2_DB3) -> None:
        from rosbags.interfaces import MessageDefinitionFormat
        from rosbags.rosbag2 import Reader, ReaderError
        self.path, self.fmt = path, fmt
        self.warnings: list[str] = []
        self._strict = opts.strict
        self._link: Path | None = None
        target = path
        if fmt == detect.ROS2_DB3 and path.suffix != ".db3":
            # rosbags picks the storage plugin by suffix; content detection said sqlite3.
            self._link = Path(tempfile.mkdtemp(prefix="terrainctl-db3-")) / (path.name + ".db3")
            os.symlink(path.resolve(), self._link)
            target = self._link
        try:
            self._reader = Reader(target)
            self._reader.open()
        except (ReaderError, OSError, *_sqlite_errors()) as exc:
            self._unlink()
            raise InputError(f"{path}: unreadable {fmt} ({first_line(exc)})") from None
        sb = StoreBuilder(False, opts.msg_types)
        self.connections = []
        fmts = {MessageDefinitionFormat.MSG: "msg", MessageDefinitionFormat.IDL: "idl"}
        for c in self._reader.connections:
            serial = getattr(c.ext, "serialization_format", "cdr")
            try:
                count = int(c.msgcount)
            except (TypeError, ValueError):
                self.close()
                raise InputError(f"{path.name}: damaged bag metadata (message count "
                                 f"{str(c.msgcount)[:40]!r} of {c.topic})") from None
            conn = Connection(topic=c.topic, msgtype=c.msgtype, count=count,
                              encoding=serial, typename=c.msgtype, handle=c)
            if is_service_event(c.topic, c.msgtype):
                conn.reason = "service-event topic"
            elif serial != "cdr":
                conn.reason = f"serialization format {serial!r} has no decoder"
            else:
                _define(sb, conn, fmts.get(c.msgdef.format, ""), c.msgdef.data)
            self.connections.append(conn)
        has = any(c.count for c in self.connections)
        self.start_ns = self._reader.start_time if has else None
        self.end_ns = self._reader.end_time - 1 if has and fmt == detect.ROS2_BAG else (
            self._reader.end_time if has else None)

    def batches(self, selected: list[Connection]) -> Iterator[Batch]:
        by_handle = {id(c.handle): c for c in selected}
        if not selected:
            return
        n = 0
        try:
            for batch in batched((by_handle[id(conn)], ts, raw) for conn, ts, raw
                                 in self._reader.messages(connections=[c.handle for c in selected])):
                n += len(batch[2])
                yield batch
        except _sqlite_errors() as exc:  # a damaged page past the index
            text = f"data ends early or is damaged after {n} messages ({first_line(exc)})"
            if self._strict:
                raise InputError(f"{self.path}: {text} (--strict)") from None
            self.warnings.append(f"{self.path.name}: {text}; partial read")

    def close(self) -> None:
        self._reader.close()
        self._unlink()

    def _unlink(self) -> None:
        if self._link is not None:
            try:
                self._link.unlink()
                self._link.parent.rmdir()
            except OSError:
                pass
            self._link = None


def _sqlite_errors() -> tuple[type[BaseException], ...]:
    """What rosbags' sqlite3 backend (apsw) raises on a damaged database: apsw's errors, and
    UnicodeDecodeError where damage hits a TEXT cell (topic, type or definition) that apsw
    decodes as UTF-8."""
    import apsw
    return (apsw.Error, UnicodeDecodeError)


def _bag_metadata(folder: Path) -> dict:
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError
    try:
        meta = YAML(typ="safe").load((folder / "metadata.yaml").read_text(encoding="utf-8"))
        info = meta["rosbag2_bagfile_information"]
    except (OSError, UnicodeDecodeError, YAMLError, KeyError, TypeError) as exc:
        raise InputError(f"{folder}: unreadable metadata.yaml ({first_line(exc)})") from None
    if not isinstance(info, dict):
        raise InputError(f"{folder}: metadata.yaml holds no rosbag2_bagfile_information")
    return info


def open_ros2_folder(folder: Path, opts: ReadOptions) -> list[LogReader]:
    """Readers for the storage files of a ROS 2 bag folder (see the module docstring)."""
    from .read_mcap import McapReader
    info = _bag_metadata(folder)
    files = [folder / str(x) for x in info.get("relative_file_paths") or []]
    compressed = str(info.get("compression_mode") or "").lower() not in ("", "none")
    if compressed or not files or not all(f.is_file() for f in files):
        return [Db3Reader(folder, opts, detect.ROS2_BAG)]
    readers: list[LogReader] = []
    try:
        for f in files:
            fmt = detect.detect_format(f)
            if fmt == detect.MCAP:
                readers.append(McapReader(f, opts))
            elif fmt == detect.ROS2_DB3:
                readers.append(Db3Reader(f, opts, detect.ROS2_DB3))
            else:
                raise InputError(f"{f}: storage file of {folder} is neither MCAP nor sqlite3")
    except BaseException:
        for r in readers:
            r.close()
        raise
    expected = _metadata_counts(info)
    for r in readers:
        r.fmt = detect.ROS2_BAG
    if expected:
        readers[0].warnings.extend(_count_mismatch(folder, expected, readers))
    return readers


def _metadata_counts(info: dict) -> dict[str, int]:
    out: dict[str, int] = {}
    for x in info.get("topics_with_message_count") or []:
        try:
            out[str(x["topic_metadata"]["name"])] = int(x["message_count"])
        except (KeyError, TypeError, ValueError, OverflowError):
            continue  # a damaged count is no expectation; the storage files are the truth
    return out


def _count_mismatch(folder: Path, expected: dict[str, int], readers: list[Any]) -> list[str]:
    found: dict[str, int] = {}
    for r in readers:
        for c in r.connections:
            found[c.topic] = found.get(c.topic, 0) + c.count
    return [f"{folder.name}: topic {t}: metadata.yaml counts {n} messages, the storage files "
            f"hold {found.get(t, 0)}" for t, n in sorted(expected.items()) if found.get(t, 0) != n]
