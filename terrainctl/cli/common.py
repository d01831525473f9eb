"""Shared CLI plumbing: error -> exit code mapping, JSON/human output, log loading."""

from __future__ import annotations

import functools
import json
import math
import os
import sys
from dataclasses import asdict, is_dataclass
from typing import Any, Callable

import numpy as np
import typer

from ..errors import EXIT_INTERNAL, TerrainctlError


def fail(message: str, code: int) -> None:
    typer.echo(f"terrainctl: error: {message}", err=True)
    raise typer.Exit(code)


def handle_errors(fn: Callable) -> Callable:
    """Turn library errors into one stderr line and their exit code; never a traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except TerrainctlError as exc:
            fail(str(exc), exc.exit_code)
        except KeyboardInterrupt:
            fail("interrupted", 130)
        except BrokenPipeError:
            # Downstream of a shell pipeline closed early (e.g. `| head`): not an error.
            try:
                sys.stdout = open(os.devnull, "w")
            finally:
                raise typer.Exit(0)
        except Exception as exc:  # noqa: BLE001 - the last line of defence
            if os.environ.get("TERRAINCTL_DEBUG"):
                raise
            detail = str(exc).splitlines()[0] if str(exc) else ""
            fail(f"internal error: {type(exc).__name__}: {detail} "
                 "(set TERRAINCTL_DEBUG=1 for a traceback)", EXIT_INTERNAL)

    return wrapper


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
    typer.echo(message, err=True)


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
