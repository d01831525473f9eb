"""Issue 13 items 1, 2, 8 (output side), 10: outputs never delete a folder or replace an input;
temporaries stay within NAME_MAX and do not outlive the run; environment errors are exit 2."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from terrainctl.io import atomic
from terrainctl.io.atomic import NAME_MAX, atomic_path, remove_stale_temporaries

from .conftest import ROOT, digest, run


def _refused(res, *words: str) -> None:
    assert res.exit_code == 2, (res.exit_code, res.stderr)
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr
    line = res.stderr.strip().splitlines()[-1]
    assert line.startswith("terrainctl: error:"), line
    for w in words:
        assert w in line, line


# -- item 1: a folder at the target is never deleted -------------------------------------------
@pytest.mark.parametrize("fmt", ["csv", "mcap", "ros2"])
def test_simulate_onto_a_users_folder_is_refused(keep_folder, fmt):
    before = digest(keep_folder)
    res = run("simulate", "vfr", "-t", "grass", "-d", "4", "-f", fmt, "-o", keep_folder)
    _refused(res, "folder")
    assert digest(keep_folder) == before


def test_simulate_ros2_folder_of_another_kind_is_refused_even_with_force(keep_folder):
    res = run("simulate", "vfr", "-t", "grass", "-d", "4", "-f", "ros2", "-o", keep_folder, "--force")
    _refused(res, "did not write")
    assert (keep_folder / "notes.txt").read_text() == "keep\n"


def test_an_earlier_ros2_bag_is_replaced_only_with_force(tmp_path):
    bag = tmp_path / "bag"
    assert run("simulate", "vfr", "-t", "grass", "-d", "4", "-f", "ros2", "-o", bag).exit_code == 0
    first = digest(bag)
    res = run("simulate", "vfr", "-t", "grass", "-d", "4", "--seed", "1", "-f", "ros2", "-o", bag)
    _refused(res, "--force")
    assert digest(bag) == first
    res = run("simulate", "vfr", "-t", "grass", "-d", "4", "--seed", "1", "-f", "ros2", "-o", bag, "--force")
    assert res.exit_code == 0, res.stderr
    assert digest(bag) != first and (bag / "metadata.yaml").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "bag.meta.json", "bag.truth.json"]


def test_export_onto_a_parquet_dataset_folder_is_refused(robot_csv, tmp_path):
    ds = tmp_path / "dataset.parquet"
    ds.mkdir()
    (ds / "part-0.parquet").write_bytes(b"PAR1 data")
    for out in (ds, tmp_path / "."):
        _refused(run("export", robot_csv, "-o", out), "folder")
    assert (ds / "part-0.parquet").read_bytes() == b"PAR1 data"


def test_every_file_output_refuses_a_folder(robot_csv, testbed_csv, vibration_csv, keep_folder, tmp_path):
    before = digest(keep_folder)
    cases = [
        ["train", vibration_csv, "-m", "vibration", "--label-from", "sidecar", "-o", keep_folder],
        ["fit", robot_csv, "--model", "mcr", "--features", keep_folder],
        ["fit", testbed_csv, "--model", "drawbar", "--calibrate", keep_folder],
        ["batch", "info", robot_csv, "--table", keep_folder, "-j", "1"],
    ]
    html = tmp_path / "r.html"
    html.mkdir()
    (html / "x").write_text("y")
    cases.append(["report", robot_csv, "-o", html, "-m", "mcr"])
    for args in cases:
        _refused(run(*args), "folder")
    assert digest(keep_folder) == before and (html / "x").read_text() == "y"


def test_markdown_report_folder_replaced_only_with_force(robot_csv, tmp_path):
    md = tmp_path / "md"
    args = ["report", robot_csv, "-o", tmp_path / "r.html", "-m", "mcr", "--markdown", md]
    assert run(*args).exit_code == 0
    _refused(run(*args), "--force")
    assert run(*args, "--force").exit_code == 0
    assert (md / "report.md").is_file()


def test_atomic_path_never_removes_a_folder(keep_folder):
    with pytest.raises(atomic.OutputError):
        with atomic_path(keep_folder) as tmp:
            tmp.write_text("x")
    assert (keep_folder / "notes.txt").exists()


# -- item 2: an output never replaces an input ------------------------------------------------
def test_outputs_that_resolve_to_an_input_are_refused(robot_csv, testbed_csv, vibration_csv, tmp_path):
    link = tmp_path / "link.csv"
    link.symlink_to(robot_csv)
    hard = tmp_path / "hard.csv"
    os.link(robot_csv, hard)
    sums = {p: digest(p) for p in (robot_csv, testbed_csv, vibration_csv)}
    cases = [
        ["export", robot_csv, "-o", robot_csv],
        ["export", robot_csv, "-o", link],
        ["export", link, "-o", hard],
        ["train", vibration_csv, "-m", "vibration", "--label-from", "sidecar", "-o", vibration_csv],
        ["fit", robot_csv, "--model", "mcr", "--features", robot_csv],
        ["fit", testbed_csv, "--model", "drawbar", "--calibrate", testbed_csv],
    ]
    for args in cases:
        _refused(run(*args), "input")
    assert {p: digest(p) for p in sums} == sums


def test_a_logs_truth_sidecar_is_an_input(vibration_csv, tmp_path):
    side = vibration_csv.with_name(vibration_csv.name + ".truth.json")
    before = digest(side)
    res = run("train", vibration_csv, "-m", "vibration", "--label-from", "sidecar", "-o", side)
    _refused(res, "input")
    assert digest(side) == before


def test_derived_outputs_are_checked_too(robot_csv, tmp_path):
    """--features F also writes F.logs.csv beside it: that one may not be an input either."""
    other = tmp_path / "feat.logs.csv"
    other.write_bytes(robot_csv.read_bytes())
    before = digest(other)
    res = run("fit", robot_csv, other, "--model", "mcr", "--features", tmp_path / "feat.csv")
    _refused(res, "input")
    assert digest(other) == before


def test_batch_table_may_not_be_an_input(robot_csv, tmp_path):
    """batch --table resolving to an input log (a symlink named .parquet) is refused."""
    table = tmp_path / "t.parquet"
    table.symlink_to(robot_csv)
    before = digest(robot_csv)
    res = run("batch", "info", robot_csv, "--table", table, "-j", "1")
    _refused(res, "input")
    assert digest(robot_csv) == before


# -- item 8 (outputs): the environment is not a bug --------------------------------------------
def test_parent_path_is_a_file(robot_csv, tmp_path):
    _refused(run("export", robot_csv, "-o", robot_csv.parent / "in.csv" / "out.csv"), "is a file")
    _refused(run("fit", robot_csv, "--model", "mcr", "--plot", ROOT / "README.md"), "not a folder")


def test_long_names(robot_csv, tmp_path):
    name = "a" * 246 + ".csv"                         # 250 bytes: fine, and so is its temporary
    assert len(name.encode()) == 250
    res = run("export", robot_csv, "-o", tmp_path / name)
    assert res.exit_code == 0, res.stderr
    assert (tmp_path / name).is_file()
    _refused(run("export", robot_csv, "-o", tmp_path / ("b" * 300 + ".csv")), "too long")
    prefix = atomic._tmp_prefix(tmp_path / ("é" * 125 + ".csv"))
    assert len(os.fsencode(prefix)) + 8 <= NAME_MAX and prefix.isascii()


def test_non_utf8_names(robot_csv, tmp_path):
    src = Path(os.fsdecode(bytes(tmp_path) + b"/\xff\xfe.csv"))
    src.write_bytes(robot_csv.read_bytes())
    out = Path(os.fsdecode(bytes(tmp_path) + b"/\xff.parquet"))
    res = run("export", src, "-o", out)
    assert res.exit_code == 0, res.stderr
    assert out.is_file() and "\\xff" in res.stderr
    res = run("info", Path(os.fsdecode(bytes(tmp_path) + b"/\xfd.csv")), "--json")
    assert res.exit_code == 3 and json.loads(res.stdout)["kind"] == "input"


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_disk_full_read_only_permission(robot_csv, tmp_path, monkeypatch, err):
    import pandas as pd

    def broken(*_a, **_k):
        raise OSError(err, os.strerror(err))
    monkeypatch.setattr(pd.DataFrame, "to_csv", broken)
    out = tmp_path / "out.csv"
    _refused(run("export", robot_csv, "-o", out), "cannot write")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_real_read_only_folder(robot_csv, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _refused(run("export", robot_csv, "-o", ro / "x.csv"), "cannot write")
    finally:
        ro.chmod(0o755)


# -- item 10: temporaries -------------------------------------------------------------------
def test_stale_temporaries_of_the_same_target_are_removed(robot_csv, tmp_path):
    out = tmp_path / "out.csv"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = tmp_path / f".out.csv~tctmp-{dead}-abcd1234"
    stale.mkdir()
    (stale / "part.csv").write_text("half")
    alive = tmp_path / f".out.csv~tctmp-{os.getppid()}-abcd1234"   # a live process: kept
    alive.mkdir()
    other = tmp_path / f".other.csv~tctmp-{dead}-abcd1234"           # another target: kept
    other.mkdir()
    legacy = tmp_path / ".out.csv.k3j_x9q1"        # the earlier naming, an hour old: removed
    legacy.mkdir()
    (legacy / "part.csv").write_text("half")
    os.utime(legacy, (time.time() - 7200, time.time() - 7200))
    young = tmp_path / ".out.csv.abcdefgh"          # the earlier naming, fresh: kept
    young.mkdir()
    (young / "part.csv").write_text("half")
    assert run("export", robot_csv, "-o", out).exit_code == 0
    assert not stale.exists() and alive.exists() and other.exists()
    assert not legacy.exists() and young.exists()
    assert remove_stale_temporaries(tmp_path / "other.csv") == [other]


# A run under nohup inherits SIGHUP ignored, and the command rightly leaves an ignored signal
# alone; the writer starts from the default dispositions, as a command typed at a terminal does.
_SLOW_WRITER = """
import signal, sys, time
signal.signal(signal.SIGTERM, signal.SIG_DFL)
signal.signal(signal.SIGHUP, signal.SIG_DFL)
from pathlib import Path
import typer
from terrainctl.cli.common import handle_errors
from terrainctl.io.atomic import atomic_path

@handle_errors
def main():
    with atomic_path(Path(sys.argv[1])) as tmp:
        tmp.write_text("partial")
        print("writing", flush=True)
        time.sleep(60)

try:
    main()
except typer.Exit as exc:
    sys.exit(exc.exit_code)
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_removes_the_temporary(tmp_path, sig):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_WRITER, str(tmp_path / "out.csv")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline().strip() == "writing"
    assert any(p.name.startswith(".out.csv~tctmp-") for p in tmp_path.iterdir())
    t0 = time.monotonic()
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=20)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 128 + sig, err
    assert list(tmp_path.iterdir()) == []
    assert "terminated by SIG" in err and "Traceback" not in err
