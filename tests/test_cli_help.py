"""--help reads as names, the command lists show whole one-liners, renamed options still work."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import typer.main
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.cli.naming import RENAMED, first_sentence, renamed_args

runner = CliRunner()
PY_TYPE = re.compile(r"<(str|int|float|bool|path|Path|choice|list\[[^\]]*\])>|list\[")


def _paths():
    root = typer.main.get_command(app)
    out = [()]
    for name, cmd in root.commands.items():
        out.append((name,))
        out += [(name, s) for s in getattr(cmd, "commands", {})]
    return out


@pytest.mark.parametrize("path", _paths(), ids=lambda p: " ".join(p) or "terrainctl")
def test_help_names_values_not_python_types(path):
    r = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "80"})
    assert r.exit_code == 0, r.output
    leaks = [line for line in r.output.splitlines() if PY_TYPE.search(line)]
    assert not leaks, leaks
    usage = r.output.splitlines()[0]
    assert "{" not in usage and "logs" not in usage, usage


@pytest.mark.parametrize("path", [(), ("simulate",)], ids=["terrainctl", "simulate"])
def test_command_list_shows_each_one_liner_whole_on_one_line(path):
    r = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "80"})
    section = r.output.split("Commands:\n", 1)[1]
    rows = [line for line in section.splitlines() if line.strip()]
    group = typer.main.get_command(app)
    for p in path:
        group = group.commands[p]
    assert len(rows) == len(group.commands), "a one-liner wrapped onto a second line:\n" + section
    for row in rows:
        name, text = row.split(None, 1)
        assert "..." not in text, row
        assert text == first_sentence(group.commands[name].help), row
        assert text.endswith("."), row


def test_first_sentence():
    assert first_sentence("Show it. More words here.\n\nDetail.") == "Show it."
    assert first_sentence("No full stop in it") == "No full stop in it"


def test_renamed_args_rewrites_only_that_commands_old_spellings(capsys):
    assert renamed_args("classify", ["a.csv", "--model", "m.json", "--", "--model"]) == \
        ["a.csv", "--classifier", "m.json", "--", "--model"]
    assert "--classifier" in capsys.readouterr().err
    assert renamed_args("report", ["-m=mcr"]) == ["--analyses=mcr"]
    assert renamed_args("fit", ["--model", "mcr"]) == ["--model", "mcr"]
    assert renamed_args("fit", ["--calibrate", "k.json"]) == ["--save-calibration", "k.json"]


def _declared_flags(help_text: str) -> set[str]:
    flags: set[str] = set()
    for line in help_text.split("Options:", 1)[1].splitlines():
        m = re.match(r"^  (-\w, )?(--[\w-]+)", line)
        if m:
            flags |= {m.group(2)} | ({m.group(1)[:2]} if m.group(1) else set())
    return flags


def test_old_spellings_are_hidden_from_help():
    for command, table in RENAMED.items():
        flags = _declared_flags(runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).output)
        for old, new in table.items():
            assert new in flags and old not in flags, (command, old, new, flags)


def test_report_old_model_option_still_selects_analyses(tmp_path):
    sample = Path(__file__).resolve().parents[1] / "sample_logs" / "vfr_grass.csv"
    r = runner.invoke(app, ["report", str(sample), "-o", str(tmp_path / "r.html"), "-m", "mcr", "--json"])
    assert r.exit_code == 0, r.output
    assert "now `report --analyses`" in r.stderr
    keys = [s["key"] for s in json.loads(r.stdout)["sections"]]
    assert "mcr" in keys and "soil" not in keys
