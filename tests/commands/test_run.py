"""The commands layer called directly: results equal the CLI's --json documents, errors are
the project's classes, and a batch job runs without the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from terrainctl import errors
from terrainctl.commands import error_of, execute, json_text
from terrainctl.commands.diagnose import DiagnoseOptions, run_diagnose
from terrainctl.commands.fit import FitOptions, run_fit
from terrainctl.commands.info import InfoOptions, run_info

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_logs" / "vfr_grass.csv"
runner = CliRunner()


def _cli_json(*args: str) -> dict:
    from terrainctl.cli.main import app
    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout)


def _small_log(tmp_path: Path) -> Path:
    from terrainctl.io import write_log
    from terrainctl.log import Log
    log = Log(channels={}, format="test", paths=[])
    log.add("gyro_z", [0.0, 0.01, 0.02], [0.1, 0.2, 0.3])
    p = tmp_path / "small.mcap"
    write_log(log, p, "mcap")
    return p


def test_run_info_is_the_cli_document(tmp_path):
    p = _small_log(tmp_path)
    res = run_info(InfoOptions(logs=(p,)))
    assert res.doc["channels"]["gyro_z"]["n"] == 3 and res.messages == []
    assert json.loads(json_text(res)) == _cli_json("info", str(p))


def test_run_fit_mcr_is_the_cli_document_and_says_what_it_wrote(tmp_path):
    feats = tmp_path / "f.csv"
    seen: list[str] = []
    res = run_fit(FitOptions(logs=(SAMPLE,), model="mcr", features=feats), say=seen.append)
    assert feats.is_file() and (tmp_path / "f.logs.csv").is_file()
    assert seen == res.messages and any(m.startswith("wrote per-segment features") for m in seen)
    assert res.mcr is not None and res.doc["side"] == "both"
    assert json.loads(json_text(res)) == _cli_json("fit", "--model", "mcr", str(SAMPLE))


@pytest.mark.parametrize("opts,kind,words", [
    (FitOptions(logs=(SAMPLE,), model="nope"), errors.UsageError, "--model must be one of"),
    (FitOptions(logs=(SAMPLE,), model="mcr", side="x"), errors.UsageError, "--side must be"),
    (FitOptions(logs=(SAMPLE,), model="mcr", known={"n": 0.8}), errors.UsageError, "--known"),
])
def test_run_fit_refuses_bad_options(opts, kind, words):
    with pytest.raises(kind, match=words):
        run_fit(opts)


def test_missing_log_is_an_input_error(tmp_path):
    with pytest.raises(errors.InputError) as info:
        run_info(InfoOptions(logs=(tmp_path / "none.csv",)))
    assert error_of(info.value)[1] == errors.EXIT_INPUT


def test_diagnose_without_logs_or_selftest_is_a_usage_error():
    with pytest.raises(errors.UsageError, match="give at least one log"):
        run_diagnose(DiagnoseOptions())
    with pytest.raises(errors.UsageError, match="--replicates"):
        run_diagnose(DiagnoseOptions(replicates=0, selftest=True))


def test_execute_refuses_an_output_onto_an_input(tmp_path):
    log = tmp_path / "vfr.csv"
    log.write_bytes(SAMPLE.read_bytes())
    before = log.read_bytes()
    with pytest.raises(errors.OutputError, match="is an input of this command"):
        execute("fit", FitOptions(logs=(log,), model="mcr", features=log))
    assert log.read_bytes() == before


@given(st.text(max_size=40), st.text(min_size=1, max_size=40))
def test_os_errors_are_input_errors_naming_the_file(filename, strerror):
    message, code = error_of(FileNotFoundError(2, strerror, filename))
    assert code == errors.EXIT_INPUT
    assert message == (f"{filename}: " if filename else "") + strerror


@given(st.sampled_from([errors.UsageError, errors.InputError, errors.OutputError,
                        errors.ChannelMissingError, errors.NotEnoughDataError,
                        errors.ModelFileError]), st.text(max_size=40))
def test_project_errors_keep_their_exit_code_and_text(cls, text):
    assert error_of(cls(text)) == (text, cls.exit_code)


def test_unexpected_errors_are_internal_and_one_line():
    message, code = error_of(ValueError("first\nsecond"))
    assert code == errors.EXIT_INTERNAL and "\n" not in message
    assert message.startswith("internal error: ValueError: first")


_NO_CLI = """
import json, sys
from pathlib import Path
from terrainctl.batch.plan import Job
from terrainctl.batch.worker import run_job
from terrainctl.commands.info import InfoOptions
log = sys.argv[1]
ok = Job(key="a", inputs=(log,), command="info", args=(), options=InfoOptions(logs=(Path(log),)))
bad = Job(key="b", inputs=(log,), command="info", args=(), refused=(2, "--x: no"))
recs = [run_job(ok), run_job(bad)]
print(json.dumps({"recs": recs, "cli": sorted(m for m in sys.modules
                                              if m.startswith(("terrainctl.cli", "typer", "click")))}))
"""


def test_a_batch_job_runs_without_the_cli(tmp_path):
    p = _small_log(tmp_path)
    out = subprocess.run([sys.executable, "-c", _NO_CLI, str(p)], capture_output=True, text=True,
                         timeout=120, check=True)
    doc = json.loads(out.stdout)
    assert doc["cli"] == []
    ok, bad = doc["recs"]
    assert ok["status"] == "ok" and ok["exit_code"] == 0
    assert ok["result"]["channels"]["gyro_z"]["n"] == 3
    assert (bad["status"], bad["exit_code"], bad["error"]) == ("failed", 2, "--x: no")
