"""Errors in variables for the drawbar form: its inputs (torque T, entry angle theta1 from the
sinkage, load W) are measured with noise, so the form is fitted by orthogonal distance
(Deming) regression with the sensors' noise variances estimated from the log.

Why: fitted by ordinary least squares, DP/W = K1 T/(rW) - K2 theta1/2 + K3 lets any smooth
function of W, slip and sinkage stand in for part of the noisy T (K1 falls, the term takes its
place): that function predicts DP better than the noisy torque does, and the registry's drawbar
terms are such functions. Measured on the independent triangular-stress wheel: 115 false alarms
in 198 nulls, 1 in 12 with the torque noise switched off (issue 11).

The orthogonal-distance objective with per-sample latent inputs profiles out to
sum (DP - DP_form(K))^2 / V(K), V(K) = s_DP^2 + (K1 s_T/r)^2 + (K2 W s_theta/2)^2
+ ((K3 - K2 theta1/2) s_W)^2, the variance the residual has under the form when every input
carries its noise. The engine minimises squared residuals, so the residual it sees is the form's
residual times sqrt(V(K_ref)/V(K)), K_ref the ordinary least-squares constants: 1 at the
reference, so fit figures stay in newtons, while a K1 that gives up torque to a stand-in term
pays for the noise variance it no longer carries. Under the null the score of a term then has
mean zero whatever its correlation with T.

Noise variances are those the logs declare (``[sensors] noise_sd``), else they come from
second differences within runs (MAD-based, robust to the jumps of
stepped slip programmes): for white noise var = 6 s^2. For AR(1) noise with coefficient rho the
factor is 2 (1 - rho)(3 - rho) for every channel alike, and only the ratios of the variances
enter the scale, so equally coloured sensors need no correction.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..log import Log

MAD_TO_SD = 1.4826


def _second_differences(v: np.ndarray, codes: np.ndarray) -> np.ndarray:
    parts = [np.diff(v[codes == c], 2) for c in np.unique(codes) if np.sum(codes == c) > 3]
    return np.concatenate(parts) if parts else np.zeros(0)


def _centres(v: np.ndarray, codes: np.ndarray) -> np.ndarray:
    parts = [v[codes == c][1:-1] for c in np.unique(codes) if np.sum(codes == c) > 3]
    return np.concatenate(parts) if parts else np.zeros(0)


def _mad_sd(d: np.ndarray) -> float:
    return float(MAD_TO_SD * np.median(np.abs(d - np.median(d)))) if d.size else 0.0


def noise_sds(frame: pd.DataFrame, codes: np.ndarray) -> dict[str, float]:
    """Noise sd of DP, T, z and W from second differences within runs (MAD, / sqrt 6).

    The wheel's true response to the jitter of the load is not sensor noise: the part of the
    second differences of DP, T and z that follows those of W, as dx = (a + b x/W) dW (a
    response growing with the level, least squares), is removed before the MAD; W's own figure
    keeps its jitter."""
    W = frame["W"].to_numpy(float)
    dW, Wc = _second_differences(W, codes), _centres(W, codes)
    out = {"W": _mad_sd(dW) / np.sqrt(6.0)}
    for c in ("DP", "T", "z"):
        x = frame[c].to_numpy(float)
        d = _second_differences(x, codes)
        X = np.column_stack([dW, dW * _centres(x, codes) / np.where(Wc != 0, Wc, 1.0)])
        if d.size > 2 and np.linalg.matrix_rank(X) == 2:
            d = d - X @ np.linalg.lstsq(X, d, rcond=None)[0]
        out[c] = _mad_sd(d) / np.sqrt(6.0)
    return out


SHORT_NAMES = {"drawbar_pull": "DP", "wheel_torque": "T", "sinkage": "z", "normal_load": "W"}


def declared_noise_sds(logs: Sequence[Log]) -> dict[str, float]:
    """The sensor noise sds the logs declare (``[sensors] noise_sd`` of a profile or the
    metadata file: a datasheet's or a calibration's figure, docs/profiles.md), keyed DP, T,
    z, W; the fit uses them instead of the estimate. A channel counts only when every log
    declares it; logs that differ give their root mean square."""
    from ..log import parse_noise_sd
    per_log = []
    for log in logs:
        sensors = (log.meta.get("metadata") or {}).get("sensors") or {}
        raw = sensors.get("noise_sd") if isinstance(sensors, dict) else None
        per_log.append(parse_noise_sd(raw, f"{log.label}: sensors") if raw is not None else {})
    common = set.intersection(*(set(d) for d in per_log)) if per_log else set()
    return {SHORT_NAMES[c]: float(np.sqrt(np.mean([d[c] ** 2 for d in per_log])))
            for c in sorted(common)}


def form(theta: Mapping[str, float], data: pd.DataFrame, radius: float) -> np.ndarray:
    W = data["W"].to_numpy(float)
    return theta["K1"] * data["T"].to_numpy(float) / radius \
        - theta["K2"] * W * data["theta1"].to_numpy(float) / 2.0 + theta["K3"] * W


def residual_variance(theta: Mapping[str, float], data: pd.DataFrame, context: Mapping[str, Any]
                      ) -> np.ndarray:
    """V(K) per sample: the form's residual variance when every input carries its noise."""
    sd, r = context["noise_sd"], context["wheel"].radius
    W, th1 = data["W"].to_numpy(float), data["theta1"].to_numpy(float)
    # theta1 = arccos(1 - z/r): d theta1 / dz = 1/(r sin theta1), floored where the wheel
    # hardly sinks (the floor is the angle of one noise sd of sinkage)
    s_th = sd["z"] / (r * np.maximum(np.sin(th1), np.sqrt(2.0 * max(sd["z"], 1e-12) / r)))
    return (sd["DP"] ** 2 + (theta["K1"] * sd["T"] / r) ** 2 + (theta["K2"] * W * s_th / 2.0) ** 2
            + ((theta["K3"] - theta["K2"] * th1 / 2.0) * sd["W"]) ** 2)


