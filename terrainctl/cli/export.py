"""`terrainctl export`: the aligned canonical table for pipelines."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from .app import app
from .common import MSG_DIR_OPT, PROFILE_OPT, handle_errors, info
from .common import STRICT_OPT


@app.command("export")
@handle_errors
def export_cmd(
    logs: list[Path] = typer.Argument(..., help="Log file(s) forming one run."),
    channels: Optional[str] = typer.Option(None, "--channels", "-c", help="Comma-separated channels (default: all numeric)."),
    output: Path = typer.Option(..., "--output", "-o", help="OUT.parquet or OUT.csv ('-' for CSV on stdout)."),
    rate: Optional[float] = typer.Option(None, "--rate", help="Resample on a uniform grid at this rate (Hz); default: stamps of the fastest channel."),
    profile: Optional[str] = PROFILE_OPT,
    msg_dir: Optional[Path] = MSG_DIR_OPT,
    strict: bool = STRICT_OPT,
) -> None:
    """Write the channels aligned on one time base. No extrapolation; gaps are left as NaN."""
    from ..commands.export import ExportOptions, run_export
    res = run_export(ExportOptions(logs=tuple(logs), output=output, channels=channels, rate=rate,
                                   profile=profile, msg_dir=msg_dir, strict=strict))
    if res.table is not None:
        res.table.to_csv(sys.stdout, index=False)
    for line in res.messages:
        info(line)
