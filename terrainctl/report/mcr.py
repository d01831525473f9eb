"""MCR section: motor current vs rate of turn per terrain with the exponential and cubic fits,
noise per terrain and slip against command frequency (the style of Ojeda et al. Figs 13-16),
and the increasing-rate segments found in each run.

Everything computed is terrainctl.mcr's ``analyze_mcr``; this module arranges it, the figures
are report/mcr_figures.py (shared with `fit --plot`).
"""

from __future__ import annotations

from typing import Any

from ..formatting import num, plus_minus
from ..log import Log
from .mcr_figures import mcr_figures
from .model import Section, Table

MAX_SEGMENT_PLOTS = 3


def _has_mcr(log: Log) -> bool:
    return log.has("gyro_z") and any(n.startswith("motor_current_") for n in log.channels)


def applicable(runs: list[Log], opts: Any) -> str | None:
    if any(_has_mcr(r) for r in runs):
        return None
    return "needs gyro_z and motor_current_<side> channels"


def _exp_value(e: dict | None, key: str, with_err: bool) -> str:
    """An exponential-fit number for a table; '(not identified)' when the rates never saturate,
    so a K of 1e-4 rad/s is not read as a measurement."""
    if not e:
        return "-"
    text = plus_minus(e[key], e["stderr"].get(key)) if with_err else num(e[key])
    return text if e.get("identifiable", True) else f"{text} (not identified)"


def _slip_text(sf: dict) -> str:
    if not sf:
        return "-"
    sand = sf.get("sand_signature")
    return (f"low f {num(sf.get('slip_low_freq'))}, high f {num(sf.get('slip_high_freq'))} rad/s"
            + ("; sand signature" if sand and float(sand) > 0 else ""))


def build(runs: list[Log], opts: Any) -> Section:
    from ..mcr.analysis import analyze_mcr

    sec = Section(key="mcr", title="MCR curves: motor current vs rate of turn")
    res = analyze_mcr([r for r in runs if _has_mcr(r)])
    d = res.to_dict()
    sec.paragraphs.append(
        f"{d['segments']} increasing-rate segment(s) in {len(res.runs)} run(s); "
        f"{res.fits.n} current samples (both sides averaged: side = {d['side']}). "
        f"Curves: exponential I = i0 + I_max (1 - exp(-|w|/K)) and the cubic of Eq 6; noise "
        f"delta = std(I_cubic - I) (Eq 7); slip w_diff = w_gyro - w_odo at the rate peaks (Eq 8).")
    rows = []
    for label, fits in (("pooled", d["fits"]), ("left turns", d["fits"]["left"]),
                        ("right turns", d["fits"]["right"])):
        if not fits:
            continue
        e, c = fits.get("exponential"), fits.get("cubic")
        rows.append([label, fits.get("n", "-"),
                     _exp_value(e, "i_max", True), _exp_value(e, "k", True),
                     num(e["i0"]) if e else "-", num(e["rmse"]) if e else "-",
                     num(e["fit_percent"], ".1f") if e else "-",
                     ", ".join(num(x) for x in c["coef"]) if c else "-",
                     num(c["rmse"]) if c else "-"])
    sec.tables.append(Table(["data", "samples", "I_max (A)", "K (rad/s)", "i0 (A)", "RMSE exp (A)",
                             "fit exp (%)", "cubic k3, k2, k1, k0", "RMSE cubic (A)"], rows,
                            caption="MCR curve fits with standard errors; fit % = 100 (1 - NRMSE)."))
    trows = []
    for g in d["by_terrain"]:
        e = (g["fits"] or {}).get("exponential")
        sf = g.get("slip_features") or {}
        trows.append([g["terrain"], len(g["runs"]), g["segments"],
                      _exp_value(e, "i_max", False), _exp_value(e, "k", False),
                      num(e["fit_percent"], ".1f") if e else "-", num(g["noise_std"]),
                      _slip_text(sf)])
    if trows:
        sec.tables.append(Table(["terrain", "runs", "segments", "I_max (A)", "K (rad/s)",
                                 "fit exp (%)", "noise delta (A)", "w_diff at low / high frequency"], trows,
                                caption="Per terrain (from the terrain "
                                        "channel or the folder name)."))
    if d["by_speed"] and len(d["by_speed"]) > 1:
        srows = []
        for g in d["by_speed"]:
            e = (g["fits"] or {}).get("exponential")
            srows.append([num(g["speed"]), g["segments"], _exp_value(e, "i_max", False),
                          _exp_value(e, "k", False), num(g["noise_std"])])
        sec.tables.append(Table(["speed (m/s)", "segments", "I_max (A)", "K (rad/s)",
                                 "noise delta (A)"], srows,
                                caption="Per linear-speed group (lower speed needs more torque "
                                        "to turn)."))
    if res.notes:
        sec.paragraphs.append("Notes: " + "; ".join(res.notes[:8])
                              + (f" (and {len(res.notes) - 8} more)" if len(res.notes) > 8 else ""))
    sec.figures.extend(mcr_figures(res, MAX_SEGMENT_PLOTS))
    return sec

