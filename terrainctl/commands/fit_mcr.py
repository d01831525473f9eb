"""`terrainctl fit --model mcr`: MCR curves, noise and slip features of turning logs."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..errors import UsageError
from ..io.atomic import atomic_path
from ..log import Log
from ..mcr.analysis import analyze_mcr
from .base import Notes
from .fit import FitOptions, FitResult


def write_table(df: pd.DataFrame, path: Path) -> None:
    """Parquet for .parquet/.pq, CSV otherwise."""
    suffix = path.suffix.lower()
    with atomic_path(path) as tmp:
        if suffix in (".parquet", ".pq"):
            df.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False)


def log_table_path(path: Path) -> Path:
    """features.parquet -> features.logs.parquet (the per-log table beside the per-segment one)."""
    return path.with_name(f"{path.stem}.logs{path.suffix or '.csv'}")


MAX_PLOTTED_RUNS = 6   # segment figures for the first runs


def run_fit_mcr(runs: list[Log], opts: FitOptions, say: Notes) -> FitResult:
    if opts.side not in ("both", "l", "r"):
        raise UsageError(f"--side must be both, l or r for --model mcr, not {opts.side!r}")
    res = analyze_mcr(runs, side=opts.side)
    for note in res.notes:
        say(f"note: {note}")
    if opts.features is not None:
        out = Path(opts.features)
        write_table(res.segment_table(), out)
        write_table(res.log_table(), log_table_path(out))
        say(f"wrote per-segment features to {out} and per-log features to {log_table_path(out)}")
    if opts.plot is not None:
        from ..report.figures import write_figures
        from ..report.mcr_figures import mcr_figures
        paths = write_figures(mcr_figures(res, MAX_PLOTTED_RUNS, segment_names="run"), opts.plot)
        say(f"wrote {len(paths)} figure(s) to {opts.plot}")
    return FitResult(doc=res.to_dict(), messages=say.lines, mcr=res)
