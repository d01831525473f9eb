"""Accuracy table for docs/terramechanics.md: linearized bias vs truth vs the full Wong–Reece
estimator on simulated noisy testbed logs (default scenario: 8 runs at 20-125 N, slip sweeps
0.05-0.7, AR(1) noise, truth c1 = 0.30, c2 = 0.20). Prints Markdown.
Run: python benchmarks/terramechanics_accuracy.py [n_seeds] [--soils a,b] [--known k|n,k_c,k_phi]
[--duration S] [--noise-free CHANNELS]. --known hands the Wong–Reece fit those truth parameters
(as `fit --known` would); --duration sets the seconds per load run (default 30); --noise-free
simulates those channels without sensor noise (e.g. normal_load,sinkage,wheel_omega,carriage_speed:
exact inputs, to see how much of the error the input noise causes)."""

from __future__ import annotations

import argparse

import numpy as np

from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics.estimate import KNOWN_UNITS, estimate_wong_reece, known_parameters
from terrainctl.terramechanics.linearized import estimate_linearized
from terrainctl.terramechanics.samples import testbed_samples

SOILS = ("dry_sand", "sandy_loam", "clayey_soil", "sandy_loam_michigan", "lete_sand")


def ms(a: np.ndarray, fmt: str) -> str:
    return f"{np.mean(a):{fmt}} ± {np.std(a, ddof=1):{fmt}}"


def main(n_seeds: int = 5, soils: tuple[str, ...] = SOILS, known: tuple[str, ...] = (),
         duration: float = 30.0, noise_free: tuple[str, ...] = ()) -> None:
    print(f"| soil | truth c (kPa) | truth phi (deg) | linearized theta1/2: c | phi | "
          f"linearized (c1+c2 i), textbook c1/c2: c | phi | Wong–Reece: c | phi | "
          f"max abs c error | max abs phi error | error/stderr RMS (c, phi) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for soil in soils:
        rows = []
        for seed in range(n_seeds):
            log, truth = simulate_testbed(soil, seed=100 + seed, duration=duration,
                                          noise={ch: 0.0 for ch in noise_free})
            s = testbed_samples(log)
            r, b = s.wheel.radius, s.wheel.width
            k = truth["soil"]["k"]
            lh = estimate_linearized(s.W, s.T, s.theta1, s.slip, r, b, theta_m="half", shear_k=k)
            lc = estimate_linearized(s.W, s.T, s.theta1, s.slip, r, b, theta_m="c1c2", shear_k=k)
            given = {p: truth["soil"][p] / KNOWN_UNITS[p][1] if p in truth["soil"] else truth[p]
                     for p in known}
            wr = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp, groups=s.run,
                                     fixed=known_parameters(given, s.wheel) if known else None)
            c0, p0 = truth["soil"]["c"], truth["soil"]["phi"]
            rows.append([lh.c / 1e3, np.degrees(lh.phi), lc.c / 1e3, np.degrees(lc.phi),
                         wr.c / 1e3, np.degrees(wr.phi), wr.c / c0 - 1, np.degrees(wr.phi - p0),
                         (wr.c - c0) / wr.stderr["c"], (wr.phi - p0) / wr.stderr["phi"]])
        a = np.array(rows)
        zc, zp = np.sqrt(np.mean(a[:, 8] ** 2)), np.sqrt(np.mean(a[:, 9] ** 2))
        print(f"| {soil} | {truth['soil']['c'] / 1e3:.2f} | {truth['soil']['phi_deg']:.1f} | "
              f"{ms(a[:, 0], '.2f')} | {ms(a[:, 1], '.1f')} | {ms(a[:, 2], '.2f')} | {ms(a[:, 3], '.1f')} | "
              f"{ms(a[:, 4], '.2f')} | {ms(a[:, 5], '.2f')} | {100 * np.abs(a[:, 6]).max():.1f} % | "
              f"{np.abs(a[:, 7]).max():.2f} deg | {zc:.2f}, {zp:.2f} |", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n_seeds", nargs="?", type=int, default=5)
    ap.add_argument("--soils", default=",".join(SOILS), help="comma-separated soil names")
    ap.add_argument("--known", default="", help="truth parameters the fit is given: "
                    + ", ".join(KNOWN_UNITS))
    ap.add_argument("--duration", type=float, default=30.0, help="seconds per load run")
    ap.add_argument("--noise-free", default="", help="channels simulated without sensor noise")
    a = ap.parse_args()
    main(a.n_seeds, *(tuple(filter(None, v.split(","))) for v in (a.soils, a.known)), a.duration,
         tuple(filter(None, a.noise_free.split(","))))
