"""Benchmark: MCR analysis of a one-hour 100 Hz VFR log (goal: < 2 s on the project machine).

Run: /work/venv/bin/python benchmarks/mcr.py [--repeat N]
Prints the simulation time (not part of the goal), the analysis time (segmentation, sample
table, exponential + cubic fits, noise, slip, speed/terrain groups) and its ratio to the goal.
"""

from __future__ import annotations

import argparse
import time

from terrainctl.mcr import analyze_mcr
from terrainctl.simulate.robot import simulate_robot

GOAL_S = 2.0


def _load() -> str:
    try:
        with open("/proc/loadavg") as fh:
            return fh.read().split()[0]
    except OSError:
        return "n/a"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=3600.0)
    ap.add_argument("--from-csv", action="store_true",
                    help="also time reading the log back from a CSV file (ingestion, not MCR)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    log, truth = simulate_robot("vfr", terrain="gravel", speed=[0.1, 0.2, 0.4],
                                duration=args.duration, seed=0, rate_hz=100.0,
                                effects=[("gyro-bias", {}), ("speed-dependence", {})])
    t_sim = time.perf_counter() - t0
    n = log["gyro_z"].n
    times, cpu = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = analyze_mcr(log)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    best = min(times)
    e = res.fits.exponential
    print(f"log: {log.duration_s:.0f} s, {n} gyro samples at 100 Hz, "
          f"{len(truth['segments'])} true half cycles (simulated in {t_sim:.2f} s)")
    print(f"analysis: {res.segments} segments, {res.fits.n} samples, "
          f"{len(res.by_speed)} speed groups, Imax {e.i_max:.3f} A, K {e.k:.3f} rad/s")
    print(f"MCR analysis time: best {best:.3f} s of {args.repeat} "
          f"(all: {', '.join(f'{x:.3f}' for x in times)}); goal {GOAL_S:.1f} s; "
          f"ratio {best / GOAL_S:.2f} of the goal -> {'PASS' if best < GOAL_S else 'FAIL'}")
    print(f"CPU time of this process: best {min(cpu):.3f} s (the machine is shared: wall time "
          f"includes waiting for a core; load average {_load()})")
    if args.from_csv:
        import tempfile
        from pathlib import Path

        from terrainctl.io import load_log, write_log
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "hour.csv"
            write_log(log, p, "csv", truth=truth)
            size_mb = p.stat().st_size / 1e6
            t0 = time.perf_counter()
            back = load_log([p])
            t_load = time.perf_counter() - t0
            t0 = time.perf_counter()
            analyze_mcr(back)
            t_an = time.perf_counter() - t0
        print(f"from CSV ({size_mb:.0f} MB): "
              f"read {t_load:.2f} s + MCR analysis {t_an:.2f} s")


if __name__ == "__main__":
    main()
