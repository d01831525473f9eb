"""Reading a JSON document a user hands us (model, calibration): bounded before it is parsed.

Only a regular file is opened (a FIFO would block, /dev/zero never ends), at most
``max_bytes`` are read, NaN/Infinity literals are refused (they are not JSON), nesting deeper
than ``max_depth`` is refused instead of exhausting the parser's recursion, and integers
beyond 64 bits are refused before any float conversion can overflow.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from ..errors import InputError

MAX_BYTES = 64 << 20
MAX_DEPTH = 32


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _check_tree(doc: Any, max_depth: int) -> str | None:
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth > max_depth:
                return f"nested deeper than {max_depth} levels"
            children = node.values() if isinstance(node, dict) else node
            stack.extend((c, depth + 1) for c in children)
        elif isinstance(node, int) and not isinstance(node, bool) and abs(node) >= 2**63:
            return f"integer {str(node)[:20]}... out of range"
    return None


def read_json_document(path: str | Path, what: str, error: type[InputError] = InputError,
                       max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH) -> Any:
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(f"{p}: cannot read {what} ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{p}: not a regular file; a {what} is a JSON file")
        if st.st_size > max_bytes:
            raise error(f"{p}: {st.st_size} bytes is more than a {what} may be ({max_bytes >> 20} MiB)")
        with os.fdopen(fd, "rb", closefd=False) as f:
            raw = f.read(max_bytes + 1)
    finally:
        os.close(fd)
    if len(raw) > max_bytes:
        raise error(f"{p}: more than {max_bytes >> 20} MiB; not a {what}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{p}: not a text (JSON) {what}") from None
    try:
        doc = json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise error(f"{p}: not a {what}: nested too deeply") from None
    except ValueError as exc:
        raise error(f"{p}: not valid JSON ({str(exc)[:200]})") from None
    problem = _check_tree(doc, max_depth)
    if problem is not None:
        raise error(f"{p}: not a {what}: {problem}")
    return doc
