"""`terrainctl batch COMMAND [options] (GLOB... | --manifest FILE | -)`.

The command's own options pass through unchanged; the batch options are parsed here. Which
tokens are option values and which are inputs is decided from the target command's own
option table, so `batch fit --model mcr 'logs/*.mcap'` needs no separator.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import threading
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterator, Optional

import typer

from ..errors import Interrupted, TerrainctlError, UsageError, interrupts_redelivered
from .app import app
from .common import _printable, handle_errors, info, to_jsonable


def _split_passthrough(command: str, tokens: list[str]) -> tuple[list[str], list[str]]:
    """(the command's option tokens, input patterns) from the tokens batch did not parse."""
    from .naming import renamed_args
    tokens = renamed_args(command, tokens)  # old option spellings, as the commands accept them
    cmd = _command_of(command)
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
        if tok == "--":                 # everything after "--" is an input, whatever its name
            inputs.extend(tokens[i + 1:])
            break
        if tok == "-" or not tok.startswith("-"):
            inputs.append(tok)
            i += 1
            continue
        name = tok.split("=", 1)[0]
        if name not in takes_value and os.path.lexists(tok):
            inputs.append(tok)          # an existing file named like an option: "-dash.csv"
            i += 1
            continue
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


# batch COMMAND -> (cli module, its function turning parsed parameters into the options dataclass)
OPTION_BUILDERS: MappingProxyType[str, tuple[str, str]] = MappingProxyType({
    "info": ("info", "info_options"), "fit": ("fit", "fit_options"),
    "classify": ("classify", "classify_options"), "diagnose": ("diagnose", "diagnose_options"),
    "report": ("report", "report_options")})


def _command_of(command: str) -> Any:
    import typer.main

    from .main import app as root_app
    # Typer ships its own click; only its duck-typed attributes are used here.
    group = typer.main.get_command(root_app)
    cmd = getattr(group, "commands", {}).get(command)
    if cmd is None:
        raise UsageError(f"unknown command {command!r}")
    return cmd


def with_options(jobs: list, command: str) -> list:
    """Each job with its command's options dataclass, parsed from its command line by the
    command's own option table (so a batch job reads its options exactly as the command
    does); a job whose command line does not parse carries the refusal, and fails alone."""
    import importlib
    from dataclasses import replace
    cmd = _command_of(command)
    module, name = OPTION_BUILDERS[command]
    build = getattr(importlib.import_module(f"{__package__}.{module}"), name)
    out = []
    for job in jobs:
        try:
            with cmd.make_context(command, job.argv()[1:]) as ctx:
                out.append(replace(job, options=build(ctx.params)))
        except TerrainctlError as exc:
            out.append(replace(job, refused=(exc.exit_code, _printable(str(exc)))))
        except Exception as exc:  # noqa: BLE001 - click's errors, duck-typed (Typer vendors click)
            if not (hasattr(exc, "format_message") and isinstance(getattr(exc, "exit_code", None), int)):
                raise
            message = f"{type(exc).__name__}: {exc.format_message()}"
            out.append(replace(job, refused=(exc.exit_code or 1, _printable(message))))
    return out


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
    json_out: bool = typer.Option(False, "--json", help="NDJSON (one JSON record per log) even on a terminal; piped output is always NDJSON."),
) -> None:
    """Run a command over many logs in parallel. A table on a terminal; NDJSON (one line per
    log) when piped or with --json.

    Inputs: globs/paths, --manifest FILE, or '-' to read paths from stdin. A failing log is
    reported and the others go on; the exit code is the number of failed logs (capped at 125).
    Per-log outputs and resuming with --out-dir; "{log}" in an option value is the log's name.

    Example: terrainctl batch fit --model mcr 'logs/*.mcap' -j 4 --out-dir fits --table fits.parquet
    """
    from ..batch import FAILED, SKIPPED, collect_inputs, exit_code_for, plan_jobs, write_table
    from ..io.atomic import check_not_input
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
    for why in found.skipped:
        info(f"warning: {why}")
    if not found.runs:
        raise UsageError("no input logs (give globs/paths, --manifest FILE or '-' for stdin)")
    if table is not None and table.suffix.lower() != ".parquet":
        raise UsageError(f"--table {table}: must end in .parquet")
    jobs = with_options(plan_jobs(found.runs, command, passthrough, out_dir), command)

    inputs = [str(p) for run in found.runs for p in run]
    if manifest is not None:
        inputs.append(str(manifest))
    for out in (table, out_dir):
        if out is not None:
            check_not_input(out, f"{'--table' if out is table else '--out-dir'} {out}", inputs)
    # Bound now: a threaded Dask worker in this process swaps sys.stdout while it runs a job.
    stdout = sys.stdout
    ndjson = json_out or not stdout.isatty()
    records: list[dict] = []
    stopped = None
    with _stopping_signals():
        try:
            _run_and_stream(jobs, records, stdout, ndjson, command,
                            dict(executor=executor, workers=workers, scheduler=scheduler, force=force))
        except Interrupted as exc:
            stopped = exc
    if not ndjson:
        _print_table(records, command)
    if table is not None:
        write_table(records, table)
    nskip = sum(r["status"] == SKIPPED for r in records)
    nfail = sum(r["status"] == FAILED for r in records)
    info(f"batch {command}: {len(records)} log(s), {len(records) - nskip - nfail} ok, "
         f"{nskip} up to date (skipped), {nfail} failed"
         + (f"; table {table}" if table is not None else ""))
    if stopped is not None:
        info(f"batch {command}: stopped by {stopped} after {len(records)} of {len(jobs)} log(s); "
             "workers terminated, finished results kept")
        raise typer.Exit(stopped.exit_code)
    code = exit_code_for(nfail)
    if code:
        raise typer.Exit(code)


