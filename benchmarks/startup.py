"""Start-up benchmark: wall time of `terrainctl --version`, `--help` and `info --json` on a
small log (a 2 MB MCAP written here), each a fresh process; best and median of --repeat runs.

Targets (issue 12): --version and --help under 0.15 s, info --json on a small log under 0.4 s.

    python benchmarks/startup.py [--repeat 15]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENTRY = "import sys; sys.argv[0] = 'terrainctl'; from terrainctl.cli.main import run; run()"
TARGETS = {"--version": 0.15, "--help": 0.15, "info --json": 0.4}


def small_log(folder: Path) -> Path:
    import numpy as np

    from terrainctl.io import write_log
    from terrainctl.log import Log
    rng = np.random.default_rng(3)
    log = Log(channels={}, format="bench", paths=[])
    t = 1_700_000_000.0 + np.arange(12_000) / 100.0
    for ch in ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"):
        log.add(ch, t, rng.normal(size=t.size))
    p = folder / "small.mcap"
    write_log(log, p, "mcap")
    return p


def wall(args: list[str]) -> tuple[float, float]:
    """(wall s, CPU s user+system) of one fresh process; CPU time is what a loaded machine
    inflates least."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", ENTRY, *args], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    t1 = time.perf_counter()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return t1 - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="terrainctl-startup-") as d:
        log = small_log(Path(d))
        cases = {"--version": ["--version"], "--help": ["--help"],
                 "info --json": ["info", "--json", str(log)]}
        bare = [wall_of(["-c", "pass"]) for _ in range(5)]
        print(f"small log: {log.stat().st_size / 1e6:.1f} MB MCAP; bare `python -c pass`: wall "
              f"{min(b[0] for b in bare):.3f} s, CPU {min(b[1] for b in bare):.3f} s")
        for name, args in cases.items():
            ts = [wall(args) for _ in range(a.repeat)]
            w, c = [t[0] for t in ts], [t[1] for t in ts]
            print(f"{name:12s} wall best {min(w):.3f} s median {statistics.median(w):.3f} s | "
                  f"CPU best {min(c):.3f} s median {statistics.median(c):.3f} s "
                  f"(target < {TARGETS[name]} s)")


def wall_of(argv: list[str]) -> tuple[float, float]:
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *argv], check=True)
    t1 = time.perf_counter()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return t1 - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


if __name__ == "__main__":
    main()
