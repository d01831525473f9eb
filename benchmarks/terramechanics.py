"""Speed of the soil estimators (issue 5 goals: linearized on 10k samples < 50 ms, full
Wong–Reece estimator on 2k samples < 5 s). Run: python benchmarks/terramechanics.py"""

from __future__ import annotations

import time

import numpy as np

from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics.estimate import estimate_wong_reece
from terrainctl.terramechanics.linearized import estimate_linearized, running_estimate
from terrainctl.terramechanics.samples import testbed_samples
from terrainctl.terramechanics.soils import SOILS
from terrainctl.terramechanics.wong_reece import forward


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    loads = (20.0, 35.0, 50.0, 65.0, 80.0, 95.0, 110.0, 125.0)
    log10k, _ = simulate_testbed("dry_sand", loads=loads, duration=125.0, rate_hz=10.0, seed=0)
    s10 = testbed_samples(log10k)
    r, b = s10.wheel.radius, s10.wheel.width
    t_lin = best_of(lambda: estimate_linearized(s10.W, s10.T, s10.theta1, s10.slip, r, b), 20)
    t_run = best_of(lambda: running_estimate(s10.W, s10.T, s10.theta1, s10.slip, r, b, window=30), 20)
    print(f"linearized estimate, {s10.n} samples: {t_lin * 1e3:.2f} ms (goal < 50 ms, "
          f"ratio {t_lin / 0.05:.3f})")
    print(f"running estimate (window 30), {s10.n} samples: {t_run * 1e3:.2f} ms")

    soil0 = SOILS["dry_sand"]
    t_fwd = best_of(lambda: forward(s10.W, s10.slip, soil0, s10.wheel, 0.3, 0.2), 3)
    print(f"Wong-Reece forward model (entry-angle solve + forces), {s10.n} samples: {t_fwd * 1e3:.1f} ms")

    for soil in ("dry_sand", "sandy_loam", "clayey_soil"):
        log2k, truth = simulate_testbed(soil, loads=loads, duration=25.0, rate_hz=10.0, seed=1)
        s2 = testbed_samples(log2k)
        box: dict = {}

        def fit() -> None:
            box["e"] = estimate_wong_reece(s2.W, s2.T, s2.theta1, s2.slip, s2.wheel, s2.dp, groups=s2.run)

        t_wr = best_of(fit, 3)
        e = box["e"]
        print(f"full Wong-Reece estimator ({soil}), {s2.n} samples: {t_wr:.2f} s (goal < 5 s, "
              f"ratio {t_wr / 5.0:.2f}); c {e.c / 1e3:.3f} kPa (truth {truth['soil']['c'] / 1e3:.3f}), "
              f"phi {np.degrees(e.phi):.2f} deg (truth {truth['soil']['phi_deg']:.2f}), nfev {e.nfev}")


if __name__ == "__main__":
    main()
