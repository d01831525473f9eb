"""The commands layer: each command is ``run_<name>(options) -> result``.

``options`` is a frozen dataclass of plain data (paths, numbers, strings, tuples) and the result
a dataclass with ``to_dict()`` (the JSON document ``--json`` prints) and whatever the text printer
needs; failures raise the project's errors (errors.py). The Typer commands (cli/) parse options
into the dataclass, call ``run_<name>`` and print; batch (batch/worker.py) calls the same
function through :func:`execute` and keeps the JSON. Modules here import the numerical stack
inside their functions, as cli/ did, so importing a command stays cheap. The `simulate`
commands stay in cli/: each is one call of simulate/ and one write of its log.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import MappingProxyType
from typing import Any

from .base import Notes, Result, error_of, guarded, json_text, option_fields

# command -> module of this package defining run_<command> ("-" spelt "_")
MODULES: MappingProxyType[str, str] = MappingProxyType({
    "info": "info", "profiles": "info", "export": "export", "fit": "fit", "train": "train",
    "classify": "classify", "identify-vehicle": "train", "report": "report",
    "diagnose": "diagnose", "effects": "diagnose"})

__all__ = ["MODULES", "Notes", "Result", "error_of", "execute", "guarded", "json_text", "option_fields",
           "runner"]


def runner(command: str) -> Callable[..., Any]:
    """``run_<command>`` of this layer (its module imported on first use)."""
    if command not in MODULES:
        raise KeyError(f"no command {command!r} in terrainctl.commands")
    mod = importlib.import_module(f"{__name__}.{MODULES[command]}")
    return getattr(mod, f"run_{command.replace('-', '_')}")


def execute(command: str, options: Any) -> Any:
    """Run a command as the CLI does, minus the printing: outputs checked against inputs,
    inputs protected, ``--strict`` applied (commands/base.py ``guarded``)."""
    run = runner(command)
    with guarded(option_fields(options)):
        return run(options)
