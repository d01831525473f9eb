"""`export`: the channels of a run aligned on one time base, as Parquet or CSV."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UsageError
from .base import Result


@dataclass(frozen=True)
class ExportOptions:
    logs: tuple[Path, ...]
    output: Path                        # .parquet or .csv; "-" for CSV on stdout
    channels: str | None = None         # comma-separated; default: all numeric channels
    rate: float | None = None           # Hz; default: the stamps of the fastest channel
    profile: str | None = None
    msg_dir: Path | None = None
    strict: bool = False


@dataclass
class ExportResult(Result):
    """``table``: the aligned table when ``output`` is "-" (the caller writes it to stdout);
    None once written to a file."""

    table: Any = None


def run_export(opts: ExportOptions) -> ExportResult:
    from ..io import load_log
    from ..io.atomic import atomic_path
    log = load_log(list(opts.logs), opts.profile, opts.msg_dir, strict=opts.strict)
    names = [c.strip() for c in opts.channels.split(",") if c.strip()] if opts.channels else \
        sorted(n for n, c in log.channels.items() if not c.is_label)
    labels = [n for n in names if log.channels.get(n) is not None and log.channels[n].is_label]
    if opts.rate is not None and opts.rate <= 0:
        raise UsageError("--rate must be positive")
    numeric = [n for n in names if n not in labels]
    df = log.aligned(numeric, rate_hz=opts.rate, optional=labels) if numeric else \
        log.aligned(names, rate_hz=opts.rate)
    df = df[["t"] + names]
    doc = {"output": str(opts.output), "rows": len(df), "channels": names}
    if str(opts.output) == "-":
        return ExportResult(doc=doc, table=df)
    suffix = opts.output.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise UsageError(f"{opts.output}: output must end in .parquet or .csv")
    with atomic_path(opts.output) as tmp:
        if suffix == ".parquet":
            df.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False)
    return ExportResult(doc=doc, messages=[f"wrote {opts.output} ({len(df)} rows, {len(names)} channels)"])
