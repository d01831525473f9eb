"""`terrainctl batch`: failures are isolated, exit code counts them, resumable, NDJSON, Parquet."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from terrainctl.batch import exit_code_for, plan_jobs
from terrainctl.batch.plan import collect_inputs, run_key
from terrainctl.cli.main import app

runner = CliRunner()


def _ndjson(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def _bad_logs(folder: Path) -> list[Path]:
    a = folder / "bad_a.csv"
    a.write_text("alpha,beta\n1,2\n")
    b = folder / "bad_b.csv"
    b.write_text("")
    return [a, b]


def test_failing_logs_do_not_stop_the_rest(small_logs, tmp_path):
    bad = _bad_logs(small_logs[0].parent)
    res = runner.invoke(app, ["batch", "info", str(small_logs[0].parent / "*.csv"), "-j", "1"])
    recs = _ndjson(res.stdout)
    assert res.exit_code == 2, res.stderr  # two logs failed
    assert len(recs) == len(small_logs) + len(bad)
    by_status = {r["log"]: r["status"] for r in recs}
    assert sorted(k for k, v in by_status.items() if v == "failed") == ["bad_a", "bad_b"]
    failed = [r for r in recs if r["status"] == "failed"]
    assert all(r["exit_code"] == 3 and "bad_" in r["error"] for r in failed)
    ok = [r for r in recs if r["status"] == "ok"]
    assert all(r["result"]["channels"]["gyro_z"]["n"] == 400 for r in ok)
    assert "Traceback" not in res.stderr
    assert "2 failed" in res.stderr


def test_exit_code_is_capped():
    assert exit_code_for(0) == 0
    assert exit_code_for(7) == 7
    assert exit_code_for(400) == 125


def test_resume_skips_up_to_date_outputs(small_logs, tmp_path):
    out = tmp_path / "out"
    args = ["batch", "info", *map(str, small_logs), "--out-dir", str(out), "-j", "1"]
    first = _ndjson(runner.invoke(app, args).stdout)
    assert {r["status"] for r in first} == {"ok"}
    # Each result has its resume key beside it, hidden (issue 13 item 3).
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == \
        [f"log{i:02d}.info.json" for i in range(4)]
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == \
        [f".log{i:02d}.info.key" for i in range(4)]
    second = _ndjson(runner.invoke(app, args).stdout)
    assert {r["status"] for r in second} == {"skipped"}
    # A skipped log still reports its earlier result, so the table stays complete.
    assert second[0]["result"] == first[0]["result"]
    # An input newer than its output is redone; the others stay skipped.
    later = os.stat(out / "log01.info.json").st_mtime + 5
    os.utime(small_logs[1], (later, later))
    third = {r["log"]: r["status"] for r in _ndjson(runner.invoke(app, args).stdout)}
    assert third == {"log00": "skipped", "log01": "ok", "log02": "skipped", "log03": "skipped"}
    forced = _ndjson(runner.invoke(app, args + ["--force"]).stdout)
    assert {r["status"] for r in forced} == {"ok"}


def test_parquet_table_one_row_per_log(small_logs, tmp_path):
    _bad_logs(small_logs[0].parent)
    table = tmp_path / "all.parquet"
    res = runner.invoke(app, ["batch", "info", str(small_logs[0].parent / "*.csv"), "-j", "2",
                              "--table", str(table)])
    assert res.exit_code == 2
    df = pd.read_parquet(table)
    assert len(df) == 6 and df["log"].is_unique
    assert set(df["status"]) == {"ok", "failed"}
    ok = df[df["status"] == "ok"]
    assert (ok["result.channels.gyro_z.n"] == 400).all()
    assert (ok["result.duration_s"].between(3.98, 3.999)).all()
    full = json.loads(ok["result_json"].iloc[0])
    assert full["format"] == "csv"


def test_manifest_and_stdin(small_logs, tmp_path):
    manifest = tmp_path / "logs.txt"
    manifest.write_text("# two logs\n" + f"{small_logs[0]}\n\n{small_logs[2]}\n")
    res = runner.invoke(app, ["batch", "info", "--manifest", str(manifest), "-j", "1"])
    assert res.exit_code == 0
    assert sorted(r["log"] for r in _ndjson(res.stdout)) == ["log00", "log02"]
    res = runner.invoke(app, ["batch", "info", "-", "-j", "1"],
                        input="\n".join(map(str, small_logs[1:3])) + "\n")
    assert res.exit_code == 0
    assert sorted(r["log"] for r in _ndjson(res.stdout)) == ["log01", "log02"]


def test_no_inputs_is_a_usage_error(tmp_path):
    res = runner.invoke(app, ["batch", "info", str(tmp_path / "none*.csv")])
    assert res.exit_code == 2
    assert "matched no file" in res.stderr and res.stdout == ""


def test_unknown_command_and_option(small_logs):
    res = runner.invoke(app, ["batch", "frobnicate", str(small_logs[0])])
    assert res.exit_code == 2
    res = runner.invoke(app, ["batch", "info", "--no-such-option", str(small_logs[0])])
    assert res.exit_code == 2 and "no such option" in res.stderr


def test_passthrough_options_with_values_are_not_inputs(small_logs, tmp_path):
    res = runner.invoke(app, ["batch", "info", "--profile", "canonical-csv", str(small_logs[0]),
                              "-j", "1"])
    recs = _ndjson(res.stdout)
    assert res.exit_code == 0, res.stderr
    assert [r["log"] for r in recs] == ["log00"]
    assert recs[0]["result"]["profile"] == "canonical-csv"


def test_csv_runs_are_grouped(tmp_path, make_log):
    d = tmp_path / "husky"
    d.mkdir()
    for name in ("imu_03.csv", "pro_03.csv", "imu_04.csv", "pro_04.csv"):
        make_log(d / name, parts=(name[:3],))
    found = collect_inputs([str(d / "*.csv")])
    assert [[p.name for p in r] for r in found.runs] == [["imu_03.csv", "pro_03.csv"],
                                                          ["imu_04.csv", "pro_04.csv"]]
    jobs = plan_jobs(found.runs, "info", [], None)
    assert [j.key for j in jobs] == ["run_03", "run_04"]
    assert run_key([d / "imu_03.csv"], tmp_path) == "husky__imu_03"


def test_batch_report_writes_one_html_per_log(small_logs, tmp_path):
    out = tmp_path / "reports"
    res = runner.invoke(app, ["batch", "report", *map(str, small_logs[:2]), "--out-dir", str(out),
                              "-j", "1", "--model", "mcr"])
    assert res.exit_code == 0, res.stderr
    recs = _ndjson(res.stdout)
    assert [r["status"] for r in recs] == ["ok", "ok"]
    for r in recs:
        html = Path(r["output"]).read_text()
        assert html.startswith("<!DOCTYPE html>") and "data:image/png;base64," in html
        assert r["result"]["output"] == r["output"]


def test_report_without_out_dir_is_refused(small_logs):
    res = runner.invoke(app, ["batch", "report", str(small_logs[0])])
    assert res.exit_code == 2 and "--out-dir" in res.stderr


def test_dask_local_cluster(small_logs, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        _bad_logs(small_logs[0].parent)
        table = tmp_path / "dask.parquet"
        res = runner.invoke(app, ["batch", "info", str(small_logs[0].parent / "*.csv"),
                                  "--executor", "dask", "--scheduler", cluster.scheduler_address,
                                  "--table", str(table)])
    recs = _ndjson(res.stdout)
    assert res.exit_code == 2, res.stderr
    assert len(recs) == 6
    assert sum(r["status"] == "ok" for r in recs) == 4
    assert len(pd.read_parquet(table)) == 6


def test_scheduler_without_dask_is_refused(small_logs):
    res = runner.invoke(app, ["batch", "info", str(small_logs[0]), "--scheduler", "tcp://x:1"])
    assert res.exit_code == 2


def test_log_placeholder_in_option_values(small_logs):
    from terrainctl.batch.plan import Job
    job = Job(key="site__log07", inputs=("a.csv",), command="fit",
              args=("--model", "mcr", "--plot", "plots/{log}"))
    assert job.argv() == ["fit", "a.csv", "--model", "mcr", "--plot", "plots/site__log07", "--json"]


@pytest.mark.slow
def test_dask_scheduler_local_with_worker_processes(small_logs):
    pytest.importorskip("distributed")
    res = runner.invoke(app, ["batch", "info", *map(str, small_logs), "--executor", "dask",
                              "--scheduler", "local", "-j", "2"])
    assert res.exit_code == 0, res.stderr
    recs = _ndjson(res.stdout)
    assert sorted(r["log"] for r in recs) == ["log00", "log01", "log02", "log03"]
    assert {r["status"] for r in recs} == {"ok"}
