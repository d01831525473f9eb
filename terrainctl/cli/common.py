"""Shared CLI plumbing: error -> exit code mapping, JSON/human output, log loading."""

from __future__ import annotations

import contextlib
import functools
import json
import os
import signal
import sys
import threading
import warnings
from typing import Any, Callable, Iterator

import typer

from ..errors import Interrupted, OutputError, TerrainctlError

ERROR_KINDS = {1: "internal", 2: "usage", 3: "input", 4: "channel_missing", 5: "not_enough_data"}


def _printable(text: str) -> str:
    from ..commands.base import printable
    return printable(text)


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
    """Turn library errors into one stderr line and their exit code; never a traceback. The
    checks and guards around the command are the commands layer's (commands/base.py)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        json_mode = bool(kwargs.get("json_out"))
        owner = [False]
        try:
            from ..commands.base import guarded
            with _terminating_signals() as owner[0], _warnings_as_lines(), guarded(kwargs):
                return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except Interrupted as exc:
            if not owner[0]:
                raise   # whoever installed the signal handlers stops as a whole
            fail(f"terminated by {exc}", exc.exit_code, json_mode, "interrupted")
        except KeyboardInterrupt:
            fail("interrupted", 130, json_mode, "interrupted")
        except BrokenPipeError:
            # Downstream of a shell pipeline closed early (e.g. `| head`): not an error.
            try:
                sys.stdout = open(os.devnull, "w")
            finally:
                raise typer.Exit(0)
        except Exception as exc:  # noqa: BLE001 - the last line of defence
            from ..commands.base import error_of
            if os.environ.get("TERRAINCTL_DEBUG") and not isinstance(
                    exc, (TerrainctlError, RecursionError, OSError)):
                raise
            message, code = error_of(exc)
            fail(message, code, json_mode, "output" if isinstance(exc, OutputError) else None)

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
    """Plain JSON types; NaN/inf become null (commands/base.py)."""
    from ..commands.base import to_jsonable as plain
    return plain(obj)


def emit_json(obj: Any) -> None:
    from ..commands.base import json_text
    sys.stdout.write(json_text(obj))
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
