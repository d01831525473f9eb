"""Executors: in this process (1 worker), a local process pool, or a Dask cluster.

All yield job records as jobs finish (in completion order), so the caller can stream NDJSON
and drive a progress bar. A failing log is a record with status "failed", never an exception.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Iterator

from ..errors import UsageError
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


def run_local(jobs: list[Job], workers: int, force: bool = False) -> Iterator[dict[str, Any]]:
    if workers <= 1 or len(jobs) <= 1:
        warm_up()
        for job in jobs:
            yield run_job(job, force)
        return
    # fork: workers inherit the already-imported package, so start-up costs milliseconds.
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    warm_up()
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx,
                             initializer=_pool_worker_init) as pool:
        futures = {pool.submit(run_job, job, force): job for job in jobs}
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker killed by a crash in one log
                yield _crashed(futures[fut], exc)


def run_dask(jobs: list[Job], scheduler: str | None, workers: int,
             force: bool = False) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_as_completed
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise UsageError(f"--executor dask needs the 'distributed' package ({exc})") from None
    cluster = None
    if not scheduler or scheduler == "local":
        # One thread per worker: jobs capture sys.stdout, which threads would have to share.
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
             scheduler: str | None = None, force: bool = False) -> Iterator[dict[str, Any]]:
    if executor not in EXECUTORS:
        raise UsageError(f"--executor must be one of {', '.join(EXECUTORS)}, not {executor!r}")
    if workers is not None and workers < 1:
        raise UsageError("--workers must be at least 1")
    n = workers or default_workers()
    if executor == "dask":
        return run_dask(jobs, scheduler, n, force)
    if scheduler:
        raise UsageError("--scheduler needs --executor dask")
    return run_local(jobs, n, force)
