"""Text output of `terrainctl fit` (the results come from commands/fit.py)."""

from __future__ import annotations

import math
from typing import Any

from .common import stdout_console


def _fmt(x: float, nd: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def print_mcr(res: Any) -> None:
    """``res``: the mcr.analysis.McrResult of the fit."""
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


def print_soil(out: dict[str, Any], method: str, theta_m: str) -> None:
    con = stdout_console()
    con.print(f"soil fit ({out['estimator']}) on {out['n_samples']} samples, wheel r={out['wheel']['radius']:g} m b={out['wheel']['width']:g} m")
    con.print(f"  c   = {out['c_kpa']:.3f} kPa   95% CI [{out['ci']['c_kpa'][0]:.3f}, {out['ci']['c_kpa'][1]:.3f}]")
    con.print(f"  phi = {out['phi_deg']:.2f} deg   95% CI [{out['ci']['phi_deg'][0]:.2f}, {out['ci']['phi_deg'][1]:.2f}]")
    con.print(f"  condition number {out['condition_number']:.3g}")
    if method == "wong-reece":
        for k, v in out["params"].items():
            if k not in ("c", "phi"):
                con.print(f"  {k:3s} = {v['value']:.4g} {v['unit']}{'' if v['fitted'] else ' (fixed)'}")
        con.print(f"  linearized ({theta_m}) for comparison: c = {out['linearized']['c_kpa']:.3f} kPa, "
                  f"phi = {out['linearized']['phi_deg']:.2f} deg")
        for w in out["warnings"]:
            con.print(f"  warning: {w}")
    if out.get("truth") is not None:
        con.print(f"  truth (sidecar): c = {out['truth']['c_kpa']:.3f} kPa, phi = {out['truth']['phi_deg']:.2f} deg")


def print_drawbar(out: dict[str, Any]) -> None:
    con = stdout_console()
    con.print(f"drawbar pull on {out['n_samples']} samples; K1 = {out['k1']:.3f}, K2 = {out['k2']:.3f}, "
              f"K3 = {out['k3']:.3f} ({out['calibration_source']})")
    if out["dp_over_w_error"] is not None:
        fo = out["uncorrected"]["first_order"]
        con.print(f"  uncorrected (first order): DP/W error mean {fo['mean']:+.4f} sd {fo['sd']:.4f} "
                  f"({fo['error_percent']:.1f} %)")
        e = out["dp_over_w_error"]
        con.print(f"  corrected:                 DP/W error mean {e['mean']:+.4f} sd {e['sd']:.4f} "
                  f"({out['error_percent']:.1f} %), mean measured DP/W {out['mean_dp_over_w']:.3f}")
