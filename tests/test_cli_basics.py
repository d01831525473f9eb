"""Every command answers --help with a description; --version prints the package version."""

from __future__ import annotations

import typer.main
from typer.testing import CliRunner

from terrainctl import __version__
from terrainctl.cli.main import app

runner = CliRunner()


def _all_commands():
    root = typer.main.get_command(app)
    out = []
    for name, cmd in root.commands.items():
        sub = getattr(cmd, "commands", None)
        if sub:
            out.extend(((name, s), c) for s, c in sub.items())
        out.append(((name,), cmd))
    return out


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0
    assert r.stdout.strip() == f"terrainctl {__version__}"


def test_every_command_has_help():
    cmds = _all_commands()
    names = {c[0][0] for c in cmds}
    assert {"info", "export", "fit", "profiles"} <= names
    for path, cmd in cmds:
        assert (cmd.help or "").strip(), f"{' '.join(path)} has no help text"
        r = runner.invoke(app, [*path, "--help"])
        assert r.exit_code == 0, (path, r.output)
        assert "Usage" in r.output


def test_unknown_model_is_usage_error(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("t,gyro_z\n0,0\n0.1,0\n")
    r = runner.invoke(app, ["fit", str(p), "--model", "nonsense"])
    assert r.exit_code == 2
    assert "Traceback" not in r.output
