"""Curve fits of the MCR data: exponential (Eq 3, with a zero-rate offset) and cubic (Eq 6)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from ..errors import NotEnoughDataError
from .models import mcr_cubic, mcr_exponential


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """Normalised-RMSE fit in percent: 100 (1 - ||y - yhat|| / ||y - mean(y)||); 100 is perfect,
    0 is no better than the mean (the "fit %" of system identification)."""
    den = float(np.linalg.norm(y - np.mean(y)))
    if den == 0.0:
        return float("nan")
    return 100.0 * (1.0 - float(np.linalg.norm(y - yhat)) / den)


@dataclass(frozen=True)
class ExponentialFit:
    i_max: float
    k: float
    i0: float
    stderr: dict[str, float]
    rmse: float
    fit_percent: float
    n: int

    def predict(self, w: np.ndarray) -> np.ndarray:
        return mcr_exponential(w, self.i_max, self.k, self.i0)

    def to_dict(self) -> dict[str, Any]:
        return {"i_max": self.i_max, "k": self.k, "i0": self.i0, "stderr": dict(self.stderr),
                "rmse": self.rmse, "fit_percent": self.fit_percent, "n": self.n}


@dataclass(frozen=True)
class CubicFit:
    coef: tuple[float, float, float, float]  # k3, k2, k1, k0
    stderr: tuple[float, float, float, float]
    rmse: float
    fit_percent: float
    n: int

    def predict(self, w: np.ndarray) -> np.ndarray:
        return mcr_cubic(w, self.coef)

    def to_dict(self) -> dict[str, Any]:
        return {"coef": list(self.coef), "stderr": list(self.stderr), "rmse": self.rmse,
                "fit_percent": self.fit_percent, "n": self.n}


MIN_FIT_SAMPLES = 8


def _clean(omega: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = np.abs(np.asarray(omega, dtype=np.float64))
    i = np.asarray(current, dtype=np.float64)
    ok = np.isfinite(w) & np.isfinite(i)
    if ok.sum() < MIN_FIT_SAMPLES:
        raise NotEnoughDataError(f"only {int(ok.sum())} (rate, current) samples; an MCR fit "
                                 f"needs at least {MIN_FIT_SAMPLES}")
    return w[ok], i[ok]


def fit_mcr_exponential(omega: np.ndarray, current: np.ndarray,
                        i0: float | None = None) -> ExponentialFit:
    """Least-squares I = i0 + i_max (1 - exp(-|w|/k)); ``i0`` fixed when given, else fitted.

    Standard errors are from the covariance of the Gauss-Newton solution scaled by the residual
    variance (valid for independent, homoscedastic current noise)."""
    w, y = _clean(omega, current)
    wmax = float(np.max(w))
    if wmax <= 0:
        raise NotEnoughDataError("no turning in the MCR samples (all rates are zero)")
    lo_mask = w <= np.percentile(w, 10)
    i0_guess = float(np.median(y[lo_mask])) if i0 is None else float(i0)
    span = max(float(np.percentile(y, 95)) - i0_guess, 1e-3)
    k_guess = max(0.3 * wmax, 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        try:
            if i0 is None:
                popt, pcov = curve_fit(lambda x, a, b, c: mcr_exponential(x, a, b, c), w, y,
                                       p0=[span, k_guess, i0_guess],
                                       bounds=([0.0, 1e-4, -np.inf], [np.inf, 100.0, np.inf]),
                                       method="trf", x_scale="jac", max_nfev=2000)
                names = ("i_max", "k", "i0")
            else:
                popt, pcov = curve_fit(lambda x, a, b: mcr_exponential(x, a, b, i0), w, y,
                                       p0=[span, k_guess], bounds=([0.0, 1e-4], [np.inf, 100.0]),
                                       method="trf", x_scale="jac", max_nfev=2000)
                names = ("i_max", "k")
        except (RuntimeError, ValueError) as exc:
            raise NotEnoughDataError(f"exponential MCR fit did not converge ({exc})") from None
    err = np.sqrt(np.clip(np.diag(pcov), 0, None)) if np.all(np.isfinite(pcov)) else np.full(len(popt), np.nan)
    i_max, k = float(popt[0]), float(popt[1])
    i0_fit = float(popt[2]) if i0 is None else float(i0)
    yhat = mcr_exponential(w, i_max, k, i0_fit)
    stderr = {n: float(e) for n, e in zip(names, err)}
    if i0 is not None:
        stderr["i0"] = 0.0
    return ExponentialFit(i_max, k, i0_fit, stderr, float(np.sqrt(np.mean((y - yhat) ** 2))),
                          fit_percent(y, yhat), int(w.size))


def fit_mcr_cubic(omega: np.ndarray, current: np.ndarray) -> CubicFit:
    """Least-squares I = k3 |w|^3 + k2 |w|^2 + k1 |w| + k0 (Eq 6), coefficients [k3, k2, k1, k0]."""
    w, y = _clean(omega, current)
    # scale |w| so the Vandermonde matrix is well conditioned, then map the coefficients back
    s = float(np.max(w)) or 1.0
    x = w / s
    a = np.vander(x, 4)
    coef_s, _, rank, _ = np.linalg.lstsq(a, y, rcond=None)
    yhat = a @ coef_s
    resid = y - yhat
    dof = max(w.size - 4, 1)
    sigma2 = float(resid @ resid) / dof
    try:
        cov_s = sigma2 * np.linalg.inv(a.T @ a)
        err_s = np.sqrt(np.clip(np.diag(cov_s), 0, None))
    except np.linalg.LinAlgError:
        err_s = np.full(4, np.nan)
    powers = np.array([3, 2, 1, 0])
    coef = coef_s / s ** powers
    err = err_s / s ** powers
    return CubicFit(tuple(float(c) for c in coef), tuple(float(e) for e in err),
                    float(np.sqrt(np.mean(resid ** 2))), fit_percent(y, yhat), int(w.size))


def noise_std(omega: np.ndarray, current: np.ndarray, cubic: CubicFit | None = None) -> float:
    """delta = std(I_cubic - I), the scatter of the current about the cubic (Eq 7)."""
    w, y = _clean(omega, current)
    c = cubic or fit_mcr_cubic(w, y)
    return float(np.std(mcr_cubic(w, c.coef) - y))
