"""Run one job in this process: the command's Typer function, stdout (its JSON) captured.

No Python start-up per log: a worker process imports terrainctl once and then runs job after
job, which keeps the batch layer's cost per log to a few milliseconds.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import threading
import time
from typing import Any

from .plan import Job, is_up_to_date, resume_key

OK = "ok"
FAILED = "failed"
SKIPPED = "skipped"

# sys.stdout/sys.stderr are process-wide: two jobs in threads of one process (a threaded
# Dask worker) take turns rather than mixing their output.
_CAPTURE_LOCK = threading.Lock()
_COMMAND = None


def _command():
    global _COMMAND
    if _COMMAND is None:
        os.environ.setdefault("MPLBACKEND", "Agg")
        import typer.main

        from ..cli.main import app
        _COMMAND = typer.main.get_command(app)
    return _COMMAND


def warm_up() -> None:
    """Import everything a job needs (pool initializer: the cost is paid once per worker)."""
    _command()


def _error_line(stderr_text: str) -> str:
    lines = [ln.strip() for ln in stderr_text.splitlines() if ln.strip()]
    for ln in reversed(lines):
        if ln.startswith("terrainctl: error:"):
            return ln[len("terrainctl: error:"):].strip()
    return lines[-1] if lines else ""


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


def run_job(job: Job, force: bool = False) -> dict[str, Any]:
    """Run ``job`` and return its record (never raises for a failing log)."""
    rec = base_record(job)
    # The key is taken before the run: an input changing meanwhile makes the stored key stale.
    key = resume_key(job) if job.key_file is not None else None
    if not force and key is not None and is_up_to_date(job, key):
        rec.update(status=SKIPPED, exit_code=0, result=_load_previous(job))
        return rec
    if job.key_file is not None:
        with contextlib.suppress(FileNotFoundError):
            os.remove(job.key_file)     # an output being redone is not up to date meanwhile
    cmd = _command()
    t0 = time.perf_counter()
    out, err = io.StringIO(), io.StringIO()
    with _CAPTURE_LOCK, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cmd.main(job.argv(), prog_name="terrainctl", standalone_mode=False)
            code = 0 if code is None else int(code)
        except SystemExit as exc:  # a command that exits the interpreter itself
            code = exc.code if isinstance(exc.code, int) else 1
        except Exception as exc:  # noqa: BLE001 - click usage errors and anything unexpected
            code = getattr(exc, "exit_code", 1) or 1
            msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
            err.write(f"terrainctl: error: {type(exc).__name__}: {msg}\n")
    rec["duration_s"] = time.perf_counter() - t0
    rec["exit_code"] = code
    text = out.getvalue()
    if code != 0:
        rec.update(status=FAILED, error=_error_line(err.getvalue()) or f"exit code {code}")
        return rec
    try:
        result = json.loads(text) if text.strip() else None
    except ValueError as exc:
        rec.update(status=FAILED, exit_code=1, error=f"command printed invalid JSON ({exc})")
        return rec
    rec.update(status=OK, result=result)
    if job.result_file is not None:
        from ..errors import TerrainctlError
        from ..io.atomic import write_text_atomic
        try:
            write_text_atomic(job.result_file, text if text.endswith("\n") else text + "\n")
            if key is not None:
                write_text_atomic(job.key_file, key + "\n")
        except TerrainctlError as exc:
            rec.update(status=FAILED, exit_code=exc.exit_code, error=str(exc))
    return rec


def run_chunk(jobs: list[Job], force: bool = False) -> list[dict[str, Any]]:
    return [run_job(j, force) for j in jobs]
