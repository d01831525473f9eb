"""The Typer applications every command module registers on (imported by main.py)."""

from __future__ import annotations

import typer

from .lazy import LazyGroup
from .naming import NamedGroup

app = typer.Typer(
    cls=LazyGroup,
    name="terrainctl",
    help="Turn ground-robot logs into physical knowledge of the terrain under the wheels.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

simulate_app = typer.Typer(
    cls=NamedGroup,
    help="Write simulated logs with a JSON truth sidecar. For tests and demos.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(simulate_app, name="simulate")
