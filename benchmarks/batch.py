"""Batch layer speed: 2 workers vs 1 on 100 small logs, and the per-log cost of the batch layer.

    /work/venv/bin/python benchmarks/batch.py [--logs 100] [--command auto|info|fit-mcr]

Targets (issue 7): wall-time speedup of 2 workers over 1 >= 1.7x on a 2-core machine;
per-log overhead of the batch layer < 50 ms. Everything runs in this process (the batch
command is invoked through its click command), so interpreter start-up is not counted.

overhead per log = (batch wall time with 1 worker - the same commands called directly in a
loop) / number of logs: what planning, the up-to-date check, stdout capture, JSON parsing,
writing the per-log result, NDJSON and the Parquet table add.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MPLBACKEND", "Agg")


def make_logs(folder: Path, n: int) -> tuple[list[Path], str]:
    """Simulated VFR robot logs when the simulator is installed, else synthetic CSV logs."""
    from terrainctl.io import write_log
    try:
        from terrainctl.simulate.robot import simulate_robot
    except ImportError:
        simulate_robot = None
    paths = []
    kind = "synthetic"
    for i in range(n):
        p = folder / f"log{i:03d}.csv"
        if simulate_robot is not None:
            try:
                out = simulate_robot(manoeuvre="vfr", terrain=("grass", "dirt", "gravel", "sand")[i % 4],
                                     seed=i)
                log, truth = out if isinstance(out, tuple) else (out, None)
                write_log(log, p, "csv", truth=truth)
                paths.append(p)
                kind = "simulated VFR"
                continue
            except Exception as exc:  # noqa: BLE001 - fall back to synthetic logs
                print(f"simulator unavailable ({type(exc).__name__}: {exc}); using synthetic logs",
                      file=sys.stderr)
                simulate_robot = None
        paths.append(_synthetic(p, i))
    return paths, kind


def _synthetic(path: Path, seed: int) -> Path:
    from terrainctl.io import write_log
    from terrainctl.log import Log
    rng = np.random.default_rng(seed)
    log = Log(channels={}, format="csv", paths=[])
    t = np.arange(1000) / 100.0
    log.add("gyro_z", t, 0.7 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * rng.standard_normal(t.size))
    tc = t[::15]
    for s in "lr":
        log.add(f"motor_current_{s}", tc, 2 + np.abs(np.sin(2 * np.pi * 0.3 * tc))
                + 0.05 * rng.standard_normal(tc.size))
    write_log(log, path, "csv")
    return path


def _spin(n: int) -> float:
    t = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i
    return time.perf_counter() - t


def machine_speedup(n: int = 3_000_000, tasks: int = 4) -> float:
    """What this machine gives right now: 2 processes of a pure-Python loop vs 1 (2.0 on two
    idle cores; less when other work shares them). The batch speedup is read against it."""
    import multiprocessing as mp
    t0 = time.perf_counter()
    for _ in range(tasks):
        _spin(n)
    t1 = time.perf_counter() - t0
    with mp.get_context("fork").Pool(2) as pool:
        t0 = time.perf_counter()
        pool.map(_spin, [n] * tasks)
        t2 = time.perf_counter() - t0
    return t1 / t2


def _cli():
    import typer.main

    from terrainctl.cli.main import app
    return typer.main.get_command(app)


def run_cli(args: list[str]) -> tuple[float, int]:
    cmd = _cli()
    sink_out, sink_err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(sink_out), contextlib.redirect_stderr(sink_err):
        code = cmd.main(args, prog_name="terrainctl", standalone_mode=False) or 0
    return time.perf_counter() - t0, int(code)


def pick_command(sample: Path, choice: str) -> list[str]:
    if choice in ("auto", "fit-mcr"):
        _, code = run_cli(["fit", str(sample), "--model", "mcr", "--json"])
        if code == 0:
            return ["fit", "--model", "mcr"]
        if choice == "fit-mcr":
            raise SystemExit(f"fit --model mcr fails on the sample logs (exit {code})")
    return ["info"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=100)
    ap.add_argument("--command", default="auto", choices=["auto", "info", "fit-mcr"])
    ap.add_argument("--repeat", type=int, default=2, help="best of N for each timing")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="terrainctl-batch-bench-"))
    try:
        (tmp / "logs").mkdir()
        logs, kind = make_logs(tmp / "logs", a.logs)
        command = pick_command(logs[0], a.command)
        print(f"load average before the run: {os.getloadavg()[0]:.2f} (other processes on the "
              "machine slow the parallel run down; figures are only meaningful when it is low)")
        print(f"{len(logs)} {kind} logs, command: terrainctl {' '.join(command)}; "
              f"cores: {len(os.sched_getaffinity(0))}")
        run_cli(["batch", *command, str(logs[0]), "-j", "1"])  # warm caches/imports

        def direct() -> float:
            t0 = time.perf_counter()
            for p in logs:
                run_cli([command[0], str(p), *command[1:], "--json"])
            return time.perf_counter() - t0

        cpu: dict[int, float] = {}
        own_ms: list[float] = []

        def batch(workers: int) -> float:
            out = tmp / f"out{workers}"
            shutil.rmtree(out, ignore_errors=True)
            r0s, r0c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
            t, code = run_cli(["batch", *command, str(tmp / "logs" / "*.csv"), "-j", str(workers),
                               "--out-dir", str(out), "--table", str(tmp / f"t{workers}.parquet")])
            r1s, r1c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu[workers] = sum(b.ru_utime + b.ru_stime - a.ru_utime - a.ru_stime
                               for a, b in ((r0s, r1s), (r0c, r1c)))
            if code != 0:
                print(f"warning: batch exited {code}", file=sys.stderr)
            if workers == 1:
                import pandas as pd
                inside = float(pd.read_parquet(tmp / "t1.parquet")["duration_s"].sum())
                own_ms.append(1e3 * (t - inside) / len(logs))
            return t

        m_before = machine_speedup()
        t_direct = min(direct() for _ in range(a.repeat))
        t1 = min(batch(1) for _ in range(a.repeat))
        t2 = min(batch(2) for _ in range(a.repeat))
        n = len(logs)
        print(f"direct loop (no batch layer): {t_direct:.2f} s = {1e3 * t_direct / n:.1f} ms/log")
        print(f"batch, 1 worker:  {t1:.2f} s wall, {cpu[1]:.2f} s CPU (parallelism {cpu[1] / t1:.2f})")
        print(f"batch, 2 workers: {t2:.2f} s wall, {cpu[2]:.2f} s CPU (parallelism {cpu[2] / t2:.2f})")
        speed = t1 / t2
        over = 1e3 * (t1 - t_direct) / n
        own = min(own_ms)
        print(f"batch-layer time per log, measured inside the 1-worker run (wall - time spent in "
              f"the commands): {own:.1f} ms (target < 50 ms) {'PASS' if own < 50 else 'MISS'}")
        print(f"speedup 2 workers over 1: {speed:.2f}x (target >= 1.7x) "
              f"{'PASS' if speed >= 1.7 else 'MISS'}")
        print(f"batch-layer overhead per log vs a direct loop: {over:.1f} ms (target < 50 ms) "
              f"{'PASS' if over < 50 else 'MISS'}")
        m_after = machine_speedup()
        print(f"machine check, 2 processes of a pure-Python loop vs 1: {m_before:.2f}x before, "
              f"{m_after:.2f}x after (2.0 on two idle cores)")
        print(f"batch speedup relative to what the machine gave: "
              f"{speed / max(min(m_before, m_after), 1e-9):.2f} (1.0 = all of it)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
