"""Figures of a diagnosis: overlay per run, binned residuals, cross-correlation, candidates."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from ..io.atomic import atomic_path

DPI = 80


def _save(fig: Any, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path


def write_plots(res: Any, out_dir: str | Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ds = res.dataset
    sel = res.selection
    prim = ds.primary
    unit = res.data.get("primary_unit", "")
    y = ds.y(prim)
    base_pred = sel.base.pred[prim]
    after_state = sel.forced if sel.forced is not None else None
    paths: list[Path] = []

    # 1. overlay per run (model vs measurement, held-out prediction dashed)
    labels = ds.frame["run"].astype(str).to_numpy()
    runs = list(dict.fromkeys(labels))
    ncol = min(4, len(runs))
    nrow = int(np.ceil(len(runs) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol, 2.2 * nrow), squeeze=False,
                             sharey=True)
    t = ds.frame["t"].to_numpy(float)
    for k, run in enumerate(runs):
        ax = axes[k // ncol][k % ncol]
        m = labels == run
        ax.plot(t[m] - t[m][0], y[m], ".", ms=2, color="0.5", label="measured")
        ax.plot(t[m] - t[m][0], base_pred[m], "-", lw=1.2, color="C3", label="baseline")
        if after_state is not None:
            ax.plot(t[m] - t[m][0], after_state.pred[prim][m], "-", lw=1.2, color="C2",
                    label="with " + "+".join(res.with_))
        ax.set_title(run, fontsize=8)
        ax.tick_params(labelsize=7)
    for k in range(len(runs), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    axes[0][0].legend(fontsize=6)
    axes[0][0].set_ylabel(f"{prim} [{unit}]", fontsize=8)
    fig.suptitle(f"{res.model}: {prim} model vs measurement per run "
                 f"(fit {res.baseline['fit_percent']:.1f} %, static prediction)", fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, out / "overlay.png"))

    # 1b. residual traces per run: where in each run the model misses
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol, 1.8 * nrow), squeeze=False,
                             sharey=True)
    for k, run in enumerate(runs):
        ax = axes[k // ncol][k % ncol]
        m = labels == run
        ax.plot(t[m] - t[m][0], y[m] - base_pred[m], "-", lw=0.8, color="C3", label="baseline")
        if after_state is not None:
            ax.plot(t[m] - t[m][0], y[m] - after_state.pred[prim][m], "-", lw=0.8, color="C2",
                    label="with " + "+".join(res.with_))
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(run, fontsize=8)
        ax.tick_params(labelsize=7)
    for k in range(len(runs), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    axes[0][0].legend(fontsize=6)
    axes[0][0].set_ylabel(f"residual {prim} [{unit}]", fontsize=8)
    fig.suptitle("measured - model per run (time in run, s)", fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, out / "residuals.png"))

    # 2. binned residuals (before and after) for the most structured variables
    views = [("baseline", res.views_before)]
    if res.views_after is not None:
        views.append(("with " + "+".join(res.with_), res.views_after))

    def strength(bins: list) -> float:
        return max((abs(b.mean) / max((b.ci_high - b.ci_low) / 2, 1e-12) for b in bins), default=0.0)

    ranked = sorted(res.views_before.binned, key=lambda v: -strength(res.views_before.binned[v]))[:6]
    if ranked:
        fig, axes = plt.subplots(1, len(ranked), figsize=(2.4 * len(ranked), 2.4), squeeze=False,
                                 sharey=True)
        for j, v in enumerate(ranked):
            ax = axes[0][j]
            for (name, vw), col in zip(views, ("C3", "C2")):
                bins = vw.binned.get(v, [])
                if not bins:
                    continue
                c = [b.center for b in bins]
                mu = [b.mean for b in bins]
                err = [[b.mean - b.ci_low for b in bins], [b.ci_high - b.mean for b in bins]]
                ax.errorbar(c, mu, yerr=err, fmt="o-", ms=3, lw=1, color=col, capsize=2, label=name)
            ax.axhline(0, color="k", lw=0.6)
            ax.set_xlabel(v, fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0][0].set_ylabel(f"mean residual {prim} [{unit}]", fontsize=8)
        axes[0][0].legend(fontsize=6)
        fig.suptitle("binned residuals, 95 % CI from AR(1) effective n", fontsize=9)
        fig.tight_layout()
        paths.append(_save(fig, out / "binned_residuals.png"))

    # 3. residual-input cross-correlation with the Bartlett band (top 3 variables)
    cc = sorted(res.views_before.xcorr, key=lambda c: -c.max_abs / max(c.band, 1e-12))[:3]
    if cc:
        fig, axes = plt.subplots(1, len(cc), figsize=(2.8 * len(cc), 2.3), squeeze=False)
        for j, c in enumerate(cc):
            ax = axes[0][j]
            ax.vlines(c.lags, 0, c.values, color="C0", lw=1.2)
            ax.axhspan(-c.band, c.band, color="0.85")
            ax.set_title(f"residual x {c.variable}", fontsize=8)
            ax.set_xlabel("lag [samples]", fontsize=8)
            ax.tick_params(labelsize=7)
        fig.suptitle("cross-correlation, 99 % Bartlett band (coloured series)", fontsize=9)
        fig.tight_layout()
        paths.append(_save(fig, out / "cross_correlation.png"))

    # 4. candidate ranking: held-out gain with the accepted one highlighted
    cands = [c for c in res.candidates if np.isfinite(c.heldout_gain)]
    if cands:
        fig, ax = plt.subplots(figsize=(4.6, 0.4 * len(cands) + 1.0))
        names = [c.name for c in cands][::-1]
        gains = [100 * c.heldout_gain for c in cands][::-1]
        cols = ["C2" if c.accepted else ("C1" if c.passes else "0.6") for c in cands][::-1]
        ax.barh(names, gains, color=cols)
        from .engine import MIN_GAIN
        ax.axvline(100 * MIN_GAIN, color="k", lw=0.6, ls="--")
        ax.set_xlabel(f"held-out MSE gain by run [%] (dashed: {100 * MIN_GAIN:.1f} % gate)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_title("\n".join(textwrap.wrap(res.message.split(";")[0], 60)), fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, out / "candidates.png"))
    return paths
