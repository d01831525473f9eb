"""Shared CLI plumbing: error -> exit code mapping, JSON/human output, log loading."""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import signal
import stat
import sys
import threading
import warnings
from dataclasses import asdict, is_dataclass
from typing import Any, Callable, Iterator

import typer

from ..errors import EXIT_INPUT, EXIT_INTERNAL, InputError, Interrupted, OutputError, TerrainctlError


# Keyword parameters of the commands that name input files/folders and outputs: every output
# is checked against every input before any work (and atomic_path re-checks derived outputs).
INPUT_PARAMS = ("logs", "classifier", "calibration", "model_path", "effects_file", "manifest")
OUTPUT_PARAMS = ("output", "features", "calibrate", "plot", "markdown", "table", "out_dir")
FOLDER_OUTPUTS = ("plot", "markdown", "out_dir")
ERROR_KINDS = {1: "internal", 2: "usage", 3: "input", 4: "channel_missing", 5: "not_enough_data"}


def _printable(text: str) -> str:
    """Undecodable bytes of file names (surrogate escapes) shown as \\xNN, never a crash."""
    return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


def fail(message: str, code: int, json_mode: bool = False, kind: str | None = None) -> None:
    """One line on stderr; with --json also ``{"error", "exit_code", "kind"}`` on stdout, so a
    pipeline (``| jq``) sees the failure."""
    message = _printable(message)
    typer.echo(f"terrainctl: error: {message}", err=True)
    if json_mode:
        doc = {"error": message, "exit_code": code,
               "kind": kind or ERROR_KINDS.get(code, "interrupted" if code > 128 else "error")}
        try:
            sys.stdout.write(json.dumps(doc) + "\n")
            sys.stdout.flush()
        except (BrokenPipeError, ValueError):
            pass
    raise typer.Exit(code)


def _paths(value: Any) -> list[Any]:
    items = value if isinstance(value, (list, tuple)) else [value]
    return [v for v in items if isinstance(v, os.PathLike)]


def _check_outputs(kwargs: dict[str, Any]) -> list[Any]:
    """The command's input paths; refuses, before any work, an output that resolves to one
    of them, a file output at a folder and a folder output at a file."""
    inputs = [p for name in INPUT_PARAMS for p in _paths(kwargs.get(name))]
    for p in inputs:
        _refuse_special_file(p)
    # A log's metadata file and truth sidecar are read with it (geometry; labels): inputs too.
    inputs += [side for p in _paths(kwargs.get("logs")) for suffix in (".meta.json", ".truth.json")
               if (side := type(p)(f"{p}{suffix}")).is_file()]
    for name in OUTPUT_PARAMS:
        for out in _paths(kwargs.get(name)):
            if str(out) == "-":
                continue
            try:
                _check_output(name, out, inputs, kwargs)
            except OSError as exc:
                raise OutputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return inputs


def _refuse_special_file(path: Any) -> None:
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


def _check_output(name: str, out: Any, inputs: list[Any], kwargs: dict[str, Any]) -> None:
    from ..io.atomic import check_not_input
    label = f"--{name.replace('_', '-')} {out}"
    check_not_input(out, label, inputs)
    if name in FOLDER_OUTPUTS:
        if (out.exists() or out.is_symlink()) and not out.is_dir():
            raise OutputError(f"{label}: exists and is not a folder")
    elif out.is_dir() and kwargs.get("fmt") != "ros2":
        raise OutputError(f"{label}: is a folder; give a file name "
                          "(an output never replaces a folder)")


@contextlib.contextmanager
def _terminating_signals() -> Iterator[bool]:
    """SIGTERM/SIGHUP raise Interrupted (so temporaries are removed on the way out), unless
    someone (a batch) already handles them; the previous handlers come back afterwards.
    Yields whether this call installed them (then this command owns the exit code)."""
    installed = {}
    if threading.current_thread() is threading.main_thread():
        def _raise(signum: int, _frame: Any) -> None:
            raise Interrupted(signum)
        for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            if sig is not None and signal.getsignal(sig) == signal.SIG_DFL:
                installed[sig] = signal.signal(sig, _raise)
    try:
        yield bool(installed)
    finally:
        for sig, old in installed.items():
            signal.signal(sig, old)


@contextlib.contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """Damaged-input warnings as one ``terrainctl: warning:`` line each (no source line);
    numeric overflow in damaged data is not a numpy warning on stderr (np.errstate)."""
    from ..io.damage import DamagedInputWarning
    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message: Any, category: type, *rest: Any, **kw: Any) -> None:
            if issubclass(category, DamagedInputWarning):
                typer.echo(_printable(f"terrainctl: warning: {message}"), err=True)
            else:
                shown(message, category, *rest, **kw)
        warnings.simplefilter("always", DamagedInputWarning)
        warnings.showwarning = show
        yield


