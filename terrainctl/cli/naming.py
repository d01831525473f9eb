"""How the commands read in --help and on the command line, in one place.

* Metavars are names (``LOG...``, ``FILE``, ``N``, ``M/S``), never Python types: the table below
  names every value an option takes, by its long flag; a flag that is not in the table gets a
  name from its type. The commands declare no metavar of their own.
* The command list of a group shows each command's first sentence whole; the first sentences
  are kept short enough to fit one line (tests/test_cli_help.py checks both).
* Renamed options: an old spelling keeps working, hidden from --help, for one release (until
  terrainctl 0.3), with a note on stderr.

``NamedGroup`` is the Typer group class of the app and of `simulate` (cli/app.py); it applies
all three when it hands a command to Click, so they hold in the console script, in tests through
CliRunner and in batch jobs alike.
"""

from __future__ import annotations

import sys
from typing import Any

from typer.core import TyperArgument, TyperGroup

# Value names by long flag; "command --flag" overrides where one flag means two things.
METAVARS: dict[str, str] = {
    "--profile": "PROFILE", "--msg-dir": "DIR", "--plot": "DIR", "--out-dir": "DIR",
    "--markdown": "DIR", "--output": "FILE", "--features": "FILE", "--save-calibration": "FILE",
    "--calibration": "FILE", "--classifier": "FILE", "--manifest": "FILE", "--table": "FILE",
    "--effects-file": "FILE", "--channels": "CHANNELS", "--stats-channels": "CHANNELS",
    "--rate": "HZ", "--spacing": "HZ", "--band": "LO,HI", "--model": "MODEL",
    "--analyses": "ANALYSIS", "--diagnose": "MODEL", "--method": "METHOD", "--theta-m": "FORM",
    "--c1": "X", "--c2": "X", "--ridge": "X", "--threshold": "X", "--sigma": "X", "--svm-c": "C", "--logistic-c": "C", "--class-weight": "KIND",
    "--shear-k": "M", "--wheel-radius": "M", "--wheel-width": "M", "--segment-m": "M",
    "--torque-constant": "N*M/A", "--current-offset": "A", "--slip-min": "SLIP",
    "--slip-max": "SLIP", "--side": "SIDE", "--known": "NAME=X,...", "--pressure-sinkage": "SOIL",
    "--soil": "SOIL", "--label-from": "SOURCE", "--segment": "S", "--window": "S",
    "fit --window": "N", "--p": "N", "--workers": "N", "--bootstrap": "B", "--replicates": "N",
    "--seed": "N", "--max-steps": "N", "--steps": "N", "--vehicle-model": "MODEL",
    "--mcr-classifier": "KIND", "--smooth": "P", "--with": "EFFECT", "--effect": "EFFECT",
    "--title": "TEXT", "--executor": "NAME", "--scheduler": "ADDRESS", "--load": "NEWTONS",
    "--duration": "S", "--speed": "M/S", "--sweep": "SHAPE", "--format": "FORMAT",
    "--terrain": "TERRAIN", "--left": "TERRAIN", "--right": "TERRAIN", "--robot": "ROBOT",
    "--amplitude": "DEG/S", "--mass": "KG", "--track": "M", "--wheelbase": "M", "--t0": "S", "--period-step": "S", "--period-min": "S", "--hold": "S",
}
ARGUMENTS: dict[str, str] = {"logs": "LOG", "command": "COMMAND"}
BY_TYPE: dict[str, str] = {"int": "N", "float": "X", "path": "PATH", "str": "TEXT"}

# command -> {old spelling: new spelling}; the old one is accepted until terrainctl 0.3.
RENAMED: dict[str, dict[str, str]] = {
    "classify": {"--model": "--classifier"},
    "report": {"--model": "--analyses", "-m": "--analyses"},
    "fit": {"--calibrate": "--save-calibration"},
}


class _NamedArgument(TyperArgument):
    """A positional argument shown by its name (``LOG...``) instead of ``logs... <list[Path]>``."""

    def _shown(self) -> str:
        return self.metavar + ("..." if self.nargs != 1 else "")

    def get_help_record(self, ctx: Any) -> tuple[str, str] | None:
        record = super().get_help_record(ctx)
        return None if record is None else (self._shown(), record[1])

    def get_usage_pieces(self, ctx: Any) -> list[str]:
        return [self._shown() if self.required else f"[{self._shown()}]"]


def _type_name(param: Any, ctx: Any) -> str:
    shown = (param.display_type(ctx) or "").strip("<>")
    return shown.removeprefix("list[").removesuffix("]").lower()


def name_parameters(command: Any, ctx: Any) -> None:
    """Give every parameter of ``command`` a metavar (idempotent)."""
    for param in command.params:
        if param.param_type_name == "argument":
            if not isinstance(param, _NamedArgument):
                param.metavar = param.metavar or ARGUMENTS.get(param.name, param.name.upper())
                param.__class__ = _NamedArgument
        elif not getattr(param, "is_flag", False) and param.metavar is None:
            flag = max(param.opts, key=len)
            param.metavar = (METAVARS.get(f"{command.name} {flag}") or METAVARS.get(flag)
                             or BY_TYPE.get(_type_name(param, ctx), "VALUE"))


def first_sentence(help_text: str | None) -> str:
    """The first sentence of the first paragraph, whole (Click would cut it with "...")."""
    para = " ".join((help_text or "").split("\n\n")[0].split())
    end = para.find(". ")
    return para if end < 0 else para[:end + 1]


def renamed_args(command: str, args: list[str]) -> list[str]:
    """``args`` with old option spellings of ``command`` replaced (a note on stderr for each)."""
    table = RENAMED.get(command, {})
    out: list[str] = []
    for i, arg in enumerate(args):
        if arg == "--":
            return out + args[i:]
        old, eq, value = arg.partition("=")
        new = table.get(old)
        if new is None:
            out.append(arg)
            continue
        sys.stderr.write(f"terrainctl: note: `{command} {old}` is now `{command} {new}`; "
                         "the old spelling works until terrainctl 0.3\n")
        out.append(new + eq + value)
    return out


class NamedGroup(TyperGroup):
    """Typer group that names metavars, shows whole one-liners and accepts renamed options."""

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        command = super().get_command(ctx, cmd_name)
        if command is not None:
            name_parameters(command, ctx)
            if command.short_help is None:
                command.short_help = first_sentence(command.help)
        return command

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:
        name, command, rest = super().resolve_command(ctx, args)
        return name, command, renamed_args(name or "", rest)
