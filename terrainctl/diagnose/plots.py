"""Figures of a diagnosis: overlay per run, residual traces, binned residuals, cross-correlation,
candidates. Drawn from the stored result of ``diagnose`` (predictions, views, candidate scores;
nothing is re-fitted), pyplot-free (terrainctl/plotting.py), each file written atomically."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from ..plotting import save_png, subplots

DPI = 80


def _with_label(res: Any) -> str:
    return "with " + "+".join(res.with_)


class _PerRun:
    """The per-run panels of the overlay and residual figures: runs in log order, at most four
    panels a row, time from each run's start; the primary output measured, as the baseline
    predicts it and as the model with the forced effects does (None without --with)."""

    def __init__(self, res: Any) -> None:
        ds, sel = res.dataset, res.selection
        self.prim, self.unit = ds.primary, res.data.get("primary_unit", "")
        self.y, self.base = ds.y(ds.primary), sel.base.pred[ds.primary]
        self.after = sel.forced.pred[ds.primary] if sel.forced is not None else None
        self.labels = ds.frame["run"].astype(str).to_numpy()
        self.runs = list(dict.fromkeys(self.labels))
        self.ncol = min(4, len(self.runs))
        self.nrow = int(np.ceil(len(self.runs) / self.ncol))
        self.t = ds.frame["t"].to_numpy(float)

    def grid(self, panel_height_in: float) -> tuple[Any, np.ndarray]:
        return subplots(3.0 * self.ncol, panel_height_in * self.nrow, self.nrow, self.ncol,
                        sharey=True)

    def panels(self, axes: np.ndarray):
        """(axes, mask of the run's samples, time in run) per run, each panel titled after the
        caller drew it; the spare panels are hidden."""
        for k, run in enumerate(self.runs):
            ax = axes[k // self.ncol][k % self.ncol]
            m = self.labels == run
            yield ax, m, self.t[m] - self.t[m][0]
            ax.set_title(run, fontsize=8)
            ax.tick_params(labelsize=7)
        for k in range(len(self.runs), self.nrow * self.ncol):
            axes[k // self.ncol][k % self.ncol].axis("off")


def overlay_figure(res: Any, pr: _PerRun, out: Path) -> Path:
    """Model vs measurement per run; the prediction with the forced effects in green."""
    fig, axes = pr.grid(2.2)
    for ax, m, tr in pr.panels(axes):
        ax.plot(tr, pr.y[m], ".", ms=2, color="0.5", label="measured")
        ax.plot(tr, pr.base[m], "-", lw=1.2, color="C3", label="baseline")
        if pr.after is not None:
            ax.plot(tr, pr.after[m], "-", lw=1.2, color="C2", label=_with_label(res))
    axes[0][0].legend(fontsize=6)
    axes[0][0].set_ylabel(f"{pr.prim} [{pr.unit}]", fontsize=8)
    fig.suptitle(f"{res.model}: {pr.prim} model vs measurement per run "
                 f"(fit {res.baseline['fit_percent']:.1f} %, static prediction)", fontsize=9)
    fig.tight_layout()
    return save_png(fig, out / "overlay.png", DPI)


def residuals_figure(res: Any, pr: _PerRun, out: Path) -> Path:
    """Residual traces per run: where in each run the model misses."""
    fig, axes = pr.grid(1.8)
    for ax, m, tr in pr.panels(axes):
        ax.plot(tr, pr.y[m] - pr.base[m], "-", lw=0.8, color="C3", label="baseline")
        if pr.after is not None:
            ax.plot(tr, pr.y[m] - pr.after[m], "-", lw=0.8, color="C2", label=_with_label(res))
        ax.axhline(0, color="k", lw=0.5)
    axes[0][0].legend(fontsize=6)
    axes[0][0].set_ylabel(f"residual {pr.prim} [{pr.unit}]", fontsize=8)
    fig.suptitle("measured - model per run (time in run, s)", fontsize=9)
    fig.tight_layout()
    return save_png(fig, out / "residuals.png", DPI)


def _strength(bins: list) -> float:
    """Largest |mean| / CI half-width over the bins of one variable."""
    return max((abs(b.mean) / max((b.ci_high - b.ci_low) / 2, 1e-12) for b in bins), default=0.0)


def binned_figure(res: Any, out: Path) -> Path | None:
    """Binned residuals (before and after) for the six most structured variables."""
    binned = res.views_before.binned
    ranked = sorted(binned, key=lambda v: -_strength(binned[v]))[:6]
    if not ranked:
        return None
    views = [("baseline", res.views_before)]
    if res.views_after is not None:
        views.append((_with_label(res), res.views_after))
    fig, axes = subplots(2.4 * len(ranked), 2.4, 1, len(ranked), sharey=True)
    for j, v in enumerate(ranked):
        ax = axes[0][j]
        for (name, vw), col in zip(views, ("C3", "C2")):
            bins = vw.binned.get(v, [])
            if not bins:
                continue
            err = [[b.mean - b.ci_low for b in bins], [b.ci_high - b.mean for b in bins]]
            ax.errorbar([b.center for b in bins], [b.mean for b in bins], yerr=err, fmt="o-",
                        ms=3, lw=1, color=col, capsize=2, label=name)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel(v, fontsize=8)
        ax.tick_params(labelsize=7)
    unit = res.data.get("primary_unit", "")
    axes[0][0].set_ylabel(f"mean residual {res.dataset.primary} [{unit}]", fontsize=8)
    axes[0][0].legend(fontsize=6)
    fig.suptitle("binned residuals, 95 % CI from AR(1) effective n", fontsize=9)
    fig.tight_layout()
    return save_png(fig, out / "binned_residuals.png", DPI)


def xcorr_figure(res: Any, out: Path) -> Path | None:
    """Residual-input cross-correlation with the Bartlett band (the top three variables)."""
    cc = sorted(res.views_before.xcorr, key=lambda c: -c.max_abs / max(c.band, 1e-12))[:3]
    if not cc:
        return None
    fig, axes = subplots(2.8 * len(cc), 2.3, 1, len(cc))
    for j, c in enumerate(cc):
        ax = axes[0][j]
        ax.vlines(c.lags, 0, c.values, color="C0", lw=1.2)
        ax.axhspan(-c.band, c.band, color="0.85")
        ax.set_title(f"residual x {c.variable}", fontsize=8)
        ax.set_xlabel("lag [samples]", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle("cross-correlation, 99 % Bartlett band (coloured series)", fontsize=9)
    fig.tight_layout()
    return save_png(fig, out / "cross_correlation.png", DPI)


def candidates_figure(res: Any, out: Path) -> Path | None:
    """Held-out gain of each candidate, the accepted one highlighted, the gate dashed."""
    cands = [c for c in res.candidates if np.isfinite(c.heldout_gain)]
    if not cands:
        return None
    fig, axes = subplots(4.6, 0.4 * len(cands) + 1.0)
    ax = axes[0, 0]
    names = [c.name for c in cands][::-1]
    gains = [100 * c.heldout_gain for c in cands][::-1]
    cols = ["C2" if c.accepted else ("C1" if c.passes else "0.6") for c in cands][::-1]
    ax.barh(names, gains, color=cols)
    gate = res.data["gates"]["min_gain"]
    ax.axvline(100 * gate, color="k", lw=0.6, ls="--")
    ax.set_xlabel(f"held-out MSE gain by run [%] (dashed: {100 * gate:.1f} % gate)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("\n".join(textwrap.wrap(res.message.split(";")[0], 60)), fontsize=7)
    fig.tight_layout()
    return save_png(fig, out / "candidates.png", DPI)


def write_plots(res: Any, out_dir: str | Path) -> list[Path]:
    """Every figure of the diagnosis ``res`` into ``out_dir``; the figures with nothing to show
    (no binned variables, no cross-correlations, no finite candidate) are left out."""
    out = Path(out_dir)
    pr = _PerRun(res)
    paths = [overlay_figure(res, pr, out), residuals_figure(res, pr, out),
             binned_figure(res, out), xcorr_figure(res, out), candidates_figure(res, out)]
    return [p for p in paths if p is not None]
