"""The MCR figures, drawn from the stored fits of ``analyze_mcr`` (never re-fitted), pyplot-free,
rates in rad/s like the text and the JSON. Used by the report's MCR section and by
``terrainctl fit --model mcr --plot DIR``, so a figure cannot disagree with the numbers printed
beside it.

Captions are written from the data shown (which terrains, which is noisiest, where the slip
sign is), not from the paper's findings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..formatting import num
from .figures import mark_categorical, new_figure, render, thin
from .model import FigureBlock

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
# The exponential is drawn wide and light, the cubic narrow, dark and on top: the two curves
# nearly coincide, and a dashed line of the same width under a solid one cannot be seen.
EXP_STYLE = {"lw": 3.2, "alpha": 0.45, "zorder": 3}
CUBIC_STYLE = {"lw": 1.3, "ls": (0, (4, 2)), "zorder": 4}


def _darker(color: str) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb
    return tuple(0.6 * c for c in to_rgb(color))


def _names(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def curves_figure(res: Any, d: dict) -> FigureBlock:
    from ..mcr.models import mcr_cubic, mcr_exponential

    sm = res.samples
    fig, axes = new_figure(7.0, 4.2)
    ax = axes[0, 0]
    groups = d["by_terrain"]
    wmax = float(np.nanmax(np.abs(sm["omega"]))) if len(sm) else 1.0
    grid = np.linspace(0.0, wmax, 200)
    unidentified = []
    for k, g in enumerate(groups):
        col = COLORS[k % len(COLORS)]
        sel = (sm["terrain"] == g["terrain"]).to_numpy()
        w, i = thin(np.abs(sm["omega"].to_numpy()[sel]), sm["current"].to_numpy()[sel], max_points=1500)
        ax.scatter(w, i, s=3, alpha=0.25, color=col, zorder=2)
        e, c = (g["fits"] or {}).get("exponential"), (g["fits"] or {}).get("cubic")
        if e and not e.get("identifiable", True):
            # a step at |w| = 0 that would set the axis range: left out, and the legend says so
            unidentified.append(g["terrain"])
            ax.plot([], [], color=col, lw=1.8, ls=":", label=f"{g['terrain']}: exponential not identified")
        elif e:
            ax.plot(grid, mcr_exponential(grid, e["i_max"], e["k"], e["i0"]), color=col,
                    label=f"{g['terrain']}: exponential, K {num(e['k'])} rad/s", **EXP_STYLE)
        if c:
            ax.plot(grid, mcr_cubic(grid, c["coef"]), color=_darker(col),
                    label=f"{g['terrain']}: cubic", **CUBIC_STYLE)
    ax.set_xlabel("rate of turn |w| (rad/s)")
    ax.set_ylabel("average motor current I (A)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    terrains = [g["terrain"] for g in groups] or ["all"]
    left_out = (f" The exponential is left out for {_names(unidentified)}: the rates never "
                "saturate there, so K is not identified." if unidentified else "")
    return render(fig, "mcr_curves",
                  f"MCR curves on {_names(terrains)}: average motor current against rate of turn "
                  "in the increasing-rate segments; points are samples, wide light lines the "
                  "exponential fit, dark dashed lines the cubic fit (after Ojeda et al., Figs "
                  f"13-14).{left_out}")


def _noise_caption(groups: list[dict]) -> str:
    vals = [(g["noise_std"], g["terrain"]) for g in groups if g["noise_std"] is not None]
    text = "Noise of the motor current about the cubic MCR curve (Eq 7) per terrain"
    if len(vals) >= 2:
        (lo, lo_t), (hi, hi_t) = min(vals), max(vals)
        text += (f": {hi_t} is the noisiest ({num(hi)} A), {lo_t} the quietest ({num(lo)} A), "
                 f"a ratio of {num(hi / lo, '.2g')}" if lo > 0 else "")
    elif vals:
        text += f": {num(vals[0][0])} A on {vals[0][1]}"
    return text + " (after Ojeda et al., Fig 15)."


def noise_figure(d: dict) -> FigureBlock:
    groups = d["by_terrain"]
    fig, axes = new_figure(5.5, 3.0)
    ax = axes[0, 0]
    names = [g["terrain"] for g in groups]
    vals = [g["noise_std"] if g["noise_std"] is not None else np.nan for g in groups]
    ax.bar(range(len(names)), vals, color=[COLORS[k % len(COLORS)] for k in range(len(names))])
    ax.set_xticks(range(len(names)), names)
    ax.set_xlabel("terrain")
    ax.set_ylabel("noise delta = std(I_cubic - I) (A)")
    mark_categorical(ax, "x")
    ax.grid(alpha=0.3, axis="y")
    return render(fig, "mcr_noise", _noise_caption(groups))


def _slip_caption(groups: list[dict]) -> str:
    sand, skid = [], []
    for g in groups:
        sf = g.get("slip_features") or {}
        lo, hi = sf.get("slip_low_freq"), sf.get("slip_high_freq")
        if lo is None or hi is None or not (np.isfinite(lo) and np.isfinite(hi)):
            continue
        (sand if lo < 0 and hi < 0 else skid if lo > 0 else []).append(g["terrain"])
    text = ("Slip at the rate peaks against the frequency of the rate command (Eq 8): "
            "w_diff > 0 the encoders missed rotation (skid), w_diff < 0 they registered more "
            "(slip).")
    if sand:
        text += f" {_names(sand)} slip{'s' if len(sand) == 1 else ''} at low and high frequency (the sand signature)."
    if skid:
        text += f" {_names(skid)} skid{'s' if len(skid) == 1 else ''} at low frequency."
    return text + " (After Ojeda et al., Fig 16.)"


def slip_figure(res: Any, d: dict) -> FigureBlock:
    fig, axes = new_figure(7.0, 3.6)
    ax = axes[0, 0]
    terr_of_run = {r.run: r.terrain for r in res.runs}
    terrains = sorted({terr_of_run.get(p["run"], "unknown") for p in d["slip"]})
    for k, terr in enumerate(terrains):
        col = COLORS[k % len(COLORS)]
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
    return render(fig, "mcr_slip", _slip_caption(d["by_terrain"]))


def segments_figure(run: Any, name: str) -> FigureBlock:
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
    return render(fig, name,
                  f"Run {run.run}: gyro rate of turn with the increasing-rate segments shaded "
                  f"(green: used, {kept}; orange: first turn after a rest, excluded for static "
                  f"friction; red: rejected). Segmentation kind: {seg.kind}, gyro bias "
                  f"{seg.bias:.4f} rad/s removed.")


def _stem(run_name: str) -> str:
    name = Path(run_name).name if Path(run_name).is_absolute() else run_name
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:80]


def mcr_figures(res: Any, max_segment_runs: int, segment_names: str = "index") -> list[FigureBlock]:
    """Curves, noise, slip (when there are peaks) and the segments of the first runs.
    ``segment_names``: "index" (mcr_segments_0, ...) or "run" (mcr_segments_<log name>)."""
    d = res.to_dict()
    figs = [curves_figure(res, d)]
    if d["by_terrain"]:
        figs.append(noise_figure(d))
    if d["slip"]:
        figs.append(slip_figure(res, d))
    used: set[str] = set()
    for k, run in enumerate(res.runs[:max_segment_runs]):
        name = f"mcr_segments_{k}" if segment_names == "index" else f"mcr_segments_{_stem(run.run)}"
        if name in used:
            name = f"{name}_{k}"
        used.add(name)
        figs.append(segments_figure(run, name))
    return figs
