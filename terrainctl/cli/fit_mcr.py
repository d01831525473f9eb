"""`terrainctl fit --model mcr`: MCR curves, noise and slip features of turning logs."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from ..errors import UsageError
from ..io.atomic import atomic_path
from ..log import Log
from ..mcr.analysis import McrResult, analyze_mcr
from .common import emit_json, info, stdout_console
from .fit import FitOptions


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


def _fmt(x: float, nd: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def _print_human(res: McrResult) -> None:
    console = stdout_console()

    class _Plain:
        @staticmethod
        def print(text: str) -> None:
            console.print(text, markup=False, highlight=False)

    con = _Plain()
    e, c = res.fits.exponential, res.fits.cubic
    con.print(f"MCR fit: {res.segments} increasing-rate segments, {res.fits.n} samples, "
              f"{len(res.runs)} run(s), side={res.side}")
    if e is not None:
        con.print(f"  exponential  I = I0 + Imax (1 - exp(-|w|/K)):  I0 = {_fmt(e.i0)} A, "
                  f"Imax = {_fmt(e.i_max)} ± {_fmt(e.stderr.get('i_max'))} A, "
                  f"K = {_fmt(e.k)} ± {_fmt(e.stderr.get('k'))} rad/s; "
                  f"RMSE {_fmt(e.rmse)} A, fit {_fmt(e.fit_percent, 1)} %"
                  + ("" if e.identifiable else "  [not identified: the rates never saturate]"))
    if c is not None:
        con.print("  cubic (Eq 6) [k3, k2, k1, k0] = [" + ", ".join(_fmt(v, 4) for v in c.coef)
                  + f"], RMSE {_fmt(c.rmse)} A")
    for name, f in (("left", res.fits_left), ("right", res.fits_right)):
        if f is not None and f.exponential is not None:
            con.print(f"  {name:5s} turns: Imax = {_fmt(f.exponential.i_max)} A, "
                      f"K = {_fmt(f.exponential.k)} rad/s, n = {f.n}"
                      + ("" if f.exponential.identifiable else "  [not identified]"))
    con.print(f"  noise delta = std(I_cubic - I) = {_fmt(res.noise_std, 4)} A")
    sf = res.slip_features
    if res.slip:
        sig = sf.get("sand_signature")
        con.print(f"  slip w_gyro - w_odo at peaks: low-frequency mean {_fmt(sf['slip_low_freq'], 4)}, "
                  f"high-frequency mean {_fmt(sf['slip_high_freq'], 4)} rad/s"
                  + ("; sand signature (slip at low and high frequency)" if sig == 1.0 else ""))
    if len(res.by_speed) > 1:
        for g in res.by_speed:
            ex = g["fits"]["exponential"] or {}
            con.print(f"  speed {g['speed']:.3f} m/s: {g['segments']} segments, "
                      f"Imax {_fmt(ex.get('i_max'))} A, K {_fmt(ex.get('k'))} rad/s, "
                      f"noise {_fmt(g['noise_std'], 4)} A"
                      + ("" if ex.get("identifiable", True) else " [not identified]"))
    if len(res.by_terrain) > 1:
        for g in res.by_terrain:
            ex = g["fits"]["exponential"] or {}
            con.print(f"  terrain {g['terrain']}: {len(g['runs'])} run(s), Imax {_fmt(ex.get('i_max'))} A, "
                      f"K {_fmt(ex.get('k'))} rad/s, noise {_fmt(g['noise_std'], 4)} A"
                      + ("" if ex.get("identifiable", True) else " [not identified]"))


MAX_PLOTTED_RUNS = 6   # segment figures for the first runs


def run_fit_mcr(runs: list[Log], opts: FitOptions) -> None:
    if opts.side not in ("both", "l", "r"):
        raise UsageError(f"--side must be both, l or r for --model mcr, not {opts.side!r}")
    res = analyze_mcr(runs, side=opts.side)
    for note in res.notes:
        info(f"note: {note}")
    if opts.features_out is not None:
        out = Path(opts.features_out)
        write_table(res.segment_table(), out)
        write_table(res.log_table(), log_table_path(out))
        info(f"wrote per-segment features to {out} and per-log features to {log_table_path(out)}")
    if opts.plot_dir is not None:
        from ..report.figures import write_figures
        from ..report.mcr_figures import mcr_figures
        paths = write_figures(mcr_figures(res, MAX_PLOTTED_RUNS, segment_names="run"), opts.plot_dir)
        info(f"wrote {len(paths)} figure(s) to {opts.plot_dir}")
    if opts.json:
        emit_json(res.to_dict())
    else:
        _print_human(res)
