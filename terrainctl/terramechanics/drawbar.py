"""Drawbar pull from torque, load and sinkage (methods.md 2.3; the chapter's Eqs 22-27).

Eliminating the peak normal stress from the triangular stress model with theta_m = theta1/2:
    first order:  DP/W = T/(r W) - theta1/2            (rigid terrain, theta1 = 0: DP = T/r)
    exact triangular form (any theta_m):
                  DP/W = f2/f1 + (T/(r W)) 2 (f1^2 + f2^2) / (theta1 theta_m (theta1 - theta_m) f1)
    corrected:    DP/W = K1 T/(r W) - K2 theta1/2 + K3 (theory: 1, 1, 0), K by least squares.
Errors are reported as the chapter does: e = DP_pred/W - DP_meas/W, its mean and sd, and the
error in percent 100 |mean e| / |mean DP_meas/W|.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..errors import ModelFileError, NotEnoughDataError
from ..formatting import value_text
from .linearized import theta_m_of

CALIBRATION_FORMAT = "terrainctl-drawbar-calibration"
CALIBRATION_VERSION = 1


def dp_over_w_first_order(T: Any, W: Any, theta1: Any, radius: float) -> np.ndarray:
    """DP/W = T/(r W) - theta1/2."""
    return np.asarray(T, float) / (radius * np.asarray(W, float)) - 0.5 * np.asarray(theta1, float)


def dp_over_w_triangular(T: Any, W: Any, theta1: Any, radius: float, *, slip: Any = None,
                         theta_m: str = "half", c1: float = 0.43, c2: float = 0.32) -> np.ndarray:
    """Exact DP/W of the triangular stress model (no small-angle step)."""
    th1 = np.asarray(theta1, float)
    i = np.zeros_like(th1) if slip is None else np.asarray(slip, float)
    thm = theta_m_of(th1, i, theta_m, c1, c2)
    f1 = th1 * np.cos(thm) - thm * np.cos(th1) - th1 + thm
    f2 = thm * np.sin(th1) - th1 * np.sin(thm)
    q = np.asarray(T, float) / (radius * np.asarray(W, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        return f2 / f1 + q * 2.0 * (f1 * f1 + f2 * f2) / (th1 * thm * (th1 - thm) * f1)


def dp_over_w_corrected(T: Any, W: Any, theta1: Any, radius: float, k1: float, k2: float,
                        k3: float) -> np.ndarray:
    """DP/W = K1 T/(r W) - K2 theta1/2 + K3."""
    return (k1 * np.asarray(T, float) / (radius * np.asarray(W, float))
            - k2 * 0.5 * np.asarray(theta1, float) + k3)


def error_stats(pred_dp_over_w: Any, meas_dp_over_w: Any) -> dict[str, float]:
    """e = predicted - measured DP/W: mean, sd, mean |e|, RMS and error percent as the chapter."""
    p = np.asarray(pred_dp_over_w, float)
    m = np.asarray(meas_dp_over_w, float)
    ok = np.isfinite(p) & np.isfinite(m)
    e = p[ok] - m[ok]
    if e.size == 0:
        raise NotEnoughDataError("no samples with both predicted and measured drawbar pull")
    mean_meas = float(np.mean(m[ok]))
    return {"mean": float(np.mean(e)), "sd": float(np.std(e, ddof=1)) if e.size > 1 else 0.0,
            "mean_abs": float(np.mean(np.abs(e))), "rms": float(np.sqrt(np.mean(e * e))),
            "mean_measured": mean_meas,
            "error_percent": 100.0 * abs(float(np.mean(e))) / abs(mean_meas) if mean_meas else float("nan"),
            "n": int(e.size)}


@dataclass(frozen=True)
class DrawbarCalibration:
    k1: float
    k2: float
    k3: float
    n_samples: int
    wheel_radius: float
    wheel_width: float
    residual_sd: float
    sources: tuple[str, ...] = ()
    stderr: dict[str, float] = field(default_factory=dict)

    def predict(self, T: Any, W: Any, theta1: Any, radius: float) -> np.ndarray:
        return dp_over_w_corrected(T, W, theta1, radius, self.k1, self.k2, self.k3)

    def to_dict(self) -> dict[str, Any]:
        return {"k1": self.k1, "k2": self.k2, "k3": self.k3, "n_samples": self.n_samples,
                "wheel_radius": self.wheel_radius, "wheel_width": self.wheel_width,
                "residual_sd": self.residual_sd, "sources": list(self.sources),
                "stderr": dict(self.stderr)}


def calibrate(T: Any, W: Any, theta1: Any, dp: Any, radius: float, width: float,
              sources: tuple[str, ...] = ()) -> DrawbarCalibration:
    """Least squares of measured DP/W on [T/(r W), -theta1/2, 1]."""
    T, W, th1, dp = (np.asarray(a, float) for a in (T, W, theta1, dp))
    ok = np.isfinite(T) & np.isfinite(W) & np.isfinite(th1) & np.isfinite(dp) & (W > 0)
    if np.count_nonzero(ok) < 4:
        raise NotEnoughDataError(f"drawbar calibration needs >= 4 samples with drawbar_pull, got {np.count_nonzero(ok)}")
    A = np.column_stack([T[ok] / (radius * W[ok]), -0.5 * th1[ok], np.ones(np.count_nonzero(ok))])
    y = dp[ok] / W[ok]
    x, *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - A @ x
    dof = max(y.size - 3, 1)
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.pinv(A.T @ A)
    se = np.sqrt(np.maximum(np.diag(cov), 0))
    return DrawbarCalibration(k1=float(x[0]), k2=float(x[1]), k3=float(x[2]), n_samples=int(y.size),
                              wheel_radius=float(radius), wheel_width=float(width),
                              residual_sd=float(np.sqrt(s2)), sources=tuple(sources),
                              stderr={"k1": float(se[0]), "k2": float(se[1]), "k3": float(se[2])})


# ---------------------------------------------------------------------- calibration files


def _checksum(body: dict[str, Any]) -> str:
    canon = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canon.encode("utf-8")).hexdigest()


def calibration_document(cal: DrawbarCalibration) -> dict[str, Any]:
    body = {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION, "model": "drawbar",
            "form": "DP/W = k1 T/(r W) - k2 theta1/2 + k3", **cal.to_dict()}
    return {**body, "sha256": _checksum(body)}


def save_calibration(cal: DrawbarCalibration, path: str | Path) -> None:
    from ..io.atomic import write_text_atomic
    write_text_atomic(Path(path), json.dumps(calibration_document(cal), indent=2, sort_keys=True) + "\n")


def load_calibration(path: str | Path) -> DrawbarCalibration:
    """Read and validate a calibration file (format, version, finite K, checksum)."""
    from ..io.jsondoc import read_json_document
    from .calibschema import validate_calibration
    p = Path(path)
    doc = read_json_document(p, "calibration file", ModelFileError, max_bytes=16 << 20)
    if not isinstance(doc, dict) or doc.get("format") != CALIBRATION_FORMAT:
        raise ModelFileError(f"{p}: not a drawbar calibration (format must be {CALIBRATION_FORMAT!r})")
    if doc.get("version") != CALIBRATION_VERSION:
        raise ModelFileError(f"{p}: calibration version {value_text(doc.get('version'))} is not supported "
                             f"(expected {CALIBRATION_VERSION})")
    body = {k: v for k, v in doc.items() if k != "sha256"}
    try:
        expected = _checksum(body)
    except ValueError:
        raise ModelFileError(f"{p}: calibration holds non-finite numbers") from None
    if doc.get("sha256") != expected:
        raise ModelFileError(f"{p}: calibration checksum mismatch (file edited or corrupted)")
    validate_calibration(doc, str(p))
    try:
        vals = {k: float(doc[k]) for k in ("k1", "k2", "k3", "wheel_radius", "wheel_width", "residual_sd")}
        n = int(doc["n_samples"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{p}: calibration field missing or not a number ({exc})") from None
    if not all(math.isfinite(v) for v in vals.values()) or vals["wheel_radius"] <= 0:
        raise ModelFileError(f"{p}: calibration values out of range")
    return DrawbarCalibration(k1=vals["k1"], k2=vals["k2"], k3=vals["k3"], n_samples=n,
                              wheel_radius=vals["wheel_radius"], wheel_width=vals["wheel_width"],
                              residual_sd=vals["residual_sd"],
                              sources=tuple(str(s) for s in doc.get("sources", [])),
                              stderr={k: float(v) for k, v in (doc.get("stderr") or {}).items()})


@dataclass(frozen=True)
class DrawbarComparison:
    first_order: dict[str, float]
    triangular: dict[str, float]
    corrected: Optional[dict[str, float]]
    calibration: Optional[DrawbarCalibration]

    def to_dict(self) -> dict[str, Any]:
        return {"first_order": self.first_order, "triangular": self.triangular,
                "corrected": self.corrected,
                "calibration": None if self.calibration is None else self.calibration.to_dict()}


def compare(T: Any, W: Any, theta1: Any, dp: Any, radius: float,
            calibration: Optional[DrawbarCalibration] = None) -> DrawbarComparison:
    meas = np.asarray(dp, float) / np.asarray(W, float)
    fo = error_stats(dp_over_w_first_order(T, W, theta1, radius), meas)
    tri = error_stats(dp_over_w_triangular(T, W, theta1, radius), meas)
    cor = None if calibration is None else error_stats(calibration.predict(T, W, theta1, radius), meas)
    return DrawbarComparison(fo, tri, cor, calibration)
