"""Batch execution of terrainctl commands over many logs: local processes or Dask.

Orchestration only: each job runs its command's ``run_<name>`` (terrainctl.commands) in-process
and keeps the result's JSON document.
"""

from .plan import COMMANDS, Inputs, Job, collect_inputs, is_up_to_date, plan_jobs
from .runner import EXECUTORS, default_workers, run_jobs
from .table import records_frame, write_table
from .worker import FAILED, OK, SKIPPED, run_job

EXIT_CAP = 125

__all__ = ["COMMANDS", "EXECUTORS", "EXIT_CAP", "Inputs", "Job", "collect_inputs",
           "is_up_to_date", "plan_jobs", "default_workers", "run_jobs", "records_frame",
           "write_table", "run_job", "OK", "FAILED", "SKIPPED", "exit_code_for"]


def exit_code_for(n_failed: int) -> int:
    """The batch's exit code: how many logs failed, capped at 125 (126+ mean other things
    to a shell)."""
    return min(max(0, n_failed), EXIT_CAP)
