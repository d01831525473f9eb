"""Stable MCR feature vectors for classifiers: per log and per fixed time window.

The key set (FEATURE_KEYS) and the function names are an interface other parts build on:
every returned dict/row holds all keys, NaN where a feature cannot be computed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..errors import NotEnoughDataError
from ..log import Log
from ..segment import fixed_windows
from .models import mcr_exponential
from .samples import mcr_data
from .slip import SlipPoint, slip_at_peaks, slip_summary

if TYPE_CHECKING:
    from .analysis import RunAnalysis

FEATURE_KEYS: tuple[str, ...] = (
    "i_max", "k", "i0", "i_max_stderr", "k_stderr", "rmse_exp", "fit_percent",
    "k3", "k2", "k1", "k0", "rmse_cubic", "noise_std",
    "current_at_0_2", "current_at_0_5",
    "slip_mean", "slip_low_freq", "slip_high_freq", "slip_sign_low", "slip_sign_high",
    "sand_signature", "n_segments", "n_samples", "mean_abs_rate", "max_abs_rate",
    "mean_current", "speed", "fallback",
)


def _features(sm: pd.DataFrame, slip: list[SlipPoint], n_segments: int,
              fallback: bool) -> dict[str, float]:
    from .analysis import fit_curves
    out = {k: float("nan") for k in FEATURE_KEYS}
    out.update(slip_summary(slip))
    out = {k: out[k] for k in FEATURE_KEYS}
    out["n_segments"] = float(n_segments)
    out["n_samples"] = float(len(sm))
    out["fallback"] = float(fallback)
    if sm.empty:
        return out
    w, i = sm["omega"].to_numpy(), sm["current"].to_numpy()
    out["mean_abs_rate"] = float(np.nanmean(np.abs(w)))
    out["max_abs_rate"] = float(np.nanmax(np.abs(w)))
    out["mean_current"] = float(np.nanmean(i))
    out["speed"] = float(np.nanmean(sm["speed"])) if sm["speed"].notna().any() else float("nan")
    if len(sm) < 8:
        return out
    cf = fit_curves(w, i)
    e, c = cf.exponential, cf.cubic
    if e is not None:
        out.update(i_max=e.i_max, k=e.k, i0=e.i0, i_max_stderr=e.stderr.get("i_max", np.nan),
                   k_stderr=e.stderr.get("k", np.nan), rmse_exp=e.rmse, fit_percent=e.fit_percent,
                   current_at_0_2=float(mcr_exponential(0.2, e.i_max, e.k, e.i0)),
                   current_at_0_5=float(mcr_exponential(0.5, e.i_max, e.k, e.i0)))
    if c is not None:
        out.update(k3=c.coef[0], k2=c.coef[1], k1=c.coef[2], k0=c.coef[3], rmse_cubic=c.rmse,
                   noise_std=cf.noise_std)
    return {k: float(v) for k, v in out.items()}


def feature_vector_from_run(run: "RunAnalysis") -> dict[str, float]:
    from .analysis import average_sides
    return _features(average_sides(run.data.samples), run.slip,
                     len(run.data.segmentation.kept(False)), run.data.fallback)


def mcr_feature_vector(log: Log, side: str = "both") -> dict[str, float]:
    """Per-log MCR features (keys FEATURE_KEYS). Raises NotEnoughDataError without turning."""
    from .analysis import average_sides
    data = mcr_data(log, side=side)
    slip = slip_at_peaks(log, data.segmentation)
    return _features(average_sides(data.samples), slip, len(data.segmentation.kept(False)),
                     data.fallback)


def mcr_window_features(log: Log, window_s: float, overlap: float = 0.0,
                        side: str = "both") -> pd.DataFrame:
    """Features per fixed window: columns start_s, end_s + FEATURE_KEYS.

    The log is segmented once; each window uses the samples and rate peaks inside it. A log
    without enough turning gives rows of NaN features (n_samples 0), not an error, so a
    classifier can decide what to do with such windows.
    """
    from .analysis import average_sides
    g = log["gyro_z"]
    wins = fixed_windows(g.t, window_s, overlap)
    try:
        data = mcr_data(log, side=side, min_segments=1, min_samples=1)
        sm = average_sides(data.samples)
        slip = slip_at_peaks(log, data.segmentation)
        segs = data.segmentation.kept(False)
        fallback = data.fallback
    except NotEnoughDataError:
        sm, slip, segs, fallback = pd.DataFrame(columns=["t", "omega", "current", "speed", "segment"]), [], [], False
    rows = []
    t = sm["t"].to_numpy() if not sm.empty else np.zeros(0)
    for a, b in wins:
        m = (t >= a) & (t < b)
        sub = sm.loc[m] if m.any() else sm.iloc[0:0]
        sl = [p for p in slip if a <= p.t < b]
        nseg = sum(1 for s in segs if a <= s.start_s and s.end_s < b)
        rows.append({"start_s": float(a), "end_s": float(b), **_features(sub, sl, nseg, fallback)})
    return pd.DataFrame(rows, columns=["start_s", "end_s", *FEATURE_KEYS])