@contextlib.contextmanager
def _stopping_signals() -> Iterator[None]:
    """SIGINT/SIGTERM/SIGHUP stop the batch: the running loop unwinds (workers terminated),
    what finished is written, and the exit code is 128 + the signal."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum: int, _frame: Any) -> None:
        raise Interrupted(signum)
    old = {sig: signal.signal(sig, _raise) for sig in _STOP_SIGNALS}
    try:
        with interrupts_redelivered():
            yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Stop signals arriving inside are delivered when it ends (POSIX; elsewhere a no-op)."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _run_and_stream(jobs: list, records: list[dict], stdout: Any, ndjson: bool, command: str,
                    run_opts: dict[str, Any]) -> None:
    from ..batch import FAILED, run_jobs
    show_bar = sys.stderr.isatty()
    progress = task = None
    if show_bar:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
        from .common import stderr_console
        progress = Progress(TextColumn(f"batch {command}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[failed]} failed"), TimeRemainingColumn(),
                            console=stderr_console(), transient=True,
                            redirect_stdout=False, redirect_stderr=False)

    def say(msg: str) -> None:
        if progress is not None:
            progress.console.print(msg, markup=False, highlight=False)
        else:
            info(msg)
    stream = run_jobs(jobs, notify=say, **run_opts)
    try:
        if progress is not None:
            progress.start()
            task = progress.add_task("batch", total=len(jobs), failed=0)
        nfail = 0
        for rec in stream:
            # A stop signal between keeping a record and printing it would put a log in the
            # table that the NDJSON stream never showed: the two happen with the signals held.
            with _signals_held():
                records.append(rec)
                if ndjson:
                    stdout.write(json.dumps(to_jsonable(rec), allow_nan=False) + "\n")
                    stdout.flush()
            if rec["status"] == FAILED:
                nfail += 1
                say(f"{rec['log']}: failed (exit {rec['exit_code']}): {rec['error']}")
            if progress is not None:
                progress.update(task, advance=1, failed=nfail)
    finally:
        if hasattr(stream, "close"):
            stream.close()          # an interrupted pool terminates its workers here
        if progress is not None:
            progress.stop()


def _print_table(records: list[dict], command: str) -> None:
    """On a terminal: one line per log (NDJSON is for pipes and --json)."""
    from .common import make_table, stdout_console
    t = make_table("log", "status", "exit", "time (s)", "output / error", title=f"batch {command}")
    for rec in sorted(records, key=lambda r: r["log"]):
        detail = rec["error"] if rec["status"] == "failed" else (rec.get("output") or "")
        t.add_row(rec["log"], rec["status"], str(rec["exit_code"]),
                  f"{rec.get('duration_s') or 0.0:.2f}", detail or "")
    stdout_console().print(t)
