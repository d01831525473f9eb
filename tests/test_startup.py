"""Start-up (issue 12 item 10): --version / --help import no numerical stack, `info` imports no
pandas/scipy/matplotlib/scikit-learn, and the lazily built root --help equals the full one."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("numpy", "pandas", "scipy", "matplotlib", "sklearn", "numba")
PROBE = """
import json, sys
sys.argv = ["terrainctl", *json.loads(sys.argv[1])]
from terrainctl.cli.main import run
try:
    run()
except SystemExit:
    pass
sys.stderr.write("\\nMODULES " + json.dumps(sorted(m.split(".")[0] for m in sys.modules)))
"""


def _modules(args: list[str]) -> set[str]:
    r = subprocess.run([sys.executable, "-c", PROBE, json.dumps(args)], capture_output=True,
                       text=True, timeout=120)
    return set(json.loads(r.stderr.rsplit("MODULES ", 1)[1]))


@pytest.mark.parametrize("args", [["--version"], ["--help"], []])
def test_version_and_help_import_nothing_heavy(args):
    assert not _modules(args) & set(HEAVY)


def test_info_imports_only_what_reading_needs(tmp_path):
    from terrainctl.io import write_log
    from terrainctl.log import Log
    log = Log(channels={}, format="test", paths=[])
    log.add("gyro_z", [0.0, 0.01, 0.02], [0.1, 0.2, 0.3])
    p = tmp_path / "small.mcap"
    write_log(log, p, "mcap")
    mods = _modules(["info", "--json", str(p)])
    assert "numpy" in mods
    assert not mods & {"pandas", "scipy", "matplotlib", "sklearn", "numba"}


def test_lazy_root_help_equals_the_fully_imported_help():
    code = ("import sys\nfrom typer.testing import CliRunner\nimport terrainctl.cli.main as m\nimport terrainctl.cli.lazy as lazy\n"
            "{pre}\nsys.stdout.write(CliRunner().invoke(m._app, ['--help']).stdout)\n")
    outs = [subprocess.run([sys.executable, "-c", code.format(pre=pre)], capture_output=True,
                           text=True, timeout=120, check=True).stdout
            for pre in ("", "lazy.import_all()")]
    assert "info" in outs[0] and "simulate" in outs[0]
    assert outs[0] == outs[1]
