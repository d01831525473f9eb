"""How much of the measured slip's error a per-run smoother of the speed sensors removes, on the
independent wheel simulator (tests/diagnose/independent_wheel.py), `speeds` campaign.

Regression calibration would give the wheel model a slip i = 1 - V/(r w) computed from V and w
denoised within each run. This measures, against the simulator's true slip programme, the RMS
and the mean of the slip error of the logged slip and of the slip from V and w smoothed per run
by a quadratic Savitzky-Golay filter of several windows, for white and AR(1) (rho 0.9) sensor
noise at 1.5x the nominal sd, triangle and stepped programmes. It does not diagnose anything
(about 150 s of CPU for the default 60 cases: the simulator solves the load balance per sample).

Why AR(1) noise leaves little to smooth: with rho 0.9 at 10 Hz the noise has a correlation time
of 1 s, so a 10 s run holds about n (1 - rho) / (1 + rho) = 5 independent noise values, no more
than the slip programme itself needs to be followed; a window wide enough to average the noise
also averages the programme (and steps are smeared across the window).

Run: python benchmarks/diagnose_slip_error.py [--cases 60] [--seed 71]
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
WINDOWS = (1, 11, 21, 41)   # samples (1: the logged slip, unsmoothed)


def smoothed_slip(V: np.ndarray, omega: np.ndarray, run: np.ndarray, radius: float,
                  window: int) -> np.ndarray:
    """1 - V/(r w) from V and w smoothed within each run (window 1: as logged)."""
    from scipy.signal import savgol_filter
    if window > 1:
        V, omega = V.copy(), omega.copy()
        for label in np.unique(run):
            m = run == label
            if m.sum() > window:
                V[m] = savgol_filter(V[m], window, 2)
                omega[m] = savgol_filter(omega[m], window, 2)
    return 1.0 - V / (radius * omega)


def main() -> None:
    from tests.diagnose.independent_wheel import (
        _slip_programme,
        draw_case,
        simulate_case,
        with_design,
    )
    arg = lambda name, d: int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else d
    n_cases, seed = arg("--cases", 60), arg("--seed", 71)
    t0 = time.process_time()
    errors: dict[tuple[float, str, int], list[tuple[float, float]]] = {}
    for k in range(n_cases):
        rng = np.random.default_rng([seed, k])
        base = with_design(draw_case(rng), "speeds")
        for rho in (0.0, 0.9):
            case = replace(base, rho=rho, noise=1.5, sweep="triangle" if k % 2 else "steps")
            log, _ = simulate_case(case, seed=int(rng.integers(2**31)))
            V = log["carriage_speed"].v.astype(float)
            omega = log["wheel_omega"].v.astype(float)
            run = log["run"].v
            true = np.tile(_slip_programme(case, V.size // len(case.loads)), len(case.loads))
            for window in WINDOWS:
                e = smoothed_slip(V, omega, run, case.radius, window) - true
                errors.setdefault((rho, case.sweep, window), []).append(
                    (float(np.sqrt(np.mean(e ** 2))), float(np.mean(e))))
    for (rho, sweep, window), v in sorted(errors.items()):
        a = np.array(v)
        label = "logged slip" if window == 1 else f"window {window:2d}"
        print(f"rho {rho:.1f} {sweep:8s} {label:11s}: slip error RMS median {np.median(a[:, 0]):.4f}, "
              f"mean median {np.median(a[:, 1]):+.5f} ({len(v)} cases)")
    print(f"{time.process_time() - t0:.1f} s CPU")


if __name__ == "__main__":
    main()
