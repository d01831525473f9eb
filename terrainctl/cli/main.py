"""Entry point. Command modules are imported when their command runs (cli/lazy.py), so
`terrainctl --version`, `--help` and `info` do not pay for numpy/scipy/scikit-learn/matplotlib
imports they do not use. ``from terrainctl.cli.main import app`` (tests, batch) still gives the
app with every command registered."""

from __future__ import annotations

from typing import Any, Optional

import typer

from .. import __version__
from .app import app as _app
from .lazy import import_all


def _version(value: bool) -> None:
    if value:
        typer.echo(f"terrainctl {__version__}")
        raise typer.Exit(0)


@_app.callback()
def _root(
    version: Optional[bool] = typer.Option(None, "--version", callback=_version, is_eager=True,
                                           help="Print the version and exit."),
) -> None:
    """Turn ground-robot logs into physical knowledge of the terrain under the wheels."""


def __getattr__(name: str) -> Any:
    # PEP 562: `app` for importers that walk every command (tests, batch).
    if name == "app":
        import_all()
        return _app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def run() -> None:
    from .common import run_app
    run_app(_app)
