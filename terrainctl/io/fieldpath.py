"""Foxglove-style field paths and their resolution against messages and profiles.

Grammar (what users type after the topic)::

    path     := step ("." step)*
    step     := NAME selector*
    selector := "[" INT "]"                       # element of an array, negative from the end
              | "[" NAME ("=" | "==") VALUE "]"   # element chosen by name, see below
    VALUE    := "text" | 'text' | bare-text-without-]

A name selector on an array of messages picks the first element whose field equals VALUE
(``markers[id==3].pose``). On an array of numbers it uses the sibling array of that name in the
same message: ``effort[name=left_wheel]`` is ``effort[i]`` where ``name[i] == "left_wheel"``
(sensor_msgs/JointState). A full source is ``/topic.path`` (ROS topic names hold no dots).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

from ..errors import ProfileError

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_INT = re.compile(r"-?[0-9]+")


@dataclass(frozen=True)
class Index:
    i: int

    def __str__(self) -> str:
        return f"[{self.i}]"


@dataclass(frozen=True)
class Filter:
    field: str
    value: str

    def __str__(self) -> str:
        return f'[{self.field}=="{self.value}"]' if _needs_quotes(self.value) else \
            f"[{self.field}={self.value}]"


def _needs_quotes(value: str) -> bool:
    return (not value or value != value.strip() or any(c in value for c in "]\"'")
            or value.startswith("="))


@dataclass(frozen=True)
class Step:
    name: str
    selectors: tuple[Index | Filter, ...] = ()

    def __str__(self) -> str:
        return self.name + "".join(str(s) for s in self.selectors)


@dataclass(frozen=True)
class FieldPath:
    steps: tuple[Step, ...]

    def __str__(self) -> str:
        return ".".join(str(s) for s in self.steps)

    @property
    def has_filter(self) -> bool:
        return any(isinstance(s, Filter) for st in self.steps for s in st.selectors)


def parse_field_path(text: str) -> FieldPath:
    """Parse ``angular_velocity.z``, ``effort[name=left_wheel]``, ``data[2]``; ProfileError if bad."""
    if not isinstance(text, str):
        raise ProfileError("field path must be text")
    s = text.strip()
    if not s:
        raise ProfileError("empty field path")
    pos = 0
    steps: list[Step] = []
    while True:
        m = _NAME.match(s, pos)
        if not m:
            raise ProfileError(f"field path {text!r}: expected a field name at position {pos + 1}")
        name = m.group(0)
        pos = m.end()
        sels: list[Index | Filter] = []
        while pos < len(s) and s[pos] == "[":
            sel, pos = _parse_selector(s, pos + 1, text)
            sels.append(sel)
        steps.append(Step(name, tuple(sels)))
        if pos == len(s):
            break
        if s[pos] != ".":
            raise ProfileError(f"field path {text!r}: unexpected {s[pos]!r} at position {pos + 1}")
        pos += 1
    return FieldPath(tuple(steps))


def _parse_selector(s: str, pos: int, text: str) -> tuple[Index | Filter, int]:
    m = _INT.match(s, pos)
    if m and m.end() < len(s) and s[m.end()] == "]":
        return Index(int(m.group(0))), m.end() + 1
    m = _NAME.match(s, pos)
    if not m:
        raise ProfileError(f"field path {text!r}: expected an index or name=value at position {pos + 1}")
    fld = m.group(0)
    pos = m.end()
    if s.startswith("==", pos):
        pos += 2
    elif s.startswith("=", pos):
        pos += 1
    else:
        raise ProfileError(f"field path {text!r}: expected '=' after {fld!r} in a selector")
    if pos < len(s) and s[pos] in "\"'":
        q = s[pos]
        end = s.find(q, pos + 1)
        if end < 0:
            raise ProfileError(f"field path {text!r}: unterminated quote in a selector")
        value = s[pos + 1:end]
        pos = end + 1
        if pos >= len(s) or s[pos] != "]":
            raise ProfileError(f"field path {text!r}: expected ']' after the quoted value")
        return Filter(fld, value), pos + 1
    end = s.find("]", pos)
    if end < 0:
        raise ProfileError(f"field path {text!r}: missing ']'")
    value = s[pos:end].strip()
    if not value:
        raise ProfileError(f"field path {text!r}: empty value in a selector")
    return Filter(fld, value), end + 1


def split_source(source: str) -> tuple[str, str]:
    """``/imu/data.angular_velocity.z`` -> (``/imu/data``, ``angular_velocity.z``)."""
    if not source.startswith("/"):
        raise ProfileError(f"source {source!r}: a ROS source starts with the topic ('/topic.field')")
    topic, _, path = source.partition(".")
    if len(topic) < 2 or "[" in topic or "]" in topic:
        raise ProfileError(f"source {source!r}: bad topic name {topic!r}")
    if not path:
        raise ProfileError(f"source {source!r}: no field path after the topic")
    return topic, path


# -- evaluation on decoded messages -------------------------------------------------------

class FieldMissing(LookupError):
    """The message does not hold what the path asks for (absent field, short array, no name)."""


def _get(obj: Any, name: str) -> Any:
    if isinstance(obj, dict):
        if name in obj:
            return obj[name]
        raise FieldMissing(name)
    try:
        return getattr(obj, name)
    except AttributeError:
        raise FieldMissing(name) from None


def _has(obj: Any, name: str) -> bool:
    if isinstance(obj, dict):
        return name in obj
    return hasattr(obj, name) and not isinstance(obj, (str, bytes, int, float))


def _matches(x: Any, value: str) -> bool:
    if isinstance(x, bytes):
        x = x.decode("utf-8", "replace")
    if isinstance(x, str):
        return x == value
    try:
        return float(x) == float(value)
    except (TypeError, ValueError):
        return str(x) == value


def resolve(msg: Any, path: FieldPath) -> tuple[Any, tuple[str | int, ...]]:
    """(value, concrete path of names and indices) of ``path`` in ``msg``; FieldMissing if absent.

    The concrete path has name filters replaced by indices, so messages with the same layout
    (same joint names) can be read by position in bulk."""
    cur = msg
    concrete: list[str | int] = []
    for step in path.steps:
        parent = cur
        cur = _get(cur, step.name)
        concrete.append(step.name)
        for sel in step.selectors:
            if isinstance(cur, (str, bytes)) or not hasattr(cur, "__len__"):
                raise FieldMissing(f"{step.name} is not an array")
            n = len(cur)
            if isinstance(sel, Index):
                i = sel.i + n if sel.i < 0 else sel.i
            else:
                i = -1
                if n and _has(cur[0], sel.field):
                    for k in range(n):
                        if _matches(_get(cur[k], sel.field), sel.value):
                            i = k
                            break
                else:
                    keys = _get(parent, sel.field)
                    for k in range(len(keys)):
                        if _matches(keys[k], sel.value):
                            i = k
                            break
                if i < 0:
                    raise FieldMissing(f"no element with {sel.field} = {sel.value}")
            if not 0 <= i < n:
                raise FieldMissing(f"index {sel.i if isinstance(sel, Index) else i} out of range")
            cur = cur[i]
            concrete.append(i)
            parent = None
    return cur, tuple(concrete)


def extract(msg: Any, path: FieldPath) -> Any:
    return resolve(msg, path)[0]


def to_float(value: Any) -> float:
    """A leaf value as float; booleans count, anything else non-numeric is FieldMissing."""
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    try:
        return float(value)
    except (TypeError, ValueError):
        raise FieldMissing("not a number") from None


# -- message types ------------------------------------------------------------------------

def normalize_type(msgtype: str) -> str:
    """``sensor_msgs/msg/Imu`` and ``sensor_msgs/Imu`` (ROS 1) compare equal after this."""
    parts = [p for p in msgtype.replace(".", "/").split("/") if p]
    if len(parts) == 3 and parts[1] in ("msg", "srv", "action"):
        parts = [parts[0], parts[2]]
    return "/".join(parts)


def types_equal(a: str, b: str) -> bool:
    return normalize_type(a) == normalize_type(b)


# -- profile mappings -> topics ------------------------------------------------------------

@dataclass(frozen=True)
class Selection:
    """One profile mapping resolved to a topic of the log."""

    mapping: Any  # profiles.Mapping (not imported: profiles imports nothing from here)
    topic: str
    path: FieldPath


_COMMAND_TOPIC = re.compile(r"(^|[/_])(cmd|command|commands|teleop)([/_]|$)|cmd_vel")


def is_command_topic(topic: str) -> bool:
    """A topic that carries commands (cmd_vel, .../cmd, teleop/...): only those map to cmd_*
    channels by type, since drivers publish *measured* velocity as TwistStamped too."""
    return bool(_COMMAND_TOPIC.search(topic.lower()))


def select_mappings(maps: Sequence[Any], topics: dict[str, tuple[str, int]]
                    ) -> tuple[list[Selection], list[str]]:
    """Candidate (mapping, topic, path) triples for ``topics`` (name -> (type, count)), in
    profile order.

    Topic mappings match by name; type mappings match topics of that type, and when several
    topics carry the type the busiest one is taken (with a warning). A channel may have several
    candidates (Twist or TwistStamped on /cmd_vel, joint-name aliases); the reader keeps the
    first one that yields data."""
    out: list[Selection] = []
    seen: set[tuple[str, str, str]] = set()
    warned: set[str] = set()
    warnings: list[str] = []
    for m in maps:
        if m.type:
            cands = [t for t, (ty, n) in topics.items() if types_equal(ty, m.type) and n > 0
                     and (not m.channel.startswith("cmd_") or is_command_topic(t))]
            if not cands:
                continue
            cands.sort(key=lambda t: (-topics[t][1], t))
            if len(cands) > 1 and m.channel not in warned:
                warned.add(m.channel)
                warnings.append(f"channel {m.channel}: {len(cands)} topics of type {m.type} "
                                f"({', '.join(sorted(cands))}); using the busiest, {cands[0]}")
            topic, fp = cands[0], m.field
        else:
            if not m.source.startswith("/"):
                continue
            topic, fp = split_source(m.source)
            if topic not in topics and topic[1:] in topics:
                topic = topic[1:]  # recorders that write topic names without a leading slash
            if topic not in topics or topics[topic][1] == 0:
                continue
        path = parse_field_path(fp)
        key = (m.channel, topic, str(path))
        if key in seen:
            continue
        seen.add(key)
        out.append(Selection(m, topic, path))
    return out, warnings


def validate_mappings(maps: Iterable[Any]) -> None:
    """Parse every ROS field path of a profile up front, so typos fail before reading a bag."""
    for m in maps:
        if m.type:
            parse_field_path(m.field)
        elif m.source.startswith("/"):
            parse_field_path(split_source(m.source)[1])
