"""BorealTC (real Husky data): leave-one-run-out accuracy per method and of the SVM baseline.

Slow; skips when ../shared/data/borealtc is absent. Floors sit a few points below the accuracies
measured for docs/classify.md (chance over five terrains is 20 %)."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

from terrainctl.classify.pipeline import (TrainOptions, features_for, leave_one_run_out, nested_leave_one_run_out,
                                          svm_features_by_segment)
from terrainctl.io import load_runs

pytestmark = pytest.mark.slow

IMU6 = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
PRO = ("motor_current_l", "motor_current_r", "wheel_speed_l", "wheel_speed_r")
# Measured 0.898 accuracy, 0.826 balanced, 0.913 run-balanced (docs/classify.md).
NESTED_FLOORS = (0.87, 0.79, 0.88)


@pytest.fixture(scope="module")
def runs(borealtc_dir):
    paths = sorted(p for p in borealtc_dir.glob("*/*.csv") if p.parent.name != "MIXED")
    return load_runs(paths)


@pytest.mark.parametrize("name,opts,floor,floor_smoothed", [
    ("svm baseline", TrainOptions(method="svm", segment_s=5.0, channels=IMU6, spacing_hz=2.0), 0.72, 0.78),
    ("svm + stats", TrainOptions(method="svm", segment_s=5.0, channels=IMU6, spacing_hz=2.0, stats_channels=PRO), 0.78, 0.83),
    ("svm + stats, 2 s", TrainOptions(method="svm", segment_s=2.0, channels=IMU6, spacing_hz=2.0, stats_channels=PRO), 0.76, 0.86),
    ("vibration", TrainOptions(method="vibration", segment_s=5.0, channels=IMU6, spacing_hz=2.0), 0.45, 0.58),
    ("tic", TrainOptions(method="tic", segment_m=1.0), 0.40, 0.45),
])
def test_borealtc_leave_one_run_out(runs, name, opts, floor, floor_smoothed):
    warnings.simplefilter("ignore")
    opts = replace(opts, label_from="dirname")
    feats = features_for(runs, opts)
    assert len({f.y[0] for f in feats}) == 5
    ev, _, _ = leave_one_run_out(feats, opts)
    evs, _, _ = leave_one_run_out(feats, replace(opts, smooth=0.9))
    print(f"\n{name}: LORO accuracy {ev.accuracy:.3f} (unknown {ev.unknown_rate:.3f}), smoothed {evs.accuracy:.3f}")
    print(ev.table())
    assert ev.accuracy >= floor
    assert evs.accuracy >= floor_smoothed
    if opts.method == "vibration":
        # the voting returns fewer wrong labels than answers: most of its misses are "unknown"
        assert ev.unknown_rate > 0.1


def test_borealtc_mcr_windows(runs):
    pytest.importorskip("terrainctl.mcr.features")
    opts = TrainOptions(method="mcr", mcr_window_s=10.0, label_from="dirname")
    feats = features_for(runs, opts)
    ev, _, _ = leave_one_run_out(feats, opts)
    print(f"\nmcr: {ev.n} windows with turning, LORO accuracy {ev.accuracy:.3f}")
    assert ev.n >= 5 and ev.accuracy >= 0.5


def test_borealtc_nested_smoothing_choice(runs):
    """Nested leave-one-run-out with the smoothing chosen on the training runs only (2-s svm +
    stats segments, C 10). The full `--tune` grid (segment, C, P) is measured by
    benchmarks/classify_borealtc.py (about 18 minutes here); this one reruns the honest protocol
    with one ninth of the fits."""
    warnings.simplefilter("ignore")
    grid = {"segment_s": (2.0,), "svm_c": (10.0,), "smooth": (None, 0.8, 0.9, 0.95, 0.98)}
    opts = TrainOptions(method="svm", channels=IMU6, spacing_hz=2.0, stats_channels=PRO, label_from="dirname")
    ev, choices = nested_leave_one_run_out(svm_features_by_segment(runs, opts, grid), opts, grid)
    print(f"\nnested svm + stats 2 s: accuracy {ev.accuracy:.3f}, balanced {ev.balanced_accuracy:.3f}, "
          f"run-balanced {ev.run_balanced_accuracy:.3f}; choices {[c['smooth'] for c in choices]}")
    print(ev.table())
    assert len(choices) == 35
    assert ev.accuracy >= NESTED_FLOORS[0]
    assert ev.balanced_accuracy >= NESTED_FLOORS[1]
    assert ev.run_balanced_accuracy >= NESTED_FLOORS[2]


def test_borealtc_husky_model_reidentified(runs):
    """The built-in husky model is what identify_vehicle gives on these runs (docs/classify.md)."""
    from terrainctl.vibration.model import husky
    from terrainctl.vibration.sysid import identify_vehicle
    model, report = identify_vehicle(runs, 70.0, 0.555, 0.6, "husky")
    assert report["vertical"]["n_runs"] == 14
    for got, shipped in ((model.g1, husky().g1), (model.g3, husky().g3)):
        np.testing.assert_allclose(got.den, shipped.den, rtol=2e-3)
        np.testing.assert_allclose(got.num, shipped.num, rtol=2e-3)


def test_borealtc_leave_speed_out(runs):
    """svm 2 s + stats: leave-speed-out within 5 points of leave-one-run-out on the same
    segments (measured 77.0 % vs 79.0 %; 80.8 % LORO on all runs)."""
    from terrainctl.classify.crossval import cross_validate
    from terrainctl.classify.pipeline import collect_features
    opts = TrainOptions(method="svm", segment_s=2.0, channels=IMU6, spacing_hz=2.0, stats_channels=PRO,
                        label_from="dirname")
    feats, skipped = collect_features(runs, opts)
    res = cross_validate(feats, opts)
    lso = res["leave_speed_out"]
    print(f"\nLORO {res['accuracy']:.3f}, leave-speed-out {lso['accuracy']:.3f} vs "
          f"{lso['same_runs_leave_one_run_out']['accuracy']:.3f}, not scorable {lso['not_scorable']}")
    assert not skipped and res["accuracy"] >= 0.78
    assert lso["accuracy"] >= lso["same_runs_leave_one_run_out"]["accuracy"] - 0.05
    assert set(lso["not_scorable"]) == {"FLOORING"}  # every flooring run is in the slower half


def test_borealtc_nested_statistics_choice(runs):
    """The opt-in search over keeping or dropping the current/wheel statistics (tuning.
    SVM_STATS_CHOICE, here with the segment and C fixed at 2 s and 10), nested. Measured 0.872
    accuracy, 0.809 balanced, 0.884 run-balanced (docs/classify.md): below the 0.898 of keeping
    them always (test above), which is why it is not the default. Floors a few points below."""
    warnings.simplefilter("ignore")
    grid = {"segment_s": (2.0,), "svm_c": (10.0,), "smooth": (None, 0.8, 0.9, 0.95, 0.98), "stats": (True, False)}
    opts = TrainOptions(method="svm", channels=IMU6, spacing_hz=2.0, stats_channels=PRO, label_from="dirname")
    ev, choices = nested_leave_one_run_out(svm_features_by_segment(runs, opts, grid), opts, grid)
    dropped = sum(c["stats_channels"] == "none" for c in choices)
    print(f"\nnested stats choice: accuracy {ev.accuracy:.3f}, balanced {ev.balanced_accuracy:.3f}, "
          f"run-balanced {ev.run_balanced_accuracy:.3f}; statistics dropped in {dropped} of {len(choices)} folds")
    assert len(choices) == 35 and dropped >= 18
    assert ev.accuracy >= 0.84 and ev.balanced_accuracy >= 0.77 and ev.run_balanced_accuracy >= 0.85


def test_borealtc_nested_ensemble_as_shipped(runs):
    """`train --method ensemble --speed-correction --class-weight balanced --tune --cv` as
    shipped (the default grid: segment 2/3/5 s x smoothing, chosen in every fold by the one-SE
    rule on held-out log-probabilities), through run_train's calls. Measured 0.955 accuracy,
    0.953 balanced, lowest recall 0.89 (ASPHALT), FLOORING 0.99; leave-speed-out 0.971 vs
    0.920 on the same segments; 2 s chosen in all 35 folds (docs/classify.md, fourth pass; by
    accuracy after smoothing it was 0.895, FLOORING 0.21). Floors at the issue's targets: a run
    is 3-17 % of a terrain's segments, so one more run called wrong moves a recall by that
    much and the accuracy by 1-12 points; 327 s CPU (594 s wall at load 5-7)."""
    from terrainctl.classify import tuning
    from terrainctl.classify.crossval import cross_validate
    from terrainctl.classify.pipeline import train
    warnings.simplefilter("ignore")
    opts = TrainOptions(method="ensemble", channels=IMU6, spacing_hz=2.0, label_from="dirname",
                        class_weight="balanced", speed_correction=True, tune=True)
    cache = tuning.tuning_cache(runs, opts)
    _, feats, extra = train(runs, opts, cache=cache)
    assert extra["search"]["objective"] == tuning.ONE_SE_TEXT
    res = cross_validate(feats, opts, cache)
    lso = res["leave_speed_out"]
    recalls = {k: v["recall"] for k, v in res["per_class"].items()}
    print(f"\nnested ensemble as shipped: accuracy {res['accuracy']:.3f}, balanced {res['balanced_accuracy']:.3f}, "
          f"{recalls}; LSO {lso['accuracy']:.3f} vs {lso['same_runs_leave_one_run_out']['accuracy']:.3f}")
    assert len(res["fold_choices"]) == 35
    assert res["accuracy"] >= 0.92 and res["balanced_accuracy"] >= 0.90 and min(recalls.values()) >= 0.8
    assert lso["accuracy"] >= lso["same_runs_leave_one_run_out"]["accuracy"] - 0.05
