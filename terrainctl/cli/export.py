"""`terrainctl export`: the aligned canonical table for pipelines."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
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
    from ..io import load_log
    from ..io.atomic import atomic_path
    log = load_log(logs, profile, msg_dir, strict=strict)
    names = [c.strip() for c in channels.split(",") if c.strip()] if channels else \
        sorted(n for n, c in log.channels.items() if not c.is_label)
    labels = [n for n in names if log.channels.get(n) is not None and log.channels[n].is_label]
    if rate is not None and rate <= 0:
        raise UsageError("--rate must be positive")
    numeric = [n for n in names if n not in labels]
    df = log.aligned(numeric, rate_hz=rate, optional=labels) if numeric else log.aligned(names, rate_hz=rate)
    df = df[["t"] + names]
    if str(output) == "-":
        df.to_csv(sys.stdout, index=False)
        return
    suffix = output.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise UsageError(f"{output}: output must end in .parquet or .csv")
    with atomic_path(output) as tmp:
        if suffix == ".parquet":
            df.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False)
    info(f"wrote {output} ({len(df)} rows, {len(names)} channels)")