def scale(theta: Mapping[str, float], data: pd.DataFrame, context: Mapping[str, Any]) -> np.ndarray:
    """sqrt(V(K_ref)/V(K)): the factor on the residual that makes least squares the
    orthogonal-distance fit (1 at the reference constants and for noise-free inputs)."""
    v = residual_variance(theta, data, context)
    v0 = residual_variance(context["k_ref"], data, context)
    return np.sqrt(np.where(v > 0, v0 / np.where(v > 0, v, 1.0), 1.0))


def reference_constants(frame: pd.DataFrame, radius: float) -> dict[str, float]:
    """Ordinary least-squares K1..K3 (the reference at which the residual scale is 1)."""
    W = frame["W"].to_numpy(float)
    X = np.column_stack([frame["T"].to_numpy(float) / radius,
                         -W * frame["theta1"].to_numpy(float) / 2.0, W])
    k, *_ = np.linalg.lstsq(X, frame["DP"].to_numpy(float), rcond=None)
    return {"K1": float(k[0]), "K2": float(k[1]), "K3": float(k[2])}


# The second-difference estimate of s_T/s_DP against the noise the independent wheel realised
# (docs/diagnose.md, drawbar bullet): mean bias +5 % (white) to +11 % (AR(1), rho > 0.8), one
# figure for the whole log, which no within-log spread can show.
RATIO_BIAS_BAND = 0.11


def ratio_uncertainty(frame: pd.DataFrame, codes: np.ndarray, declared: bool) -> float:
    """Relative error of the torque-to-drawbar noise ratio the fit assumes, from the log.

    Returned as the half width of a log-ratio band: twice the sampling error (the between-run
    spread of the per-run second-difference ratios over sqrt(runs), a 95 % half width) and the
    estimator's bias band (RATIO_BIAS_BAND), in quadrature. A declared ratio is the
    population's: the realised one departs from it by the same sampling error, and carries no
    estimator bias."""
    ratios = []
    for c in np.unique(codes):
        m = codes == c
        if m.sum() > 10:
            sd = noise_sds(frame[m], np.zeros(int(m.sum()), int))
            if sd["T"] > 0 and sd["DP"] > 0:
                ratios.append(np.log(sd["T"] / sd["DP"]))
    se = float(np.std(ratios, ddof=1) / np.sqrt(len(ratios))) if len(ratios) > 1 else 0.0
    return float(np.hypot(2.0 * se, 0.0 if declared else RATIO_BIAS_BAND))
