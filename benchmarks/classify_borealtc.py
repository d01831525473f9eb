"""Leave-one-run-out accuracy of every classifier on the BorealTC subset (../shared/data).

Each run is held out in turn (whole runs, never chunks of a run on both sides), the model is
trained on the others, and the held-out run's segments are classified. Prints a Markdown table
(for docs/classify.md) and the confusion matrix of each configuration. Beside accuracy over
segments it reports balanced accuracy (mean recall over terrains) and run-balanced accuracy (mean
over runs), so neither a majority terrain nor one long run carries the figure. The `--tune` row
is nested: each held-out run is classified by a model whose segment length, C and smoothing were
chosen by leave-one-run-out on the other runs only.

Run: /work/venv/bin/python benchmarks/classify_borealtc.py [DATA_DIR]
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

from collections import Counter

from terrainctl.classify.pipeline import (TrainOptions, features_for, leave_one_run_out, nested_leave_one_run_out,
                                          svm_features_by_segment)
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
    ("svm, 6 IMU log-PSD + current/speed stats, 2 s",
     TrainOptions(method="svm", segment_s=2.0, channels=IMU6, spacing_hz=2.0, stats_channels=PRO)),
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
            print(f"\n## {name}, smoothing {smooth}: accuracy {ev.accuracy:.3f}, balanced {ev.balanced_accuracy:.3f}, "
                  f"run-balanced {ev.run_balanced_accuracy:.3f}, unknown {ev.unknown_rate:.3f}, "
                  f"{ev.n} segments from {len(feats)} runs ({dt:.0f} s)")
            print(ev.table(), flush=True)
    tuned_row = nested_tuned(runs)
    print("\n| method | segments | LORO accuracy (balanced / run-balanced) | unknown | "
          "with smoothing P = 0.9 (balanced / run-balanced) |")
    print("|---|---|---|---|---|")
    for i in range(0, len(rows), 2):
        (name, _, ev), (_, _, evs) = rows[i], rows[i + 1]
        print(f"| {name} | {ev.n} | {_fmt(ev)} | {ev.unknown_rate:.1%} | {_fmt(evs)} |")
    name, ev = tuned_row
    print(f"| {name} | {ev.n} | | {ev.unknown_rate:.1%} | {_fmt(ev)} (smoothing as tuned) |")


def _fmt(ev) -> str:
    return f"{ev.accuracy:.1%} ({ev.balanced_accuracy:.1%} / {ev.run_balanced_accuracy:.1%})"


def nested_tuned(runs):
    opts = TrainOptions(method="svm", channels=IMU6, spacing_hz=2.0, stats_channels=PRO, label_from="dirname")
    t0 = time.perf_counter()
    by_segment = svm_features_by_segment(runs, opts)
    # How much of each terrain one run holds: a held-out run that carries most of its terrain
    # leaves the model few examples of it (FLOORING/00), which bounds any run-wise score.
    feats = by_segment[5.0]
    for terrain in sorted({f.y[0] for f in feats}):
        n = {f.run: f.n for f in feats if f.y[0] == terrain}
        top = max(n, key=n.get)
        print(f"{terrain}: {len(n)} runs, {sum(n.values())} 5-s segments, {top} holds {n[top] / sum(n.values()):.0%}")
    ev, choices = nested_leave_one_run_out(by_segment, opts)
    name = "svm + stats, `--tune` (segment, C, P chosen per outer fold on its training runs)"
    print(f"\n## {name}: accuracy {ev.accuracy:.3f}, balanced {ev.balanced_accuracy:.3f}, "
          f"run-balanced {ev.run_balanced_accuracy:.3f}, {ev.n} segments ({time.perf_counter() - t0:.0f} s)")
    print(ev.table())
    print("choices (segment_s, C, smooth):", dict(Counter((c["segment_s"], c["C"], c["smooth"]) for c in choices)))
    print("recall:", {k: round(v["recall"], 3) for k, v in ev.per_class.items() if v["recall"] is not None})
    return name, ev


if __name__ == "__main__":
    main()
