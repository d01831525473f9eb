"""What every command shares: the result base class, JSON text, the path checks and guards
that run around a command, and the one mapping of exceptions to (message, exit code).

The Typer CLI (cli/common.py ``handle_errors``) and batch (batch/worker.py) both use these, so
a command refuses the same outputs, reads under the same ``--strict`` rule and fails with the
same one-line message however it was started.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from typing import Any

from ..errors import EXIT_INPUT, EXIT_INTERNAL, InputError, OutputError, TerrainctlError

# Names of command parameters (and option fields) that name input files/folders and outputs:
# every output is checked against every input before any work (atomic_path re-checks later).
INPUT_PARAMS = ("logs", "classifier", "calibration", "model_path", "effects_file", "manifest")
OUTPUT_PARAMS = ("output", "features", "calibrate", "plot", "markdown", "table", "out_dir")
FOLDER_OUTPUTS = ("plot", "markdown", "out_dir")


@dataclass
class Result:
    """A command's result: ``doc`` is the JSON document (what ``--json`` prints), ``messages``
    the lines for the person at the terminal (stderr), in the order they arose."""

    doc: Any                # a dict, or a list for listings (profiles)
    messages: list[str] = field(default_factory=list)

    def to_dict(self) -> Any:
        return self.doc


def printable(text: str) -> str:
    """Undecodable bytes of file names (surrogate escapes) shown as \\xNN, never a crash."""
    return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


class Notes:
    """The lines a command has for the person at the terminal (notes, "wrote ..."), kept for
    its result and, when the caller gives ``say``, also shown as they arise (the CLI prints
    them on stderr at once, so they come before a slow step, not after it)."""

    def __init__(self, say: Callable[[str], None] | None = None) -> None:
        self.lines: list[str] = []
        self._say = say

    def __call__(self, line: str) -> None:
        self.lines.append(line)
        if self._say is not None:
            self._say(line)


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types; NaN/inf become null so the output is strict JSON."""
    if hasattr(obj, "to_dict") and callable(obj.to_dict):
        return to_jsonable(obj.to_dict())
    if is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    import numpy as np
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def json_text(obj: Any) -> str:
    """The JSON document of a result, as ``--json`` prints it (and batch stores it)."""
    return json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n"


def option_fields(options: Any) -> dict[str, Any]:
    """An options dataclass as {field name: value} (no deep copy: paths stay paths)."""
    return {f.name: getattr(options, f.name) for f in fields(options)}


def _paths(value: Any) -> list[Any]:
    items = value if isinstance(value, (list, tuple)) else [value]
    return [v for v in items if isinstance(v, os.PathLike)]


def check_paths(params: dict[str, Any]) -> list[Any]:
    """The command's input paths; refuses, before any work, an output that resolves to one
    of them, a file output at a folder and a folder output at a file."""
    inputs = [p for name in INPUT_PARAMS for p in _paths(params.get(name))]
    for p in inputs:
        refuse_special_file(p)
    # A log's metadata file and truth sidecar are read with it (geometry; labels): inputs too.
    inputs += [side for p in _paths(params.get("logs")) for suffix in (".meta.json", ".truth.json")
               if (side := type(p)(f"{p}{suffix}")).is_file()]
    for name in OUTPUT_PARAMS:
        for out in _paths(params.get(name)):
            if str(out) == "-":
                continue
            try:
                _check_output(name, out, inputs, params)
            except OSError as exc:
                raise OutputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return inputs


def refuse_special_file(path: Any) -> None:
    """A FIFO would block the read forever and /dev/zero never ends: inputs are regular files
    or folders (a ROS 2 bag)."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return                      # missing: the reader says so in its own words
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        kind = "a FIFO" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode) or \
            stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "a special file"
        raise InputError(f"{path}: is {kind}, not a regular file; refusing to read it")


def _check_output(name: str, out: Any, inputs: list[Any], params: dict[str, Any]) -> None:
    from ..io.atomic import check_not_input
    label = f"--{name.replace('_', '-')} {out}"
    check_not_input(out, label, inputs)
    if name in FOLDER_OUTPUTS:
        if (out.exists() or out.is_symlink()) and not out.is_dir():
            raise OutputError(f"{label}: exists and is not a folder")
    elif out.is_dir() and params.get("fmt") != "ros2":
        raise OutputError(f"{label}: is a folder; give a file name "
                          "(an output never replaces a folder)")


@contextlib.contextmanager
def guarded(params: dict[str, Any]) -> Iterator[None]:
    """Around a command: outputs checked against inputs first, inputs protected from being
    written, ``--strict`` reading, and numeric overflow in damaged data kept quiet (not a numpy
    warning on stderr)."""
    import numpy as np  # here, not at module top: --help/--version stay light

    from ..io.atomic import protect_inputs
    from ..io.damage import strict_reading
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        inputs = check_paths(params)
        with protect_inputs(inputs), strict_reading(bool(params.get("strict"))):
            yield


def error_of(exc: Exception) -> tuple[str, int]:
    """(one-line message, exit code) of an exception a command raised; internal errors name
    their type and point at TERRAINCTL_DEBUG."""
    if isinstance(exc, TerrainctlError):
        return str(exc), exc.exit_code
    if isinstance(exc, RecursionError):
        return "input nested too deeply to process", EXIT_INPUT
    if isinstance(exc, OSError):
        # The environment, not a bug: a file vanished, a device error, permissions.
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror or exc}", EXIT_INPUT
    detail = str(exc).splitlines()[0] if str(exc) else ""
    message = (f"internal error: {type(exc).__name__}: {detail} "
               "(set TERRAINCTL_DEBUG=1 for a traceback)")
    return message, EXIT_INTERNAL
