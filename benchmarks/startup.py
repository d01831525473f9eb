"""Start-up benchmark: wall time of `terrainctl --version`, `--help` and `info --json` on a
small log (a 2 MB MCAP written here), each a fresh process; best and median of --repeat runs.

Targets (issue 12): --version and --help under 0.15 s, info --json on a small log under 0.4 s.

    python benchmarks/startup.py [--repeat 15]
"""

from __future__ import annotations

import argparse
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


def wall(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", ENTRY, *args], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="terrainctl-startup-") as d:
        log = small_log(Path(d))
        cases = {"--version": ["--version"], "--help": ["--help"],
                 "info --json": ["info", "--json", str(log)]}
        print(f"small log: {log.stat().st_size / 1e6:.1f} MB MCAP; python -c baseline "
              f"{min(_bare() for _ in range(5)):.3f} s")
        for name, args in cases.items():
            ts = [wall(args) for _ in range(a.repeat)]
            print(f"{name:12s} best {min(ts):.3f} s  median {statistics.median(ts):.3f} s  "
                  f"(target < {TARGETS[name]} s)")


def _bare() -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
