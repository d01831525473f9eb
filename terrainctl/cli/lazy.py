"""Commands imported when they run, so `terrainctl --version`, `--help` and `info` start fast.

The root Typer app is built with ``LazyGroup``: it lists every command of ``COMMAND_MODULES``
but imports a command's module (numpy, scipy, scikit-learn, matplotlib behind it) only when
that command is looked up to run or to print its own help. The root ``--help`` reads the
one-line help of commands not yet imported from their source (``ast``, no import): the same
text Typer would show (tests/test_startup.py compares both).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from types import MappingProxyType
from typing import Any

import typer.main
from typer.core import TyperCommand

from .naming import NamedGroup, first_sentence

# command -> the cli modules that register it (order = order in --help)
COMMAND_MODULES: MappingProxyType[str, tuple[str, ...]] = MappingProxyType({
    "info": ("info",), "profiles": ("info",), "export": ("export",), "fit": ("fit",),
    "train": ("classify",), "classify": ("classify",),
    "identify-vehicle": ("classify",), "report": ("report",),
    "batch": ("batch",), "diagnose": ("diagnose",), "effects": ("diagnose",),
    "simulate": ("simulate_testbed", "simulate_vibration", "simulate_robot"),
})


def import_modules(mods: tuple[str, ...]) -> bool:
    """Import cli modules (they register their commands); True if any was new."""
    new = False
    for m in mods:
        name = f"{__package__}.{m}"
        if name not in sys.modules:
            importlib.import_module(name)
            new = True
    return new


def import_all() -> None:
    for mods in COMMAND_MODULES.values():
        import_modules(mods)


def _doc_from_source(module: str, command: str) -> str:
    """The help of ``@app.command(command)`` in ``module``'s source: its ``help=`` text, else
    the function's docstring (what Typer uses)."""
    import ast
    import inspect
    spec = importlib.util.find_spec(f"{__package__}.{module}")
    if spec is None or spec.origin is None:
        return ""
    with open(spec.origin, encoding="utf-8") as f:
        tree = ast.parse(f.read())
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef):
            continue
        for dec in node.decorator_list:
            if (isinstance(dec, ast.Call) and isinstance(dec.func, ast.Attribute)
                    and dec.func.attr == "command" and dec.args
                    and isinstance(dec.args[0], ast.Constant) and dec.args[0].value == command):
                for kw in dec.keywords:
                    if kw.arg == "help" and isinstance(kw.value, ast.Constant):
                        return inspect.cleandoc(str(kw.value.value))
                return ast.get_docstring(node) or ""
    return ""


class LazyGroup(NamedGroup):
    """The root group: every command listed, each imported on first use (and named as
    ``NamedGroup`` names them: metavars, whole one-liners, renamed options)."""

    def list_commands(self, ctx: Any) -> list[str]:
        return list(dict.fromkeys([*COMMAND_MODULES, *super().list_commands(ctx)]))

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        mods = COMMAND_MODULES.get(cmd_name)
        if mods and (import_modules(mods) or cmd_name not in self.commands):
            from .app import app
            fresh = typer.main.get_group(app).commands.get(cmd_name)
            if fresh is not None:
                self.commands[cmd_name] = fresh
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        names = self.list_commands(ctx)
        limit = formatter.width - 6 - max((len(n) for n in names), default=0)
        rows = []
        for name in names:
            cmd = self.commands.get(name)
            if cmd is None:
                mods = COMMAND_MODULES[name]
                cmd = TyperCommand(name, help=_doc_from_source(mods[0], name))
            if getattr(cmd, "hidden", False):
                continue
            if cmd.short_help is None:
                cmd.short_help = first_sentence(cmd.help)
            rows.append((name, cmd.get_short_help_str(limit)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)
