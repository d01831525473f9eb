"""Classifier speed goals: classifying one 1-s segment < 1 ms; training on 1 h of data < 30 s.

Run: /work/venv/bin/python benchmarks/classify.py   (prints figures and their ratio to the goal)
"""

from __future__ import annotations

import time
import timeit

import numpy as np

from terrainctl.classify.pipeline import TrainOptions, train
from terrainctl.simulate.vibration import simulate_vibration

TERRAINS = ("sand", "grass", "gravel", "asphalt")


def one_hour(speed: float = 0.3) -> list:
    """Four terrains x 15 min = 1 h of 100 Hz vibration data, as 12 runs of 5 min."""
    runs = []
    for k, terrain in enumerate(TERRAINS):
        for r in range(3):
            log, _ = simulate_vibration([terrain], speed=speed, duration=300.0, seed=100 * k + r)
            log.run = f"{terrain}-{r}"
            runs.append(log)
    return runs


def main() -> None:
    t0 = time.perf_counter()
    runs = one_hour()
    print(f"simulated 1 h of data in {time.perf_counter() - t0:.2f} s")
    configs = {
        "vibration": TrainOptions(method="vibration", segment_s=1.0),
        "svm": TrainOptions(method="svm", segment_s=1.0),
        # Search over segment length, C and smoothing (leave-one-run-out on the 12 runs).
        "svm --tune": TrainOptions(method="svm", tune=True),
        "tic": TrainOptions(method="tic", segment_m=1.0),
    }
    rng = np.random.default_rng(0)
    for name, opts in configs.items():
        t0 = time.perf_counter()
        model, feats, _ = train(runs, opts)
        t_train = time.perf_counter() - t0
        n_seg = model.provenance["n_segments"]
        # One window of raw samples, as an on-line classifier receives it.
        log = runs[int(rng.integers(len(runs)))]
        if name == "tic":
            n = int(round(opts.segment_m / 0.3 * 100))
            data = np.vstack([log["vertical_velocity"].v[:n], log["roll_rate"].v[:n]])
            call = lambda: model.classify_window(data, 100.0, speed=0.3)  # noqa: E731
            what = f"one {opts.segment_m:g}-m window ({n / 100:.2f} s)"
            one_s = np.vstack([log["vertical_velocity"].v[:100], log["roll_rate"].v[:100]])
            call_1s = lambda: model.classify_window(one_s, 100.0, speed=0.3)  # noqa: E731
        else:
            seg_s = float(model.features["segment_s"])
            data = log["accel_z"].v[:int(round(seg_s * 100))][None]
            call = call_1s = lambda: model.classify_window(data, 100.0)  # noqa: E731
            what = f"one {seg_s:g}-s segment"
            if opts.tune:  # the tuned model only reads segments of its own length: both figures are one
                what += f" (tuned: C {model.tunables['C']:g}, smooth {model.tunables['smooth']})"
        call()
        # Best of 7 batches: the machine is shared, the minimum is the code's own cost.
        per = min(timeit.repeat(call_1s, number=100, repeat=7)) / 100
        per_w = min(timeit.repeat(call, number=50, repeat=5)) / 50
        print(f"{name:11s} train 1 h ({n_seg} segments): {t_train:6.2f} s  (goal 30 s, ratio {t_train / 30:.3f}); "
              f"classify 1 s of data: {per * 1e3:.3f} ms (goal 1 ms, ratio {per / 1e-3:.2f}); "
              f"{what}: {per_w * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
