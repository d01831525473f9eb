"""BorealTC (../shared/data): leave-one-run-out AND leave-speed-out of the feature variants of
issue 14, through the same code as `train --cv` (terrainctl.classify.crossval). Leave-speed-out
splits the moving runs at their median speed and holds out each half; "same runs" is
leave-one-run-out restricted to those moving runs (the same-speed reference).

With --timing: training time on all shared runs (no --tune) and the time to classify one segment
from raw samples (TrainedModel.classify_window, best of repeated batches).

With --nested METHOD (svm, logistic or ensemble): the third pass's nested leave-one-run-out and
leave-speed-out at 2-s segments, class-weighted, the search over smoothing (off, P 0.8-0.98, one
terrain per run), C 0.01/0.1/1 for logistic and the speed correction on/off for svm.

With --nested-stats: nested leave-one-run-out of `svm --tune` over tuning.SVM_STATS_CHOICE
(segment, C, P and keeping or dropping the current/wheel statistics; 90 candidates, over an hour
on the shared machine), with the choice of each outer fold.

Run: /work/venv/bin/python benchmarks/classify_borealtc_cv.py [DATA_DIR] [--timing | --nested-stats | --nested METHOD]
[NAME-SUBSTRING ...]
"""

from __future__ import annotations

import os
import sys
import time
import timeit
import warnings
from dataclasses import replace
from pathlib import Path

from terrainctl.classify.crossval import cross_validate
from terrainctl.classify.pipeline import TrainOptions, collect_features, train
from terrainctl.io import load_runs
from terrainctl.vibration.features import PSDSpec, TICSpec

IMU6 = ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
PRO = ("motor_current_l", "motor_current_r", "wheel_speed_l", "wheel_speed_r")
SVM = TrainOptions(method="svm", segment_s=2.0, channels=IMU6, spacing_hz=2.0, stats_channels=PRO)
IMU_ONLY = replace(SVM, stats_channels=())
# third pass: class weights, speed correction, one terrain per run, logistic and ensemble
BAL = replace(IMU_ONLY, class_weight="balanced")
SC = replace(BAL, speed_correction=True)
LOGI = replace(BAL, method="logistic", logistic_c=0.1)
ENS = replace(SC, method="ensemble", logistic_c=0.1)
THIRD = [(f"{name}{tail}", replace(o, smooth=p)) for name, o in (
    ("svm 2 s, IMU log-PSD, balanced", BAL), ("svm, balanced, speed correction", SC),
    ("logistic 2 s, IMU log-PSD, C 0.1", replace(LOGI, class_weight=None)), ("logistic, balanced", LOGI),
    ("ensemble (svm + logistic), balanced, speed correction", ENS))
    for tail, p in (("", None), (", P 0.98", 0.98), (", one terrain per run", "run"))]
CONFIGS = [
    ("svm 2 s, 6 IMU log-PSD + current/wheel stats", SVM),
    ("svm 2 s, 6 IMU log-PSD only", IMU_ONLY),
    ("svm 2 s, 6 IMU log-PSD only, P 0.98", replace(IMU_ONLY, smooth=0.98)),
    ("svm 2 s, 6 IMU log-PSD + stats, P 0.98", replace(SVM, smooth=0.98)),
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
    *THIRD,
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
    if "--timing" in args:
        timing(runs)
        return
    if "--nested-stats" in args:
        nested_stats(runs)
        return
    if "--nested" in args:
        nested_third(runs, args[args.index("--nested") + 1])
        return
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


def nested_stats(runs) -> None:
    from terrainctl.classify.tuning import (
        SVM_STATS_CHOICE,
        nested_leave_one_run_out,
        svm_features_by_segment,
    )
    opts = replace(SVM, label_from="dirname")
    c0 = time.process_time()
    ev, choices = nested_leave_one_run_out(svm_features_by_segment(runs, opts, SVM_STATS_CHOICE), opts,
                                           SVM_STATS_CHOICE)
    print(ev.table())
    print(f"nested: accuracy {ev.accuracy:.3f}, balanced {ev.balanced_accuracy:.3f}, run-balanced "
          f"{ev.run_balanced_accuracy:.3f}; {time.process_time() - c0:.0f} s CPU")
    for c in choices:
        print(f"  {c['run']}: segment {c['segment_s']} s, C {c['C']}, P {c['smooth']}, statistics {c['stats_channels']}")


def nested_third(runs, method: str) -> None:
    """Nested LORO and LSO through train --cv's code, the search grid at 2-s segments."""
    from terrainctl.classify import tuning
    opts = {"svm": SC, "logistic": LOGI, "ensemble": ENS}[method]
    opts = replace(opts, label_from="dirname", tune=True)
    grid = {"segment_s": (2.0,), "smooth": tuning.SVM_GRID["smooth"]}
    if method == "logistic":
        grid["logistic_c"] = (0.01, 0.1, 1.0)
    if method == "svm":
        grid.update(svm_c=(10.0,), stats=(True,), speed_correction=(True, False))
        tuning.SVM_GRID = grid  # the LSO folds' searches read the module's grid
    tuning.GRIDS[method] = grid
    c0 = time.process_time()
    cache = tuning.tuning_cache(runs, opts, grid)
    res = cross_validate(tuning.tuned_features(cache, opts), opts, cache)
    print(_row(f"{method}, nested", res["n_segments"], res), f"<!-- {time.process_time() - c0:.0f} s CPU -->")
    print("choices:", [(c["run"], c.get("smooth"), c.get("C"), c.get("speed_correction")) for c in res["fold_choices"]])


def timing(runs) -> None:
    for name, opts in (("svm 2 s + stats", SVM), ("svm 2 s, IMU log-PSD only", IMU_ONLY),
                       ("tic, husky", CONFIGS[12][1]), ("logistic, balanced", LOGI),
                       ("ensemble, balanced, speed correction", ENS)):
        opts = replace(opts, label_from="dirname")
        t0, c0 = time.perf_counter(), time.process_time()
        model, feats, _ = train(runs, opts)
        t_train, c_train = time.perf_counter() - t0, time.process_time() - c0
        log = runs[0]
        if opts.method == "tic":
            spec = TICSpec.from_dict(model.features)
            n = int(round(spec.segment_m / 0.22 * 100))
            df = log.aligned(["accel_z", "gyro_x"], rate_hz=100.0)
            window = df[["accel_z", "gyro_x"]].to_numpy().T[:, :n]

            def call():
                return model.classify_window(window, 100.0, speed=0.22)
        else:
            cols = PSDSpec.from_dict(model.features).columns()
            window = log.aligned(cols, rate_hz=100.0)[cols].to_numpy().T[:, :200]

            def call():
                return model.classify_window(window, 100.0)
        call()
        # CPU time of this process (the machine is shared: wall time counts other jobs' turns)
        per = min(timeit.repeat(call, number=50, repeat=7, timer=time.process_time)) / 50
        print(f"{name}: train on {len(feats)} runs ({model.provenance['n_segments']} segments) {t_train:.1f} s wall, {c_train:.1f} s CPU; "
              f"classify one segment {per * 1e3:.3f} ms CPU", flush=True)


if __name__ == "__main__":
    main()
