"""Issue 13 items 3-6 and issue 16's batch table: resume keys, signals, dead workers, paths."""

from __future__ import annotations

import json
import os
import pty
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

import terrainctl
from terrainctl.batch import runner as batch_runner
from terrainctl.batch.plan import collect_inputs
from terrainctl.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_logs" / "vfr_grass.csv"
runner = CliRunner()
CLI = [sys.executable, "-c", "from terrainctl.cli.main import run; run()"]


def _ndjson(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def _status(res) -> dict[str, str]:
    return {r["log"]: r["status"] for r in _ndjson(res.stdout)}


# -- item 3: resume only for the same command line and the same inputs --------------------------
def test_changed_options_are_not_up_to_date(tmp_path):
    log = tmp_path / "vfr.csv"
    shutil.copy(SAMPLE, log)
    out = tmp_path / "out"
    base = ["batch", "fit", "--model", "mcr", str(log), "--out-dir", str(out), "-j", "1"]
    first = runner.invoke(app, base + ["--side", "both"])
    assert _status(first) == {"vfr": "ok"}, first.stderr
    assert _status(runner.invoke(app, base + ["--side", "both"])) == {"vfr": "skipped"}
    other = runner.invoke(app, base + ["--side", "l"])
    assert _status(other) == {"vfr": "ok"}
    rec = _ndjson(other.stdout)[0]
    assert rec["result"]["side"] == "l"
    assert json.loads((out / "vfr.fit.json").read_text())["side"] == "l"


def test_a_log_renamed_onto_an_old_name_is_redone(small_logs, tmp_path):
    out = tmp_path / "out"
    args = ["batch", "info", str(small_logs[0]), "--out-dir", str(out), "-j", "1"]
    first = _ndjson(runner.invoke(app, args).stdout)[0]
    old_mtime = os.stat(small_logs[0]).st_mtime_ns
    shorter = small_logs[0].read_text().splitlines()[:101]
    small_logs[0].write_text("\n".join(shorter) + "\n")
    os.utime(small_logs[0], ns=(old_mtime, old_mtime))     # same mtime, other content
    again = _ndjson(runner.invoke(app, args).stdout)[0]
    assert again["status"] == "ok"
    assert again["result"]["channels"]["gyro_z"]["n"] != first["result"]["channels"]["gyro_z"]["n"]


def test_a_new_tool_version_is_not_up_to_date(small_logs, tmp_path, monkeypatch):
    out = tmp_path / "out"
    args = ["batch", "info", str(small_logs[0]), "--out-dir", str(out), "-j", "1"]
    assert _status(runner.invoke(app, args)) == {"log00": "ok"}
    assert _status(runner.invoke(app, args)) == {"log00": "skipped"}
    monkeypatch.setattr(terrainctl, "__version__", terrainctl.__version__ + ".post1")
    assert _status(runner.invoke(app, args)) == {"log00": "ok"}


# -- item 4: signals stop the batch -------------------------------------------------------------
def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text().split()
        out |= {int(x) for x in text}
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


@pytest.mark.parametrize("sig,workers", [(signal.SIGINT, 2), (signal.SIGTERM, 2),
                                         (signal.SIGHUP, 2), (signal.SIGINT, 1)])
def test_signal_stops_the_batch(tmp_path, sig, workers):
    logs = tmp_path / "logs"
    logs.mkdir()
    for i in range(16):
        shutil.copy(SAMPLE, logs / f"log{i:02d}.csv")
    table = tmp_path / "t.parquet"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [*CLI, "batch", "fit", "--model", "mcr",
         str(logs / "*.csv"), "-j", str(workers), "--out-dir", str(tmp_path / "out"),
         "--table", str(table)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    first = proc.stdout.readline()              # one log finished: the batch is under way
    assert json.loads(first)["status"] == "ok"
    kids = _children(proc.pid)
    assert len(kids) == (workers if workers > 1 else 0)
    t0 = time.monotonic()
    proc.send_signal(sig)
    rest, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 15
    assert proc.returncode == 128 + sig, err
    done = [json.loads(first)] + _ndjson(rest)
    assert 1 <= len(done) < 16
    assert f"stopped by {signal.Signals(sig).name}" in err and "Traceback" not in err
    assert not any(_alive(k) for k in kids), "orphaned workers"
    df = pd.read_parquet(table)
    assert sorted(df["log"]) == sorted(r["log"] for r in done)
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert {f"{r['log']}.fit.json" for r in done} <= names
    assert not any("~tctmp-" in n for n in names)


# -- item 5: a dead worker is replaced, its log retried once -----------------------------------
def _killing_run_job(original, victim: str, marker: Path | None):
    """run_job that SIGKILLs its own worker on ``victim`` (always, or once when ``marker``)."""
    def run_job(job, force=False):
        if job.key == victim and (marker is None or not marker.exists()):
            if marker is not None:
                marker.write_text("killed once")
            os.kill(os.getpid(), signal.SIGKILL)
        return original(job, force)
    return run_job


def test_killed_worker_is_replaced_and_its_log_retried(small_logs, tmp_path, monkeypatch):
    more = [small_logs[0].parent / f"extra{i}.csv" for i in range(4)]
    for m in more:
        shutil.copy(small_logs[0], m)
    marker = tmp_path / "marker"
    monkeypatch.setattr(batch_runner, "run_job",
                        _killing_run_job(batch_runner.run_job, "log02", marker))
    res = runner.invoke(app, ["batch", "info", str(small_logs[0].parent / "*.csv"), "-j", "2"])
    assert res.exit_code == 0, res.stderr
    assert set(_status(res).values()) == {"ok"} and len(_status(res)) == 8
    assert "log02: the worker process running this log was killed by SIGKILL" in res.stderr
    assert "retrying this log once" in res.stderr


def test_a_log_that_kills_workers_is_reported(small_logs, monkeypatch):
    monkeypatch.setattr(batch_runner, "run_job",
                        _killing_run_job(batch_runner.run_job, "log01", None))
    res = runner.invoke(app, ["batch", "info", *map(str, small_logs), "-j", "2"])
    assert res.exit_code == 1
    recs = {r["log"]: r for r in _ndjson(res.stdout)}
    assert {k: r["status"] for k, r in recs.items()} == {
        "log00": "ok", "log01": "failed", "log02": "ok", "log03": "ok"}
    assert recs["log01"]["exit_code"] == 128 + 9
    assert "SIGKILL twice" in recs["log01"]["error"]


# -- item 6: paths ------------------------------------------------------------------------------
def test_literal_paths_are_not_globbed(small_logs, tmp_path):
    folder = small_logs[0].parent
    odd = folder / "log[1].csv"
    shutil.copy(small_logs[3], odd)
    found = collect_inputs([str(odd)])
    assert [[p.name for p in r] for r in found.runs] == [["log[1].csv"]]
    manifest = tmp_path / "m.txt"
    manifest.write_text(f"{odd}\n{folder / 'log0*.csv'}\n")
    found = collect_inputs([], manifest)
    assert [[p.name for p in r] for r in found.runs] == [["log[1].csv"]]
    assert found.unmatched == [str(folder / "log0*.csv")]
    found = collect_inputs([], None, [str(odd), str(folder / "log0?.csv")])
    assert [[p.name for p in r] for r in found.runs] == [["log[1].csv"]]
    # A command-line pattern that is not an existing path is still a glob.
    assert len(collect_inputs([str(folder / "log0*.csv")]).runs) == 4


def test_dash_names(small_logs, monkeypatch):
    folder = small_logs[0].parent
    shutil.copy(small_logs[0], folder / "-dash.csv")
    monkeypatch.chdir(folder)
    for args in (["./-dash.csv"], ["--", "-dash.csv"]):
        res = runner.invoke(app, ["batch", "info", "-j", "1", *args])
        assert res.exit_code == 0, res.stderr
        assert _status(res) == {"-dash": "ok"}


def test_fifo_is_skipped_not_read(small_logs):
    folder = small_logs[0].parent
    os.mkfifo(folder / "pipe.csv")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([*CLI, "batch", "info",
                           str(folder / "*.csv"), "-j", "1"],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert len(_ndjson(proc.stdout)) == 4
    assert "pipe.csv: a FIFO, not a log file; skipped" in proc.stderr
    proc = subprocess.run([*CLI, "info", str(folder / "pipe.csv")],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 3 and "FIFO" in proc.stderr


def test_non_ascii_names_are_kept(small_logs):
    folder = small_logs[0].parent
    for name in ("ログ.csv", "sol_é.csv", "grüne wiese.csv"):
        shutil.copy(small_logs[0], folder / name)
    res = runner.invoke(app, ["batch", "info", str(folder / "*.csv"), "-j", "1"])
    keys = set(_status(res))
    assert {"ログ", "sol_é", "grüne_wiese"} <= keys and "log" not in keys


# -- issue 16: a table on a terminal, NDJSON when piped or with --json ---------------------------
def test_terminal_gets_a_table(small_logs):
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="120")
    primary, secondary = pty.openpty()
    proc = subprocess.Popen([*CLI, "batch", "info",
                             *map(str, small_logs), "-j", "1"],
                            stdout=secondary, stderr=subprocess.PIPE, env=env)
    os.close(secondary)
    chunks = []
    while True:
        ready, _, _ = select.select([primary], [], [], 60)
        if not ready:
            break
        try:
            data = os.read(primary, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=60)
    os.close(primary)
    text = b"".join(chunks).decode()
    assert proc.returncode == 0
    rows = [ln for ln in text.splitlines() if "log0" in ln]
    assert len(rows) == 4 and all(" ok " in ln for ln in rows), text
    assert "{" not in text
    res = runner.invoke(app, ["batch", "info", str(small_logs[0]), "-j", "1", "--json"])
    assert _ndjson(res.stdout)[0]["status"] == "ok"
