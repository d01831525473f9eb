"""Figures of an MCR analysis (matplotlib, Agg): the paper's Figs 10 and 13-16 in spirit.

- rate trace of each run with the kept increasing-rate segments shaded;
- MCR data points with the fitted exponential and cubic, one panel colour per terrain;
- noise delta (Eq 7) per terrain (per run, to show the spread as in Fig 15);
- w_diff at the rate peaks vs command frequency (Fig 16).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from .analysis import McrResult, average_sides, fit_curves
from .models import mcr_cubic, mcr_exponential

_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
            "tab:pink", "tab:gray", "tab:olive", "tab:cyan"]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    _plt().close(fig)
    return path


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:80]


def plot_segments(result: McrResult, out_dir: Path, max_runs: int = 6,
                  max_span_s: float = 60.0) -> list[Path]:
    """Rate of turn (bias removed) with kept segments shaded green, rejected ones grey."""
    plt = _plt()
    paths: list[Path] = []
    for r in result.runs[:max_runs]:
        seg = r.data.segmentation
        t0 = float(seg.t[0]) if seg.t.size else 0.0
        t1 = min(float(seg.t[-1]) if seg.t.size else 0.0, t0 + max_span_s)
        m = (seg.t >= t0) & (seg.t <= t1)
        fig, ax = plt.subplots(figsize=(9, 3.2))
        ax.plot(seg.t[m], np.degrees(seg.rate[m]), lw=0.7, color="k", label="gyro z - bias")
        if r.log.has("cmd_yaw_rate"):
            c = r.log.channels["cmd_yaw_rate"]
            mc = (c.t >= t0) & (c.t <= t1)
            ax.step(c.t[mc], np.degrees(c.v[mc]), where="post", lw=0.7, color="tab:blue",
                    alpha=0.7, label="command")
        for s in seg.segments:
            if s.end_s < t0 or s.start_s > t1:
                continue
            use = s.kept and not s.after_rest
            ax.axvspan(s.start_s, s.end_s, color="tab:green" if use else "0.7",
                       alpha=0.3 if use else 0.25, lw=0)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("rate of turn (deg/s)")
        ax.set_title(f"{r.run}: {len(seg.kept(False))} kept increasing-rate segments "
                     f"(shaded green; grey = rejected or after rest)", fontsize=9)
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        # File named after the log's own name (not its full path); runs sharing a name get a suffix.
        stem = _safe(Path(r.run).name if Path(r.run).is_absolute() else r.run)
        target = out_dir / f"mcr_segments_{stem}.png"
        if target in paths:
            target = out_dir / f"mcr_segments_{stem}_{len(paths)}.png"
        paths.append(_save(fig, target))
    return paths


def plot_curves(result: McrResult, out_dir: Path) -> Path:
    """Fig 13 style: (|w|, I) points and the fitted curves per terrain."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    sm = result.samples
    for k, (terr, g) in enumerate(sm.groupby("terrain", sort=True)):
        col = _COLOURS[k % len(_COLOURS)]
        w = np.abs(g["omega"].to_numpy())
        i = g["current"].to_numpy()
        step = max(1, len(w) // 3000)
        ax.plot(np.degrees(w[::step]), i[::step], ".", ms=2, color=col, alpha=0.35)
        cf = fit_curves(g["omega"].to_numpy(), i)
        ww = np.linspace(0, float(np.max(w)), 200)
        # An unidentified exponential (K at its limit) is a step at |w| = 0 that would set the
        # axis range and look like a result: leave it out and say so.
        if cf.exponential is not None and not cf.exponential.identifiable:
            ax.plot([], [], color=col, lw=2, ls=":", label=f"{terr}: exponential not identified (cubic only)")
        elif cf.exponential is not None:
            e = cf.exponential
            ax.plot(np.degrees(ww), mcr_exponential(ww, e.i_max, e.k, e.i0), color=col, lw=2,
                    label=f"{terr}: I0={e.i0:.2f} A, Imax={e.i_max:.2f}±{e.stderr.get('i_max', np.nan):.2f} A, "
                          f"K={np.degrees(e.k):.1f} deg/s")
        if cf.cubic is not None:
            ax.plot(np.degrees(ww), mcr_cubic(ww, cf.cubic.coef), color=col, lw=1, ls="--")
    ax.set_xlabel("|rate of turn| from gyro (deg/s)")
    ax.set_ylabel("average motor current (A)")
    ax.set_title("MCR curves: exponential (solid), cubic Eq 6 (dashed)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, out_dir / "mcr_curves.png")


def plot_noise(result: McrResult, out_dir: Path) -> Path:
    """Fig 15 style: delta = std(I_cubic - I) per run, grouped by terrain."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    terrains = sorted({r.terrain for r in result.runs})
    for k, terr in enumerate(terrains):
        vals = []
        for r in result.runs:
            if r.terrain != terr:
                continue
            sm = average_sides(r.data.samples)
            cf = fit_curves(sm["omega"].to_numpy(), sm["current"].to_numpy())
            vals.append(cf.noise_std)
        x = k + np.linspace(-0.15, 0.15, len(vals)) if len(vals) > 1 else np.array([k])
        ax.plot(x, vals, "o", color=_COLOURS[k % len(_COLOURS)])
        if vals:
            ax.hlines(np.nanmean(vals), k - 0.3, k + 0.3, color="k", lw=1)
    ax.set_xticks(range(len(terrains)))
    ax.set_xticklabels(terrains)
    ax.set_ylabel("noise delta = std(I_cubic - I) (A)")
    ax.set_title("Current noise about the cubic fit (Eq 7), one dot per run", fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return _save(fig, out_dir / "mcr_noise.png")


def plot_slip(result: McrResult, out_dir: Path) -> Path:
    """Fig 16 style: omega_diff at the rate peaks vs command frequency, per terrain."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    terrains = sorted({r.terrain for r in result.runs})
    for k, terr in enumerate(terrains):
        pts = [p for r in result.runs if r.terrain == terr for p in r.slip]
        if not pts:
            continue
        f = np.array([p.frequency_hz for p in pts])
        d = np.array([p.omega_diff for p in pts])
        ax.plot(f, np.degrees(d), "o", ms=3, color=_COLOURS[k % len(_COLOURS)], label=terr)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("command frequency (Hz)")
    ax.set_ylabel("w_gyro - w_odo at peak, signed by turn (deg/s)")
    ax.set_title("> 0: skid (encoders miss rotation); < 0: slip (Eq 8)", fontsize=9)
    ax.grid(alpha=0.3)
    if terrains:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out_dir / "mcr_slip.png")


def write_plots(result: McrResult, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = plot_segments(result, out_dir)
    paths.append(plot_curves(result, out_dir))
    paths.append(plot_noise(result, out_dir))
    paths.append(plot_slip(result, out_dir))
    return paths
