"""`terrainctl batch COMMAND [options] (GLOB... | --manifest FILE | -)`.

The command's own options pass through unchanged; the batch options are parsed here. Which
tokens are option values and which are inputs is decided from the target command's own
option table, so `batch fit --model mcr 'logs/*.mcap'` needs no separator.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from .app import app
from .common import handle_errors, info, to_jsonable


def _split_passthrough(command: str, tokens: list[str]) -> tuple[list[str], list[str]]:
    """(the command's option tokens, input patterns) from the tokens batch did not parse."""
    import typer.main

    from .main import app as root_app
    from .naming import renamed_args
    tokens = renamed_args(command, tokens)  # old option spellings, as the commands accept them
    # Typer ships its own click; only its duck-typed attributes are used here.
    group = typer.main.get_command(root_app)
    cmd = getattr(group, "commands", {}).get(command)
    if cmd is None:
        raise UsageError(f"unknown command {command!r}")
    takes_value: dict[str, bool] = {}
    for p in cmd.params:
        if getattr(p, "param_type_name", "") == "option":
            flag = bool(getattr(p, "is_flag", False) or getattr(p, "count", False))
            for name in list(p.opts) + list(getattr(p, "secondary_opts", [])):
                takes_value[name] = not flag
    opts, inputs = [], []
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        if tok == "-" or not tok.startswith("-"):
            inputs.append(tok)
            i += 1
            continue
        name = tok.split("=", 1)[0]
        if name not in takes_value:
            raise UsageError(f"{command}: no such option {name} (see `terrainctl {command} --help`)")
        if name in ("--output", "-o", "--json"):
            raise UsageError(f"batch sets {name} itself (per-log outputs go to --out-dir)")
        opts.append(tok)
        if takes_value[name] and "=" not in tok:
            if i + 1 >= len(tokens):
                raise UsageError(f"{command}: option {name} needs a value")
            opts.append(tokens[i + 1])
            i += 1
        i += 1
    return opts, inputs


@app.command("batch", context_settings={"allow_extra_args": True, "ignore_unknown_options": True,
                                        "allow_interspersed_args": True})
@handle_errors
def batch_cmd(
    ctx: typer.Context,
    command: str = typer.Argument(..., help="fit | classify | diagnose | report | info; then its options and the inputs."),
    manifest: Optional[Path] = typer.Option(None, "--manifest", help="File with one log path or glob per line ('#' comments)."),
    workers: Optional[int] = typer.Option(None, "--workers", "-j", help="Parallel worker processes (default: number of cores)."),
    out_dir: Optional[Path] = typer.Option(None, "--out-dir", help="Per-log outputs (<log>.<command>.json, report HTML); enables resuming."),
    table: Optional[Path] = typer.Option(None, "--table", help="Gather all results into this Parquet table."),
    executor: str = typer.Option("local", "--executor", help="local (process pool) | dask"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (tcp://host:8786), or 'local' for a local cluster."),
    force: bool = typer.Option(False, "--force", help="Re-run logs whose outputs are up to date."),
) -> None:
    """Run a command over many logs in parallel. NDJSON (one line per log) on stdout.

    Inputs: globs/paths, --manifest FILE, or '-' to read paths from stdin. A failing log is
    reported and the others go on; the exit code is the number of failed logs (capped at 125).
    Per-log outputs and resuming with --out-dir; "{log}" in an option value is the log's name.

    Example: terrainctl batch fit --model mcr 'logs/*.mcap' -j 4 --out-dir fits --table fits.parquet
    """
    from ..batch import (FAILED, SKIPPED, collect_inputs, exit_code_for, plan_jobs, run_jobs,
                         write_table)
    from ..batch.plan import COMMANDS

    if command not in COMMANDS:
        raise UsageError(f"batch COMMAND must be one of {', '.join(COMMANDS)}, not {command!r}")
    passthrough, patterns = _split_passthrough(command, list(ctx.args))
    use_stdin = "-" in patterns
    patterns = [p for p in patterns if p != "-"]
    stdin_lines = sys.stdin.read().splitlines() if use_stdin else None
    found = collect_inputs(patterns, manifest, stdin_lines)
    for pat in found.unmatched:
        info(f"warning: {pat}: matched no file")
    if not found.runs:
        raise UsageError("no input logs (give globs/paths, --manifest FILE or '-' for stdin)")
    if table is not None and table.suffix.lower() != ".parquet":
        raise UsageError(f"--table {table}: must end in .parquet")
    jobs = plan_jobs(found.runs, command, passthrough, out_dir)

    # Bound now: a threaded Dask worker in this process swaps sys.stdout while it runs a job.
    stdout = sys.stdout
    records = []
    show_bar = sys.stderr.isatty()
    progress = task = None
    if show_bar:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
        from .common import stderr_console
        progress = Progress(TextColumn(f"batch {command}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[failed]} failed"), TimeRemainingColumn(),
                            console=stderr_console(), transient=True,
                            redirect_stdout=False, redirect_stderr=False)
    try:
        stream = run_jobs(jobs, executor=executor, workers=workers, scheduler=scheduler, force=force)
        if progress is not None:
            progress.start()
            task = progress.add_task("batch", total=len(jobs), failed=0)
        nfail = 0
        for rec in stream:
            records.append(rec)
            stdout.write(json.dumps(to_jsonable(rec), allow_nan=False) + "\n")
            stdout.flush()
            if rec["status"] == FAILED:
                nfail += 1
                msg = f"{rec['log']}: failed (exit {rec['exit_code']}): {rec['error']}"
                if progress is not None:
                    progress.console.print(msg)
                else:
                    info(msg)
            if progress is not None:
                progress.update(task, advance=1, failed=nfail)
    finally:
        if progress is not None:
            progress.stop()
    if table is not None:
        write_table(records, table)
    nskip = sum(r["status"] == SKIPPED for r in records)
    nfail = sum(r["status"] == FAILED for r in records)
    info(f"batch {command}: {len(records)} log(s), {len(records) - nskip - nfail} ok, "
         f"{nskip} up to date (skipped), {nfail} failed"
         + (f"; table {table}" if table is not None else ""))
    code = exit_code_for(nfail)
    if code:
        raise typer.Exit(code)
