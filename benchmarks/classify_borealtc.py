"""Leave-one-run-out accuracy of every classifier on the BorealTC subset (../shared/data).

Each run is held out in turn (whole runs, never chunks of a run on both sides), the model is
trained on the others, and the held-out run's segments are classified. Prints a Markdown table
(for docs/classify.md) and the confusion matrix of each configuration.

Run: /work/venv/bin/python benchmarks/classify_borealtc.py [DATA_DIR]
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

from terrainctl.classify.pipeline import TrainOptions, features_for, leave_one_run_out
from terrainctl.io import load_runs

IMU6 = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
PRO = ("motor_current_l", "motor_current_r", "wheel_speed_l", "wheel_speed_r")

CONFIGS = [
    ("vibration (Brooks-Iagnemma), accel_z, 1 s", TrainOptions(method="vibration", segment_s=1.0)),
    ("vibration, 6 IMU channels, 5 s", TrainOptions(method="vibration", segment_s=5.0, channels=IMU6, spacing_hz=2.0)),
    ("svm baseline, accel_z, 1 s", TrainOptions(method="svm", segment_s=1.0)),
    ("svm baseline, 6 IMU channels, 5 s", TrainOptions(method="svm", segment_s=5.0, channels=IMU6, spacing_hz=2.0)),
    ("svm, 6 IMU log-PSD + current/speed stats, 5 s",
     TrainOptions(method="svm", segment_s=5.0, channels=IMU6, spacing_hz=2.0, stats_channels=PRO)),
    ("tic (accel_z integrated, Pioneer model), 1 m", TrainOptions(method="tic", segment_m=1.0)),
    ("mcr logistic, 10 s windows", TrainOptions(method="mcr", mcr_window_s=10.0)),
    ("mcr rules, 10 s windows", TrainOptions(method="mcr", mcr_window_s=10.0, mcr_classifier="rules")),
]


def main() -> None:
    warnings.simplefilter("ignore")
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[2] / "shared/data/borealtc"
    paths = sorted(p for p in root.glob("*/*.csv") if p.parent.name != "MIXED")
    runs = load_runs(paths)
    print(f"{len(runs)} runs from {root}")
    rows = []
    for name, opts in CONFIGS:
        opts = replace(opts, label_from="dirname")
        t0 = time.perf_counter()
        try:
            feats = features_for(runs, opts)
        except Exception as exc:  # noqa: BLE001 - report and go on with the other methods
            print(f"{name}: skipped ({type(exc).__name__}: {exc})")
            continue
        for smooth in (None, 0.9):
            ev, _, _ = leave_one_run_out(feats, replace(opts, smooth=smooth))
            dt = time.perf_counter() - t0
            rows.append((name, smooth, ev))
            print(f"\n## {name}, smoothing {smooth}: accuracy {ev.accuracy:.3f}, unknown {ev.unknown_rate:.3f}, "
                  f"{ev.n} segments from {len(feats)} runs ({dt:.0f} s)")
            print(ev.table(), flush=True)
    print("\n| method | segments | LORO accuracy | unknown | with smoothing (p_stay 0.9) |")
    print("|---|---|---|---|---|")
    for i in range(0, len(rows), 2):
        (name, _, ev), (_, _, evs) = rows[i], rows[i + 1]
        print(f"| {name} | {ev.n} | {ev.accuracy:.1%} | {ev.unknown_rate:.1%} | {evs.accuracy:.1%} |")


if __name__ == "__main__":
    main()
