"""Message definitions -> rosbags typestores, and the decode errors each library documents.

One typestore per file (deserializers compile once per type): embedded definitions first, then
the standard types (ROS 2 Humble, Noetic for ROS 1) and the user's ``--msg-dir`` files.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

from ..errors import InputError

def _errors() -> tuple[tuple, tuple]:
    """What rosbags raises on a definition it cannot parse or register (TypesysError; its
    parser's ValueError/KeyError on odd text), and what its generated deserializers raise on a
    payload that does not fit the type (SerdeError, or the struct/index/unicode errors of a short
    or garbled buffer; KeyError when a damaged definition names a nested type that nobody
    defines, which rosbags finds only when it first deserializes). Imported lazily: rosbags is
    heavy and not needed for CSV."""
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError
    return ((TypesysError, ValueError, KeyError),
            (SerdeError, struct.error, IndexError, ValueError, KeyError))


def definition_errors() -> tuple[type[BaseException], ...]:
    return _errors()[0]


def decode_errors() -> tuple[type[BaseException], ...]:
    """Errors a decoder raises on a damaged or mismatching payload (rosbags serde, json,
    protobuf's DecodeError)."""
    out = list(_errors()[1])
    try:
        from google.protobuf.message import DecodeError
        out.append(DecodeError)
    except ImportError:  # protobuf not installed: no protobuf MCAP either
        pass
    return tuple(out)


def first_line(exc: BaseException) -> str:
    s = str(exc).strip()
    return s.splitlines()[0] if s else type(exc).__name__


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
        except definition_errors() as exc:
            raise InputError(f"{f}: cannot parse message definition ({first_line(exc)})") from None
    return typs


def types_from_definition(fmt: str, text: str, msgtype: str) -> dict:
    """Types of one definition text (``msg`` or ``idl``); an empty ``msg`` text is a message
    without fields (valid, e.g. std_msgs/Empty)."""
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


def ros2_name(msgtype: str) -> str:
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msgtype


def is_service_event(topic: str, msgtype: str) -> bool:
    return topic.endswith("/_service_event") or "/srv/" in msgtype


class StoreBuilder:
    """A typestore per file: embedded definitions first; built-ins and --msg-dir for the rest."""

    def __init__(self, ros1: bool, msg_types: dict) -> None:
        from rosbags.typesys import Stores, get_typestore
        self.store = get_typestore(Stores.EMPTY)
        self.ros1 = ros1
        self.msg_types = msg_types
        self._fallback: Any = None
        self._fallback_name = Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE
        self._get = get_typestore

    def add_definition(self, msgtype: str, fmt: str, text: str) -> None:
        # register() itself refuses a type already present with a different definition.
        self.store.register(types_from_definition(fmt, text, msgtype))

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
            self._fallback = self._get(self._fallback_name)
        if msgtype in self._fallback.fielddefs:
            self._register(dict(self._fallback.fielddefs))
            return True
        return False


def json_decode(raw: bytes) -> Any:
    return json.loads(raw)
