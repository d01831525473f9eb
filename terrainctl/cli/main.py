"""Entry point: registers every command module on the app."""

from __future__ import annotations

from typing import Optional

import typer

from .. import __version__
from .app import app

# Command modules register themselves on import (order = order in --help).
from . import info as _info  # noqa: F401,E402
from . import export as _export  # noqa: F401,E402
from . import fit as _fit  # noqa: F401,E402
from . import simulate_testbed as _simulate_testbed  # noqa: F401,E402
from . import classify as _classify  # noqa: F401,E402
from . import simulate_vibration as _simulate_vibration  # noqa: F401,E402
from . import simulate_robot as _simulate_robot  # noqa: F401,E402
from . import report as _report  # noqa: F401,E402
from . import batch as _batch  # noqa: F401,E402
from . import diagnose as _diagnose  # noqa: F401,E402


def _version(value: bool) -> None:
    if value:
        typer.echo(f"terrainctl {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Optional[bool] = typer.Option(None, "--version", callback=_version, is_eager=True,
                                           help="Print the version and exit."),
) -> None:
    """Turn ground-robot logs into physical knowledge of the terrain under the wheels."""


def run() -> None:
    from .common import run_app
    run_app(app)
