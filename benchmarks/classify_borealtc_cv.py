"""BorealTC (../shared/data): leave-one-run-out AND leave-speed-out of the feature variants of
issue 14, through the same code as `train --cv` (terrainctl.classify.crossval). Leave-speed-out
splits the moving runs at their median speed and holds out each half; "same runs" is
leave-one-run-out restricted to those moving runs (the same-speed reference).

Run: /work/venv/bin/python benchmarks/classify_borealtc_cv.py [DATA_DIR] [NAME-SUBSTRING ...]
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

from terrainctl.classify.crossval import cross_validate
from terrainctl.classify.pipeline import TrainOptions, collect_features
from terrainctl.io import load_runs

IMU6 = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
PRO = ("motor_current_l", "motor_current_r", "wheel_speed_l", "wheel_speed_r")
SVM = TrainOptions(method="svm", segment_s=2.0, channels=IMU6, spacing_hz=2.0, stats_channels=PRO)
CONFIGS = [
    ("svm 2 s, 6 IMU log-PSD + current/wheel stats", SVM),
    ("svm, + motion features", replace(SVM, motion_features=True)),
    ("svm, spatial frequency", replace(SVM, frequency="spatial")),
    ("svm, spatial frequency + motion features", replace(SVM, frequency="spatial", motion_features=True)),
    ("svm 5 s, 6 IMU + stats", replace(SVM, segment_s=5.0)),
    ("svm 5 s, spatial + motion", replace(SVM, segment_s=5.0, frequency="spatial", motion_features=True)),
    ("vibration 5 s, 6 IMU", TrainOptions(method="vibration", segment_s=5.0, channels=IMU6, spacing_hz=2.0)),
    ("vibration 5 s, 6 IMU, spatial", TrainOptions(method="vibration", segment_s=5.0, channels=IMU6, spacing_hz=2.0,
                                                   frequency="spatial")),
    ("tic, pioneer3at model, 1 m", TrainOptions(method="tic", segment_m=1.0)),
    ("tic, husky model (identified), 1 m", TrainOptions(method="tic", segment_m=1.0, vehicle_model="husky")),
]


def _row(name, n, res) -> str:
    ev = res
    lso = res["leave_speed_out"]
    rec = " / ".join(f"{v['recall']:.0%}" for v in res["per_class"].values() if v["recall"] is not None)
    lso_txt = "-" if lso is None else (f"{lso['accuracy']:.1%} ({lso['balanced_accuracy']:.1%}) vs "
                                       f"{lso['same_runs_leave_one_run_out']['accuracy']:.1%}; all {lso['accuracy_all']:.1%}")
    sp = res["run_spread"]
    return (f"| {name} | {n} | {ev['accuracy']:.1%} ({ev['balanced_accuracy']:.1%}) | {rec} | "
            f"{sp['mean']:.2f} ± {sp['std']:.2f}, min {sp['min']:.2f} | {lso_txt} |")


def main() -> None:
    warnings.simplefilter("ignore")
    args = sys.argv[1:]
    root = Path(args.pop(0)) if args and Path(args[0]).is_dir() else \
        Path(os.environ.get("TERRAINCTL_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data/borealtc"
    runs = load_runs(sorted(p for p in root.glob("*/*.csv") if p.parent.name != "MIXED"))
    print("| variant | segments | LORO accuracy (balanced) | recall ASPHALT / FLOORING / ICE / SANDY_LOAM / SNOW "
          "| per-run accuracy | leave-speed-out (balanced) vs LORO on the same segments; all held-out segments |")
    print("|---|---|---|---|---|---|")
    for name, opts in CONFIGS:
        if args and not any(a in name for a in args):
            continue
        t0 = time.perf_counter()
        feats, skipped = collect_features(runs, replace(opts, label_from="dirname"))
        res = cross_validate(feats, replace(opts, label_from="dirname"))
        print(_row(name, res["n_segments"], res) + f" <!-- {len(feats)} runs, {len(skipped)} skipped, "
              f"{time.perf_counter() - t0:.0f} s -->", flush=True)


if __name__ == "__main__":
    main()
