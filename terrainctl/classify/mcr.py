"""MCR-feature classification (Ojeda, Borenstein, Witus 2005): per window, the MCR curve
parameters, the noise feature delta (std of current about the cubic) and the slip feature
w_diff = w_gyro - w_odo, computed by terrainctl.mcr.features.

``MCRRules`` reproduces the paper's reasoning with thresholds learned from training data:
1. the class with the most negative median slip ("sand": slips at low and high command
   frequency) is returned when the slip feature is below the midpoint between its median and the
   nearest other class median;
2. the class with the highest median noise ("gravel": delta about twice sand's or dirt's) is
   returned when the noise feature is above the corresponding midpoint;
3. the rest (pavement, grass, ...) are told apart by their curves: nearest class mean of the
   standardised curve parameters.
Each rule is used only if its feature separates its class from the others in training (the
midpoint lies outside the other classes' interquartile ranges); otherwise it is left out.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ModelFileError, NotEnoughDataError, UsageError
from ..log import Log

TIME_COLUMNS = ("start_s", "end_s", "t0", "t1", "t_start", "t_end", "t", "time", "window", "run")
# Features a classifier uses (when present): curve parameters and levels, the noise feature and
# the slip features. Bookkeeping columns (counts, fit quality, stderr) are left out.
MCR_COLUMNS = ("i_max", "k", "i0", "k3", "k2", "k1", "k0", "current_at_0_2", "current_at_0_5",
               "mean_current", "noise_std", "slip_mean", "slip_low_freq", "slip_high_freq")
NOISE_KEYS = ("noise", "delta")
SLIP_KEYS = ("slip_low", "w_diff", "wdiff")


def _window_features(log: Log, window_s: float):
    try:
        from ..mcr.features import mcr_window_features
    except ImportError:
        raise UsageError("method mcr needs terrainctl.mcr.features, which this installation lacks") from None
    return mcr_window_features(log, window_s)


def mcr_features(log: Log, window_s: float, label_from: str | None):
    from .labels import segment_labels
    from .features import SegmentFeatures
    df = _window_features(log, window_s)
    if df is None or len(df) == 0:
        raise NotEnoughDataError(f"{log.label}: no MCR feature window")
    cols = [c for c in MCR_COLUMNS if c in df.columns]
    if not cols:
        cols = [c for c in df.columns if c not in TIME_COLUMNS and np.issubdtype(df[c].dtype, np.number)]
    start = df["start_s"].to_numpy(float) if "start_s" in df else (df["t0"].to_numpy(float) if "t0" in df else
                                                                   np.arange(len(df)) * window_s)
    end = df["end_s"].to_numpy(float) if "end_s" in df else (df["t1"].to_numpy(float) if "t1" in df else start + window_s)
    X = df[sorted(cols)].to_numpy(dtype=np.float64)
    ok = np.all(np.isfinite(X), axis=1)
    y = segment_labels(log, start[ok], end[ok], label_from) if label_from else [None] * int(ok.sum())
    feats = SegmentFeatures(log.label, start[ok], end[ok], ["both"] * int(ok.sum()), X[ok], y)
    feats.raw = sorted(cols)
    return feats


class MCRRules:
    method = "mcr-rules"

    def __init__(self, columns: list[str] | None = None) -> None:
        self.columns = columns

    def fit(self, X: np.ndarray, y, columns: list[str] | None = None) -> "MCRRules":
        from .estimators import _check_fit
        X, y, classes = _check_fit(X, y)
        self.classes_ = classes
        cols = columns or self.columns or [f"f{i}" for i in range(X.shape[1])]
        self.columns_ = list(cols)
        self.noise_idx_ = [i for i, c in enumerate(cols) if any(k in c.lower() for k in NOISE_KEYS)]
        self.slip_idx_ = [i for i, c in enumerate(cols) if any(k in c.lower() for k in SLIP_KEYS)]
        used = set(self.noise_idx_) | set(self.slip_idx_)
        self.curve_idx_ = [i for i in range(X.shape[1]) if i not in used] or list(range(X.shape[1]))
        self.rules_: list[dict[str, Any]] = []
        remaining = list(classes)
        for kind, idx, sign in (("slip", self.slip_idx_, -1.0), ("noise", self.noise_idx_, +1.0)):
            if not idx or len(remaining) < 3:
                continue
            v = sign * X[:, idx].mean(axis=1)
            med = {c: float(np.median(v[y == c])) for c in remaining}
            top = max(remaining, key=lambda c: med[c])
            others = [c for c in remaining if c != top]
            nxt = max(med[c] for c in others)
            thr = 0.5 * (med[top] + nxt)
            q75 = max(float(np.percentile(v[y == c], 75)) for c in others)
            if q75 < thr:
                self.rules_.append({"kind": kind, "columns": [cols[i] for i in idx], "index": idx,
                                    "sign": sign, "threshold": thr, "label": top})
                remaining = others
        Z = X[:, self.curve_idx_]
        self.mu_ = Z.mean(axis=0)
        self.sd_ = Z.std(axis=0)
        self.sd_[self.sd_ < 1e-12] = 1.0
        self.curve_classes_ = remaining
        self.centroids_ = np.array([((Z[y == c] - self.mu_) / self.sd_).mean(axis=0) for c in remaining])
        return self

    def predict(self, X: np.ndarray) -> list[str]:
        s = self.scores(X)
        return [self.classes_[k] for k in np.argmax(s, axis=1)]

    def scores(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        out = np.zeros((X.shape[0], len(self.classes_)))
        decided = np.zeros(X.shape[0], dtype=bool)
        for r in self.rules_:
            hit = ~decided & (r["sign"] * X[:, r["index"]].mean(axis=1) > r["threshold"])
            out[hit, self.classes_.index(r["label"])] = 1.0
            decided |= hit
        Z = (X[:, self.curve_idx_] - self.mu_) / self.sd_
        d2 = ((Z[:, None, :] - self.centroids_[None]) ** 2).sum(-1)
        prob = np.exp(-0.5 * (d2 - d2.min(axis=1, keepdims=True)))
        prob /= prob.sum(axis=1, keepdims=True)
        for j, c in enumerate(self.curve_classes_):
            out[~decided, self.classes_.index(c)] = prob[~decided, j]
        return out

    def probabilities(self, X: np.ndarray) -> np.ndarray:
        s = self.scores(X) + 1e-3
        return s / s.sum(axis=1, keepdims=True)

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"columns": self.columns}

    def to_params(self) -> dict[str, Any]:
        return {"classes": self.classes_, "columns": self.columns_, "rules": self.rules_,
                "curve_index": self.curve_idx_, "curve_classes": self.curve_classes_,
                "mu": self.mu_.tolist(), "sd": self.sd_.tolist(), "centroids": self.centroids_.tolist()}

    @classmethod
    def from_params(cls, d: dict[str, Any]) -> "MCRRules":
        from .estimators import _arr
        try:
            m = cls(columns=list(d["columns"]))
            m.classes_ = [str(c) for c in d["classes"]]
            m.columns_ = [str(c) for c in d["columns"]]
            m.rules_ = [{"kind": str(r["kind"]), "columns": list(r["columns"]), "index": [int(i) for i in r["index"]],
                         "sign": float(r["sign"]), "threshold": float(r["threshold"]), "label": str(r["label"])}
                        for r in d["rules"]]
            m.curve_idx_ = [int(i) for i in d["curve_index"]]
            m.curve_classes_ = [str(c) for c in d["curve_classes"]]
            m.mu_, m.sd_ = _arr(d["mu"], "mu", 1), _arr(d["sd"], "sd", 1)
            m.centroids_ = _arr(d["centroids"], "centroids", 2)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"MCR rule model parameters incomplete ({exc})") from None
        if m.centroids_.shape != (len(m.curve_classes_), len(m.curve_idx_)):
            raise ModelFileError("MCR rule model: centroids do not match the curve classes")
        return m
