"""Run one job in this process: the command's ``run_<name>`` from the commands layer.

No Python start-up per log: a worker process imports terrainctl once and then runs job after
job, which keeps the batch layer's cost per log to a few milliseconds. The job carries its
options dataclass (built by the CLI's parser when the batch was planned) or the refusal of
its options; the result's JSON document is what ``COMMAND --json`` prints, stored and parsed
the same way. A job's warnings and messages stay off the batch's stderr, as they always did:
the warnings about damaged input reach the table through the result (a log's ``warnings``).
"""

from __future__ import annotations

import contextlib
import json
import os
import time
import warnings
from typing import Any

from .plan import Job, is_up_to_date, resume_key

OK = "ok"
FAILED = "failed"
SKIPPED = "skipped"


def warm_up() -> None:
    """Import the commands layer and what reading a log needs (pool initializer: the cost is
    paid once per worker, and forked workers inherit it)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    import importlib

    from .. import commands
    from .. import io as _io  # noqa: F401 - imported for its cost, not its names
    for mod in sorted(set(commands.MODULES.values())):
        importlib.import_module(f"{commands.__name__}.{mod}")


def _load_previous(job: Job) -> Any:
    try:
        with open(job.result_file, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError, TypeError):
        return None


def base_record(job: Job) -> dict[str, Any]:
    return {"log": job.key, "inputs": list(job.inputs), "command": job.command,
            "status": None, "exit_code": None, "error": None, "duration_s": 0.0,
            "output": job.output, "result": None}


def _execute(job: Job) -> tuple[int, str | None, str | None]:
    """(exit code, error line, JSON text of the result) of running the job's command."""
    from ..commands import error_of, execute, json_text
    from ..commands.base import printable
    if job.refused is not None:
        code, message = job.refused
        return code, message, None
    if job.options is None:
        return 2, "no options for this job (plan it with `terrainctl batch`)", None
    try:
        # record=True: a job's warnings are not printed (a threaded Dask worker shares them).
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            result = execute(job.command, job.options)
    except KeyboardInterrupt:
        return 130, "interrupted", None
    except Exception as exc:  # noqa: BLE001 - a failing log is a record, never an exception
        message, code = error_of(exc)
        return code, printable(message), None
    code = int(getattr(result, "exit_code", 0) or 0)
    if code:
        return code, None, None
    return 0, None, json_text(result)


def run_job(job: Job, force: bool = False) -> dict[str, Any]:
    """Run ``job`` and return its record (never raises for a failing log; a termination
    signal, Interrupted, stops the batch)."""
    rec = base_record(job)
    # The key is taken before the run: an input changing meanwhile makes the stored key stale.
    key = resume_key(job) if job.key_file is not None else None
    if not force and key is not None and is_up_to_date(job, key):
        rec.update(status=SKIPPED, exit_code=0, result=_load_previous(job))
        return rec
    if job.key_file is not None:
        with contextlib.suppress(FileNotFoundError):
            os.remove(job.key_file)     # an output being redone is not up to date meanwhile
    t0 = time.perf_counter()
    code, error, text = _execute(job)
    rec["duration_s"] = time.perf_counter() - t0
    rec["exit_code"] = code
    if code != 0 or text is None:
        rec.update(status=FAILED, error=error or f"exit code {code}")
        return rec
    rec.update(status=OK, result=json.loads(text))
    if job.result_file is not None:
        from ..errors import TerrainctlError
        from ..io.atomic import write_text_atomic
        try:
            write_text_atomic(job.result_file, text)
            if key is not None:
                write_text_atomic(job.key_file, key + "\n")
        except TerrainctlError as exc:
            rec.update(status=FAILED, exit_code=exc.exit_code, error=str(exc))
    return rec


def run_chunk(jobs: list[Job], force: bool = False) -> list[dict[str, Any]]:
    return [run_job(j, force) for j in jobs]
