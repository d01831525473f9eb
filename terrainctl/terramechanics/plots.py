"""Figures: running estimate convergence (chapter Fig. 8) and predicted vs measured DP
against slip (chapter Fig. 9). PNG, pyplot-free (terrainctl/plotting.py), drawn from the
estimates and predictions the caller already computed."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..plotting import save_png, subplots
from .linearized import RunningEstimate

DPI = 90


def convergence_plot(run: RunningEstimate, path: str | Path, *, truth_c: Optional[float] = None,
                     truth_phi: Optional[float] = None, batch_c: Optional[float] = None,
                     batch_phi: Optional[float] = None, title: str = "") -> Path:
    """c (kPa) and phi (deg) of each sliding-window estimate against the window's last sample."""
    fig, axes = subplots(6.4, 4.8, 2, 1, sharex=True)
    a1, a2 = axes[:, 0]
    x = run.end_index
    a1.plot(x, run.c / 1e3, lw=0.6, color="tab:blue", alpha=0.5, label=f"sliding window of {run.window}")
    a2.plot(x, np.degrees(run.phi), lw=0.6, color="tab:blue", alpha=0.5)
    if run.c_cumulative is not None:
        a1.plot(x, run.c_cumulative / 1e3, lw=1.6, color="tab:purple", label="all samples so far")
        a2.plot(x, np.degrees(run.phi_cumulative), lw=1.6, color="tab:purple")
    for ax, v, scale in ((a1, truth_c, 1e-3), (a2, truth_phi, None)):
        if v is not None:
            ax.axhline(v * scale if scale else np.degrees(v), color="k", ls="--", lw=1, label="truth")
    if batch_c is not None:
        a1.axhline(batch_c / 1e3, color="tab:orange", lw=1, label="linearized, whole log")
    if batch_phi is not None:
        a2.axhline(np.degrees(batch_phi), color="tab:orange", lw=1)
    for ax, vals in ((a1, run.c / 1e3), (a2, np.degrees(run.phi))):
        lo, hi = np.nanpercentile(vals, [10, 90])
        ax.set_ylim(lo - 0.3 * (hi - lo + 1e-9), hi + 0.3 * (hi - lo + 1e-9))
    a1.set_ylabel("cohesion c (kPa)")
    a2.set_ylabel("friction angle phi (deg)")
    a2.set_xlabel("sample index (window end)")
    a1.legend(fontsize=7, loc="upper right")
    a1.set_title(title or "Linearized estimate over sliding windows", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path, DPI)


def drawbar_plot(slip: np.ndarray, dp_measured: np.ndarray, predictions: Sequence[tuple[str, np.ndarray]],
                 path: str | Path, *, title: str = "") -> Path:
    """Measured DP and each predicted DP (N) against slip."""
    fig, axes = subplots(6.4, 4.0)
    ax = axes[0, 0]
    ax.scatter(slip, dp_measured, s=4, color="k", alpha=0.5, label="measured")
    colors = ("tab:red", "tab:blue", "tab:green", "tab:orange")
    for k, (name, dp) in enumerate(predictions):
        ax.scatter(slip, dp, s=3, alpha=0.4, color=colors[k % len(colors)], label=name)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("slip i")
    ax.set_ylabel("drawbar pull DP (N)")
    ax.legend(fontsize=7, markerscale=3)
    ax.set_title(title or "Predicted and measured drawbar pull", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path, DPI)
