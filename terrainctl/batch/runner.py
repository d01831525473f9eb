"""Executors: in this process (1 worker), a local process pool, or a Dask cluster.

All yield job records as jobs finish (in completion order), so the caller can stream NDJSON
and drive a progress bar. A failing log is a record with status "failed", never an exception.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import time
import traceback
import uuid
from collections import deque
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Iterator

from ..errors import Interrupted, UsageError, interrupts_redelivered
from .plan import Job
from .worker import FAILED, base_record, run_job, warm_up

EXECUTORS = ("local", "dask")


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _crashed(job: Job, exc: BaseException) -> dict[str, Any]:
    rec = base_record(job)
    detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    rec.update(status=FAILED, exit_code=1, error=f"worker failed: {detail}")
    return rec


def _pool_worker_init() -> None:
    """One BLAS/OpenMP thread per worker process: N workers on N cores, not N x N threads
    fighting over them."""
    from ..threads import single_thread
    single_thread(user_api=None)   # applied on creation, for the worker's lifetime
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    warm_up()


def _worker_main(conn: Connection) -> None:
    """A worker process: jobs in, records out, until the parent closes the pipe. Ctrl-C
    (SIGINT to the whole process group) is the parent's to handle; SIGTERM/SIGHUP from the
    parent unwind the running job (its temporaries are removed) and end the process."""
    def _raise(signum: int, _frame: Any) -> None:
        raise Interrupted(signum)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise)
    signal.signal(signal.SIGHUP, _raise)
    try:
        with interrupts_redelivered():
            _worker_loop(conn)
    except Interrupted as exc:
        os._exit(exc.exit_code)


def _worker_loop(conn: Connection) -> None:
    _pool_worker_init()
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:         # the parent's "no more jobs"
            return
        job, force = msg
        conn.send(run_job(job, force))


class _Worker:
    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.job: Job | None = None

    def close(self, terminate: bool) -> None:
        """An idle worker is told to end (forked siblings hold copies of the pipe, so closing
        it is no EOF); ``terminate`` also stops a running job."""
        with contextlib.suppress(OSError, ValueError):
            if not terminate and self.job is None:
                self.conn.send(None)
            self.conn.close()
        if terminate and self.process.is_alive():
            self.process.terminate()


def _death(job: Job, exitcode: int | None, retried: bool) -> dict[str, Any]:
    rec = base_record(job)
    how = (f"killed by {signal.Signals(-exitcode).name}" if exitcode is not None and exitcode < 0
           else f"exited with status {exitcode}")
    code = 128 - exitcode if exitcode is not None and exitcode < 0 else 1
    rec.update(status=FAILED, exit_code=code,
               error=f"the worker process running this log was {how}"
                     + (" twice (retried once); it is the log that kills workers" if retried else ""))
    return rec


def _stop_all(workers: list[_Worker], terminate: bool, grace_s: float = 5.0) -> None:
    for w in workers:
        w.close(terminate)
    deadline = time.monotonic() + grace_s
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join(1.0)


def run_pool(jobs: list[Job], workers: int, force: bool = False,
             notify: Callable[[str], None] | None = None) -> Iterator[dict[str, Any]]:
    """Jobs on ``workers`` processes, records in completion order. A worker that dies (the
    OOM killer's SIGKILL) is replaced and the log it was running is retried once on a fresh
    worker; a log that kills a worker twice is reported as failed. Leaving the generator
    early (an exception such as Interrupted, or close()) terminates every worker."""
    methods = mp.get_all_start_methods()
    # fork: workers inherit the already-imported package, so start-up costs milliseconds.
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    warm_up()
    pending = deque(jobs)
    retried: set[str] = set()
    pool = [_Worker(ctx) for _ in range(min(workers, len(jobs)))]
    finished = False
    try:
        while pending or any(w.job is not None for w in pool):
            for w in pool:
                if w.job is None and pending:
                    w.job = pending.popleft()
                    with contextlib.suppress(OSError):   # a dead worker shows on its sentinel
                        w.conn.send((w.job, force))
            busy = [w for w in pool if w.job is not None]
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            for i, w in enumerate(pool):
                if w.job is None or (w.conn not in ready and w.process.sentinel not in ready):
                    continue
                try:
                    rec = w.conn.recv() if w.conn.poll() else None
                except (EOFError, OSError):
                    rec = None
                if rec is not None:
                    w.job = None
                    yield rec
                    continue
                if w.process.is_alive():
                    continue
                job, code = w.job, w.process.exitcode
                w.close(terminate=False)
                w.process.join(0.1)
                pool[i] = _Worker(ctx)
                if job.key in retried:
                    yield _death(job, code, retried=True)
                else:
                    retried.add(job.key)
                    pending.appendleft(job)
                    if notify is not None:
                        notify(f"{job.key}: {_death(job, code, False)['error']}; "
                               "worker replaced, retrying this log once")
        finished = True
    finally:
        _stop_all(pool, terminate=not finished)


def run_local(jobs: list[Job], workers: int, force: bool = False,
              notify: Callable[[str], None] | None = None) -> Iterator[dict[str, Any]]:
    if workers <= 1 or len(jobs) <= 1:
        warm_up()
        for job in jobs:
            yield run_job(job, force)
        return
    yield from run_pool(jobs, workers, force, notify)


def run_dask(jobs: list[Job], scheduler: str | None, workers: int,
             force: bool = False) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_as_completed
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise UsageError(f"--executor dask needs the 'distributed' package ({exc})") from None
    cluster = None
    if not scheduler or scheduler == "local":
        # One thread per worker: the warning filters a job sets are shared by a process's threads.
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise UsageError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    tag = uuid.uuid4().hex[:8]
    try:
        futures = client.map(run_job, jobs, force=force, pure=False,
                             key=[f"terrainctl-{j.command}-{j.key}-{tag}" for j in jobs])
        by_key = {f.key: j for f, j in zip(futures, jobs)}
        for fut in dask_as_completed(futures):
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker lost mid-job
                yield _crashed(by_key[fut.key], exc)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_jobs(jobs: list[Job], executor: str = "local", workers: int | None = None,
             scheduler: str | None = None, force: bool = False,
             notify: Callable[[str], None] | None = None) -> Iterator[dict[str, Any]]:
    if executor not in EXECUTORS:
        raise UsageError(f"--executor must be one of {', '.join(EXECUTORS)}, not {executor!r}")
    if workers is not None and workers < 1:
        raise UsageError("--workers must be at least 1")
    n = workers or default_workers()
    if executor == "dask":
        return run_dask(jobs, scheduler, n, force)
    if scheduler:
        raise UsageError("--scheduler needs --executor dask")
    return run_local(jobs, n, force, notify)
