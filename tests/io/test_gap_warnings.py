"""Gap warnings: one per gap (not one per channel), none where the pause separates runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from terrainctl.io import load_log
from terrainctl.io.summary import MAX_GAP_LINES, gap_warnings
from terrainctl.log import Channel, Log, count_runs, run_labels

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def _log(gap_at: list[float], run_changes: bool, extra_slow: bool = False) -> Log:
    t = np.arange(0.0, 100.0, 0.1)
    for g in gap_at:
        t = t[(t < g) | (t >= g + 5.0)]
    run = np.array([f"run{int(x // 50) + 1:02d}" if run_changes else "run01" for x in t], dtype=object)
    chans = {n: Channel(n, "A", t, np.ones(t.size)) for n in ("motor_current", "wheel_torque", "sinkage")}
    chans["run"] = Channel("run", "", t, run)
    if extra_slow:   # a 2 Hz channel sees the same pause at other stamps
        ts = t[::5]
        chans["motor_temperature"] = Channel("motor_temperature", "degC", ts, np.ones(ts.size))
    return Log(channels=chans, format="csv", paths=["x.csv"])


def test_a_pause_shared_by_every_channel_is_one_warning():
    w = gap_warnings(_log([20.0], run_changes=False, extra_slow=True))
    assert len(w) == 1, w
    # the 2 Hz channel last sampled at 19.5 s and again at 25.0 s: the longest view of the pause
    assert "gap of 5.5 s" in w[0] and "t = 19.5 s" in w[0] and "all 5 channels" in w[0]


def test_the_pause_between_two_runs_is_no_warning():
    assert gap_warnings(_log([49.95], run_changes=True)) == []
    w = gap_warnings(_log([20.0, 49.95], run_changes=True))
    assert len(w) == 1 and "t = 19.9 s" in w[0]


def test_a_gap_in_one_channel_names_it():
    log = _log([], run_changes=False)
    c = log.channels["sinkage"]
    keep = (c.t < 30) | (c.t > 33)
    log.channels["sinkage"] = Channel("sinkage", "m", c.t[keep], c.v[keep])
    w = gap_warnings(log)
    assert len(w) == 1 and "(sinkage; not interpolated)" in w[0]


def test_many_gaps_end_in_one_summary_line():
    w = gap_warnings(_log([5.0 + 11 * k for k in range(8)], run_changes=False))
    assert len(w) == MAX_GAP_LINES + 1
    assert w[-1].startswith(f"{8 - MAX_GAP_LINES} more gap(s)")


def test_testbed_sample_has_no_gap_warning_and_counts_eight_runs():
    log = load_log([SAMPLES / "testbed_dry_sand.csv"])
    assert gap_warnings(log) == []
    assert len(run_labels(log)) == 8 and count_runs([log, log]) == 16