def handle_errors(fn: Callable) -> Callable:
    """Turn library errors into one stderr line and their exit code; never a traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        json_mode = bool(kwargs.get("json_out"))
        owner = [False]
        try:
            import numpy as np  # here, not at module top: --help/--version stay light
            from ..io.atomic import protect_inputs
            from ..io.damage import strict_reading
            with _terminating_signals() as owner[0], _warnings_as_lines(), \
                    np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
                inputs = _check_outputs(kwargs)
                with protect_inputs(inputs), strict_reading(bool(kwargs.get("strict"))):
                    return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except Interrupted as exc:
            if not owner[0]:
                raise   # a batch running this command in-process stops as a whole
            fail(f"terminated by {exc}", exc.exit_code, json_mode, "interrupted")
        except TerrainctlError as exc:
            fail(str(exc), exc.exit_code, json_mode,
                 "output" if isinstance(exc, OutputError) else None)
        except KeyboardInterrupt:
            fail("interrupted", 130, json_mode, "interrupted")
        except BrokenPipeError:
            # Downstream of a shell pipeline closed early (e.g. `| head`): not an error.
            try:
                sys.stdout = open(os.devnull, "w")
            finally:
                raise typer.Exit(0)
        except RecursionError:
            fail("input nested too deeply to process", EXIT_INPUT, json_mode)
        except OSError as exc:
            # The environment, not a bug: a file vanished, a device error, permissions.
            where = f"{exc.filename}: " if exc.filename else ""
            fail(f"{where}{exc.strerror or exc}", EXIT_INPUT, json_mode)
        except Exception as exc:  # noqa: BLE001 - the last line of defence
            if os.environ.get("TERRAINCTL_DEBUG"):
                raise
            detail = str(exc).splitlines()[0] if str(exc) else ""
            fail(f"internal error: {type(exc).__name__}: {detail} "
                 "(set TERRAINCTL_DEBUG=1 for a traceback)", EXIT_INTERNAL, json_mode)

    return wrapper


def run_app(app: Any, args: list[str] | None = None) -> None:
    """The console entry point: as ``app()``, but a usage error caught by the option parser
    (before any command runs) also prints the JSON error object when ``--json`` was given."""
    import typer.main
    argv = sys.argv[1:] if args is None else list(args)
    command = typer.main.get_command(app)
    try:
        rv = command.main(argv, prog_name="terrainctl", standalone_mode=False)
    except Exception as exc:  # noqa: BLE001 - click's own errors, duck-typed (Typer vendors click)
        if type(exc).__name__ == "Abort":          # Ctrl-D at a prompt
            typer.echo("Aborted!", err=True)
            sys.exit(1)
        if not (hasattr(exc, "show") and isinstance(getattr(exc, "exit_code", None), int)):
            raise
        exc.show()
        if "--json" in argv:
            kind = "usage" if exc.exit_code == 2 else ERROR_KINDS.get(exc.exit_code, "error")
            sys.stdout.write(json.dumps({"error": _printable(exc.format_message()),
                                         "exit_code": exc.exit_code, "kind": kind}) + "\n")
        sys.exit(exc.exit_code)
    sys.exit(rv if isinstance(rv, int) else 0)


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


def emit_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


def info(message: str) -> None:
    """Human messages go to stderr so stdout stays machine-readable."""
    typer.echo(_printable(message), err=True)


def progress_enabled(json_mode: bool) -> bool:
    return (not json_mode) and sys.stderr.isatty()


def stdout_console():
    from rich.console import Console
    # Piped or redirected output has no terminal width; rich would assume 80 columns and cut
    # channel names and paths with an ellipsis. Files and pipes get a wide page (COLUMNS wins).
    width = None if sys.stdout.isatty() or "COLUMNS" in os.environ else 200
    return Console(file=sys.stdout, highlight=False, soft_wrap=True, width=width)


def make_table(*headers: str, title: str | None = None):
    """A rich table whose cells wrap instead of being cut short: a truncated channel name or
    path is worse than a taller table."""
    from rich.table import Table
    t = Table(*headers, title=title)
    for col in t.columns:
        col.overflow = "fold"
    return t


def stderr_console():
    from rich.console import Console
    return Console(file=sys.stderr, highlight=False, soft_wrap=True)


# Option declarations reused by many commands (one spelling, one help text).
PROFILE_OPT = typer.Option(None, "--profile", "-p", help="Profile name (see `terrainctl profiles`) or TOML file.")
MSG_DIR_OPT = typer.Option(None, "--msg-dir", help="Folder of .msg files for bags without embedded definitions.")
JSON_OPT = typer.Option(False, "--json", help="Print one JSON document on stdout.")
STRICT_OPT = typer.Option(False, "--strict", help="Refuse damaged input (bad MCAP chunk CRC, truncation, non-finite CSV cells, short rows, a cut-off last line; exit 3) instead of reading what is intact with a warning.")
