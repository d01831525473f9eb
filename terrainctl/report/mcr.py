"""MCR section: motor current vs rate of turn per terrain with the exponential and cubic fits,
noise per terrain and slip against command frequency (the style of Ojeda et al. Figs 13-16),
and the increasing-rate segments found in each run.

Everything computed is terrainctl.mcr's ``analyze_mcr``; this module arranges and plots it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..log import Log
from .figures import mark_categorical, new_figure, render, thin
from .model import Section, Table

MAX_SEGMENT_PLOTS = 3
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def _has_mcr(log: Log) -> bool:
    return log.has("gyro_z") and any(n.startswith("motor_current_") for n in log.channels)


def applicable(runs: list[Log], opts: Any) -> str | None:
    if any(_has_mcr(r) for r in runs):
        return None
    return "needs gyro_z and motor_current_<side> channels"


def _f(x: Any, spec: str = ".3g") -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "-"
    return format(v, spec) if np.isfinite(v) else "-"


def _pm(value: Any, err: Any, spec: str = ".3g") -> str:
    e = _f(err, spec)
    return _f(value, spec) + ("" if e == "-" else f" ± {e}")


def _exp_value(e: dict | None, key: str, with_err: bool) -> str:
    """An exponential-fit number for a table; '(not identified)' when the rates never saturate,
    so a K of 1e-4 rad/s is not read as a measurement."""
    if not e:
        return "-"
    text = _pm(e[key], e["stderr"].get(key)) if with_err else _f(e[key])
    return text if e.get("identifiable", True) else f"{text} (not identified)"


def _slip_text(sf: dict) -> str:
    if not sf:
        return "-"
    sand = sf.get("sand_signature")
    return (f"low f {_f(sf.get('slip_low_freq'))}, high f {_f(sf.get('slip_high_freq'))} rad/s"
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
                     _f(e["i0"]) if e else "-", _f(e["rmse"]) if e else "-",
                     _f(e["fit_percent"], ".1f") if e else "-",
                     ", ".join(_f(x) for x in c["coef"]) if c else "-",
                     _f(c["rmse"]) if c else "-"])
    sec.tables.append(Table(["data", "samples", "I_max (A)", "K (rad/s)", "i0 (A)", "RMSE exp (A)",
                             "fit exp (%)", "cubic k3, k2, k1, k0", "RMSE cubic (A)"], rows,
                            caption="MCR curve fits with standard errors; fit % = 100 (1 - NRMSE)."))
    trows = []
    for g in d["by_terrain"]:
        e = (g["fits"] or {}).get("exponential")
        sf = g.get("slip_features") or {}
        trows.append([g["terrain"], len(g["runs"]), g["segments"],
                      _exp_value(e, "i_max", False), _exp_value(e, "k", False),
                      _f(e["fit_percent"], ".1f") if e else "-", _f(g["noise_std"]),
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
            srows.append([_f(g["speed"]), g["segments"], _exp_value(e, "i_max", False),
                          _exp_value(e, "k", False), _f(g["noise_std"])])
        sec.tables.append(Table(["speed (m/s)", "segments", "I_max (A)", "K (rad/s)",
                                 "noise delta (A)"], srows,
                                caption="Per linear-speed group (lower speed needs more torque "
                                        "to turn)."))
    if res.notes:
        sec.paragraphs.append("Notes: " + "; ".join(res.notes[:8])
                              + (f" (and {len(res.notes) - 8} more)" if len(res.notes) > 8 else ""))
    sec.figures.append(_curves_figure(res, d))
    if len(d["by_terrain"]) >= 1:
        sec.figures.append(_noise_figure(d))
    if d["slip"]:
        sec.figures.append(_slip_figure(res, d))
    for k, run in enumerate(res.runs[:MAX_SEGMENT_PLOTS]):
        sec.figures.append(_segments_figure(k, run))
    return sec


def _curves_figure(res, d: dict):
    from ..mcr.models import mcr_cubic, mcr_exponential

    sm = res.samples
    fig, axes = new_figure(7.0, 4.2)
    ax = axes[0, 0]
    terrains = [g["terrain"] for g in d["by_terrain"]] or ["all"]
    wmax = float(np.nanmax(np.abs(sm["omega"]))) if len(sm) else 1.0
    grid = np.linspace(0.0, wmax, 200)
    for k, g in enumerate(d["by_terrain"]):
        col = _COLORS[k % len(_COLORS)]
        sel = (sm["terrain"] == g["terrain"]).to_numpy()
        w, i = thin(np.abs(sm["omega"].to_numpy()[sel]), sm["current"].to_numpy()[sel], max_points=1500)
        ax.scatter(w, i, s=3, alpha=0.25, color=col)
        e, c = (g["fits"] or {}).get("exponential"), (g["fits"] or {}).get("cubic")
        if e and not e.get("identifiable", True):
            # a step at |w| = 0 that would set the axis range: left out, and the legend says so
            ax.plot([], [], color=col, lw=1.8, ls=":",
                    label=f"{g['terrain']}: exponential not identified")
        elif e:
            ax.plot(grid, mcr_exponential(grid, e["i_max"], e["k"], e["i0"]), color=col, lw=1.8,
                    label=f"{g['terrain']}: exponential")
        if c:
            ax.plot(grid, mcr_cubic(grid, c["coef"]), color=col, lw=1.0, ls="--",
                    label=f"{g['terrain']}: cubic")
    ax.set_xlabel("rate of turn |w| (rad/s)")
    ax.set_ylabel("average motor current I (A)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    return render(fig, "mcr_curves",
                  "MCR curves: average motor current against rate of turn in the increasing-rate "
                  f"segments, per terrain ({', '.join(terrains)}); points are samples, solid lines "
                  "the exponential fit (left out where the data do not identify it), dashed lines the cubic "
                  "fit (after Ojeda et al., Figs 13-14).")


def _noise_figure(d: dict):
    groups = d["by_terrain"]
    fig, axes = new_figure(5.5, 3.0)
    ax = axes[0, 0]
    names = [g["terrain"] for g in groups]
    vals = [g["noise_std"] if g["noise_std"] is not None else np.nan for g in groups]
    ax.bar(range(len(names)), vals, color=[_COLORS[k % len(_COLORS)] for k in range(len(names))])
    ax.set_xticks(range(len(names)), names)
    ax.set_xlabel("terrain")
    ax.set_ylabel("noise delta = std(I_cubic - I) (A)")
    mark_categorical(ax, "x")
    ax.grid(alpha=0.3, axis="y")
    return render(fig, "mcr_noise",
                  "Noise of the motor current about the cubic MCR curve (Eq 7) per terrain "
                  "(after Ojeda et al., Fig 15: gravel about twice sand or dirt).")


def _slip_figure(res, d: dict):
    fig, axes = new_figure(7.0, 3.6)
    ax = axes[0, 0]
    terr_of_run = {r.run: r.terrain for r in res.runs}
    terrains = sorted({terr_of_run.get(p["run"], "unknown") for p in d["slip"]})
    for k, terr in enumerate(terrains):
        col = _COLORS[k % len(_COLORS)]
        for direction, marker in (("left", "^"), ("right", "v")):
            pts = [p for p in d["slip"] if terr_of_run.get(p["run"], "unknown") == terr
                   and p["direction"] == direction]
            if not pts:
                continue
            f = np.array([p["frequency_hz"] for p in pts], dtype=float)
            w = np.array([p["omega_diff"] for p in pts], dtype=float)
            ax.scatter(f, w, s=14, marker=marker, color=col, alpha=0.8,
                       label=f"{terr} ({direction})")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("command frequency (Hz)")
    ax.set_ylabel("w_diff = w_gyro - w_odo (rad/s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return render(fig, "mcr_slip",
                  "Slip at the rate peaks against the frequency of the rate command (Eq 8): "
                  "w_diff > 0 the encoders missed rotation (skid), w_diff < 0 slippage "
                  "(after Ojeda et al., Fig 16; sand slips at low and high frequency).")


def _segments_figure(k: int, run):
    seg = run.data.segmentation
    t0 = float(seg.t[0]) if seg.t.size else 0.0
    fig, axes = new_figure(7.0, 2.6)
    ax = axes[0, 0]
    t, r = thin(seg.t - t0, seg.rate)
    ax.plot(t, r, lw=0.6, color="k", label="gyro rate (bias removed)")
    for s in seg.segments:
        col = "tab:green" if s.kept and not s.after_rest else ("tab:orange" if s.kept else "tab:red")
        ax.axvspan(s.start_s - t0, s.end_s - t0, color=col, alpha=0.25, lw=0)
    ax.set_xlabel("time since log start (s)")
    ax.set_ylabel("rate of turn w (rad/s)")
    ax.grid(alpha=0.3)
    kept = len(seg.kept(False))
    return render(fig, f"mcr_segments_{k}",
                  f"Run {run.run}: gyro rate of turn with the increasing-rate segments shaded "
                  f"(green: used, {kept}; orange: first turn after a rest, excluded for static "
                  f"friction; red: rejected). Segmentation kind: {seg.kind}, gyro bias "
                  f"{seg.bias:.4f} rad/s removed.")
