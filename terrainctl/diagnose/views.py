"""Where a model fails: binned residuals, worst windows, residual-input cross-correlation,
parameter correlations and identifiability warnings, and the black-box residual check."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..threads import single_thread
from .model import Dataset, ModelAdapter
from .stats import Bin, CrossCorr, binned_residuals, cross_correlation, run_slices

RESIDUAL_R2 = 0.15        # black-box r2_cv above this: structure remains
IMPORTANCE_SHARE = 0.15   # a variable is named when it carries this share of the explained part

EXCLUDE_ALWAYS = ("balance_slope", "t", "run", "side", "segment", "direction")
# Slow physical channels that also sense the output: a battery sags with the very current being
# modelled (internal resistance), a winding heats with it. Their fast part is the output's own
# noise, so the black box sees them smoothed over +-1 s; their slow physics survives.
SLOW_CHANNELS = ("battery_voltage", "motor_temperature")
SLOW_HALF_WIDTH_S = 1.0
# Inputs of the testbed models whose sensor noise enters the prediction (slip = 1 - V/(r w)):
# the residual carries -dDP/di x (slip error), which a black box learns from the noise of V and
# w themselves (measured: r2_cv 0.24 on an independent null with white noise at 2x nominal,
# naming V and omega). Missing physics is smooth in these variables, their noise is not: the
# black box sees them time-smoothed.
NOISY_INPUTS = ("V", "omega", "slip", "slip_velocity", "wheel_angle", "speed")
NOISY_HALF_WIDTH_S = 1.0
MAX_TRAIN_ROWS = 2500


def time_smooth(v: np.ndarray, t: np.ndarray, runs: np.ndarray, half_width: float) -> np.ndarray:
    """Centred running mean over +-half_width seconds within each run."""
    out = np.empty_like(v, dtype=float)
    for idx in run_slices(runs):
        tt, vv = t[idx], v[idx]
        order = np.argsort(tt, kind="stable")
        ts, vs = tt[order], vv[order]
        c = np.concatenate([[0.0], np.cumsum(vs)])
        lo = np.searchsorted(ts, ts - half_width, side="left")
        hi = np.searchsorted(ts, ts + half_width, side="right")
        sm = (c[hi] - c[lo]) / np.maximum(hi - lo, 1)
        res = np.empty_like(sm)
        res[order] = sm
        out[idx] = res
    return out


def candidate_variables(adapter: ModelAdapter, ds: Dataset) -> list[str]:
    """Numeric logged/derived columns a residual may be examined against."""
    out = []
    for c in ds.frame.columns:
        if c in EXCLUDE_ALWAYS or c in ds.outputs:
            continue
        col = ds.frame[c]
        if not pd.api.types.is_numeric_dtype(col):
            continue
        v = col.to_numpy(float)
        if not np.isfinite(v).all() or float(np.std(v)) <= 0:
            continue
        out.append(c)
    return out


@dataclass
class Window:
    run: str
    t_start: float
    t_end: float
    rmse: float
    bias: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def worst_windows(ds: Dataset, e: np.ndarray, k: int = 5, frac: float = 0.1) -> list[Window]:
    t = ds.frame["t"].to_numpy(float)
    labels = ds.frame["run"].astype(str).to_numpy()
    cands: list[Window] = []
    for idx in run_slices(ds.run_codes):
        L = max(5, int(frac * idx.size))
        if idx.size < L:
            continue
        e2 = np.concatenate([[0.0], np.cumsum(e[idx] ** 2)])
        e1 = np.concatenate([[0.0], np.cumsum(e[idx])])
        ms = (e2[L:] - e2[:-L]) / L
        order = np.argsort(ms)[::-1]
        used = np.zeros(idx.size, bool)
        for s in order:
            if used[s:s + L].any():
                continue
            used[s:s + L] = True
            cands.append(Window(str(labels[idx[0]]), float(t[idx[s]]), float(t[idx[s + L - 1]]),
                                float(math.sqrt(ms[s])), float((e1[s + L] - e1[s]) / L)))
            if sum(1 for c in cands if c.run == labels[idx[0]]) >= k:
                break
    cands.sort(key=lambda w: -w.rmse)
    return cands[:k]


@dataclass
class Views:
    binned: dict[str, list[Bin]]
    flagged: list[str]                  # variables with a bin whose CI excludes 0
    windows: list[Window]
    xcorr: list[CrossCorr]
    param_corr: dict
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"binned_residuals": {k: [b.to_dict() for b in v] for k, v in self.binned.items()},
                "binned_flagged": self.flagged,
                "worst_windows": [w.to_dict() for w in self.windows],
                "cross_correlation": [c.to_dict() for c in self.xcorr],
                "parameter_correlation": self.param_corr,
                "warnings": self.warnings}


def residual_views(adapter: ModelAdapter, ds: Dataset, e: np.ndarray, names: list[str],
                   cov: np.ndarray, x: np.ndarray, at_bound: list[str]) -> Views:
    variables = candidate_variables(adapter, ds)
    binned, flagged, xcorr = {}, [], []
    for v in variables:
        u = ds.frame[v].to_numpy(float)
        bins = binned_residuals(u, e, ds.run_codes)
        binned[v] = bins
        # Several bins are looked at per variable: ask for two that exclude zero.
        if sum(1 for b in bins if b.ci_low > 0 or b.ci_high < 0) >= 2:
            flagged.append(v)
        cc = cross_correlation(e, u, ds.run_codes, v)
        if cc is not None:
            xcorr.append(cc)
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = cov / np.outer(sd, sd)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    warnings = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if abs(corr[i, j]) > 0.95:
                warnings.append(f"{names[i]} and {names[j]} trade off (correlation {corr[i, j]:+.2f}): "
                                "the data cannot tell them apart")
    for n in at_bound:
        warnings.append(f"{n} ended on its bound: the model is straining (a missing effect is one cause)")
    for n, v, s in zip(names, x, sd):
        if np.isfinite(s) and abs(v) > 0 and s > abs(v):
            warnings.append(f"{n} is poorly identified (standard error {s:.3g} > |value| {abs(v):.3g})")
    pc = {"names": list(names), "matrix": [[float(c) for c in row] for row in corr]}
    return Views(binned, flagged, worst_windows(ds, e), xcorr, pc, warnings)


@dataclass
class ResidualStructure:
    r2_cv: float
    variables: list[str]
    importance: dict[str, float]
    note: str = ""

    @property
    def present(self) -> bool:
        return bool(np.isfinite(self.r2_cv) and self.r2_cv >= RESIDUAL_R2)

    def to_dict(self) -> dict:
        return {"r2_cv": self.r2_cv, "variables": self.variables, "importance": self.importance,
                "threshold": RESIDUAL_R2, "note": self.note}


def residual_structure(adapter: ModelAdapter, ds: Dataset, e: np.ndarray,
                       seed: int = 0) -> ResidualStructure:
    """Gradient boosting of the residual on the logged variables, CV grouped by fold (run).

    Measured outputs (and their sensors) are excluded: their noise is in the residual. A high
    r2_cv means structure remains; the variables it leans on (held-out permutation importance)
    are named. It never names an effect."""
    feats = [v for v in candidate_variables(adapter, ds) if v not in adapter.not_features]
    groups = np.full(ds.n, -1)
    for k, (_tr, te) in enumerate(ds.folds):
        groups[te] = k
    uniq = np.unique(groups[groups >= 0])
    if not feats or uniq.size < 3:
        return ResidualStructure(float("nan"), [], {}, "too few runs/blocks for grouped CV")
    X = ds.frame[feats].to_numpy(float)
    t = ds.frame["t"].to_numpy(float)
    for j, f in enumerate(feats):
        if f in SLOW_CHANNELS:
            X[:, j] = time_smooth(X[:, j], t, ds.run_codes, SLOW_HALF_WIDTH_S)
        elif f in NOISY_INPUTS and adapter.name in ("soil", "drawbar"):
            X[:, j] = time_smooth(X[:, j], t, ds.run_codes, NOISY_HALF_WIDTH_S)
    n_splits = min(5, uniq.size)
    # Group folds: whole runs (or blocks) held out together.
    fold_of = {g: i % n_splits for i, g in enumerate(uniq)}
    split = np.array([fold_of.get(g, -1) for g in groups])
    # scikit-learn's OpenMP runtime must be loaded before the limit is entered: threadpoolctl
    # only caps libraries already loaded, and unlimited OpenMP threads spin against other load
    # (74 s instead of 0.1 s for one boosting fit at load 5).
    import sklearn.ensemble  # noqa: F401
    with single_thread(user_api=None):
        return _grouped_boosting(X, e, feats, split, n_splits, seed)


def _grouped_boosting(X: np.ndarray, e: np.ndarray, feats: list[str], split: np.ndarray,
                      n_splits: int, seed: int) -> ResidualStructure:
    from sklearn.ensemble import HistGradientBoostingRegressor
    n = e.size
    rng = np.random.default_rng(seed)
    pred = np.full(n, np.nan)
    models = {}
    for f in range(n_splits):
        te = np.nonzero(split == f)[0]
        tr = np.nonzero((split != f) & (split >= 0))[0]
        if te.size == 0 or tr.size < 20:
            continue
        if tr.size > MAX_TRAIN_ROWS:
            # Structure worth naming is smooth in the variables: a subsample finds it as well.
            tr = np.sort(rng.choice(tr, MAX_TRAIN_ROWS, replace=False))
        m = HistGradientBoostingRegressor(max_iter=40, learning_rate=0.15, max_leaf_nodes=15,
                                          max_bins=64, min_samples_leaf=max(20, tr.size // 100),
                                          l2_regularization=1.0, early_stopping=False,
                                          random_state=int(rng.integers(1 << 30)))
        m.fit(X[tr], e[tr])
        pred[te] = m.predict(X[te])
        models[f] = (m, te)
    ok = np.isfinite(pred)
    sse = float(np.sum((e[ok] - pred[ok]) ** 2))
    sst = float(np.sum((e[ok] - e[ok].mean()) ** 2))
    r2 = 1.0 - sse / sst if sst > 0 else float("nan")
    if not (np.isfinite(r2) and r2 >= RESIDUAL_R2):
        return ResidualStructure(float(r2), [], {})
    # Held-out permutation importance, only when there is something to attribute.
    perm_sse = np.zeros(len(feats))
    for f, (m, te) in models.items():
        for j in range(len(feats)):
            Xp = X[te].copy()
            Xp[:, j] = Xp[rng.permutation(te.size), j]
            perm_sse[j] += float(np.sum((e[te] - m.predict(Xp)) ** 2))
    gain = np.maximum(perm_sse - sse, 0.0)
    total = float(gain.sum())
    imp = {f: float(g / total) if total > 0 else 0.0 for f, g in zip(feats, gain)}
    named = [f for f, s in sorted(imp.items(), key=lambda kv: -kv[1]) if s >= IMPORTANCE_SHARE]
    imp = dict(sorted(imp.items(), key=lambda kv: -kv[1]))
    return ResidualStructure(float(r2), named, imp)
