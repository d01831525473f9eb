"""Curve fits of the MCR data: exponential (Eq 3, with a zero-rate offset) and cubic (Eq 6)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import NotEnoughDataError
from .models import mcr_cubic, mcr_exponential


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """Inner product without BLAS: OpenBLAS threads long dot products, and on a busy shared
    machine its spinning threads cost more than the arithmetic."""
    return float(np.einsum("i,i->", a, b))


def _gram(a: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ik->jk", a, a)


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """Normalised-RMSE fit in percent: 100 (1 - ||y - yhat|| / ||y - mean(y)||); 100 is perfect,
    0 is no better than the mean (the "fit %" of system identification)."""
    dy = y - np.mean(y)
    den = float(np.sqrt(_dot(dy, dy)))
    if den == 0.0:
        return float("nan")
    r = y - yhat
    return 100.0 * (1.0 - float(np.sqrt(_dot(r, r))) / den)


@dataclass(frozen=True)
class ExponentialFit:
    i_max: float
    k: float
    i0: float
    stderr: dict[str, float]
    rmse: float
    fit_percent: float
    n: int
    k_at_bound: bool = False  # K ran to the search limit: the data do not pin the curve down

    @property
    def identifiable(self) -> bool:
        """False when K hit its search limit, i_max is 0, or K is less certain than its size."""
        se_k = self.stderr.get("k", float("nan"))
        return (not self.k_at_bound) and self.i_max > 0 and bool(np.isfinite(se_k)) and se_k < self.k

    def predict(self, w: np.ndarray) -> np.ndarray:
        return mcr_exponential(w, self.i_max, self.k, self.i0)

    def to_dict(self) -> dict[str, Any]:
        return {"i_max": self.i_max, "k": self.k, "i0": self.i0, "stderr": dict(self.stderr),
                "rmse": self.rmse, "fit_percent": self.fit_percent, "n": self.n,
                "identifiable": self.identifiable}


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
SEARCH_SAMPLES = 20000


def _clean(omega: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = np.abs(np.asarray(omega, dtype=np.float64))
    i = np.asarray(current, dtype=np.float64)
    ok = np.isfinite(w) & np.isfinite(i)
    if ok.sum() < MIN_FIT_SAMPLES:
        raise NotEnoughDataError(f"only {int(ok.sum())} (rate, current) samples; an MCR fit "
                                 f"needs at least {MIN_FIT_SAMPLES}")
    return w[ok], i[ok]


def _linear_given_k(w: np.ndarray, y: np.ndarray, k: float,
                    i0: float | None) -> tuple[float, float, float]:
    """(i_max, i0, SSE) minimising the squared error for a fixed K (the model is linear in
    i_max and i0 once K is fixed)."""
    # |w|/k is capped: beyond 40 the exponential is below 1e-17 of one, and letting it run
    # into the denormal range makes exp() two orders of magnitude slower
    g = -np.expm1(-np.minimum(w / k, 40.0))
    if i0 is None:
        n = float(w.size)
        sg, sy = float(g.sum()), float(y.sum())
        sgg, sgy = _dot(g, g), _dot(g, y)
        det = n * sgg - sg * sg
        if det <= 1e-12 * n * max(sgg, 1e-300):
            a, b = 0.0, sy / n
        else:
            a = (n * sgy - sg * sy) / det
            b = (sgg * sy - sg * sgy) / det
            if a < 0.0:  # a falling "MCR curve" is no shear curve: i_max >= 0
                a, b = 0.0, sy / n
    else:
        yy = y - i0
        sgg = _dot(g, g)
        a = max(_dot(g, yy) / sgg, 0.0) if sgg > 0 else 0.0
        b = float(i0)
    r = y - b - a * g
    return a, b, _dot(r, r)


def fit_mcr_exponential(omega: np.ndarray, current: np.ndarray,
                        i0: float | None = None) -> ExponentialFit:
    """Least-squares I = i0 + i_max (1 - exp(-|w|/k)); ``i0`` fixed when given, else fitted.

    Variable projection: for each K the best i_max and i0 are a linear solve, so the search is
    one-dimensional in log K (a coarse grid, then bounded Brent) - fast on hours of samples and
    free of starting-value trouble. Standard errors are from the Gauss-Newton covariance at the
    optimum scaled by the residual variance (independent, homoscedastic current noise)."""
    from scipy.optimize import minimize_scalar

    w, y = _clean(omega, current)
    wmax = float(np.max(w))
    if wmax <= 0:
        raise NotEnoughDataError("no turning in the MCR samples (all rates are zero)")
    lo, hi = np.log(max(wmax * 1e-3, 1e-4)), np.log(min(wmax * 50.0, 100.0))
    if not lo < hi:   # |w| beyond 1e5 rad/s: damaged data, no K range to search
        raise NotEnoughDataError(f"turn rates up to {wmax:.3g} rad/s: no plausible MCR curve "
                                 "(damaged gyro data?)")
    # locate K on a regular subsample (hours of 100 Hz data hold far more samples than the
    # three parameters need), then polish on all samples below
    stride = max(1, w.size // SEARCH_SAMPLES)
    ws, ys = w[::stride], y[::stride]
    grid = np.linspace(lo, hi, 12)
    sse = np.array([_linear_given_k(ws, ys, float(np.exp(x)), i0)[2] for x in grid])
    j = int(np.argmin(sse))
    a_lo, a_hi = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
    opt = minimize_scalar(lambda x: _linear_given_k(ws, ys, float(np.exp(x)), i0)[2],
                          bounds=(a_lo, a_hi), method="bounded",
                          options={"xatol": 1e-5})
    x_best = float(opt.x) if opt.fun <= sse[j] else float(grid[j])
    if stride > 1:
        # a few secant steps on d SSE / d log K with all samples
        f = lambda x: _linear_given_k(w, y, float(np.exp(x)), i0)[2]  # noqa: E731
        hstep = 1e-3
        for _ in range(4):
            f0, fp, fm = f(x_best), f(x_best + hstep), f(x_best - hstep)
            curv = (fp - 2 * f0 + fm) / hstep ** 2
            if not curv > 0:
                break
            step = float(np.clip(-(fp - fm) / (2 * hstep) / curv, -0.2, 0.2))
            x_best = float(np.clip(x_best + step, lo, hi))
            if abs(step) < 1e-6:
                break
    k = float(np.exp(x_best))
    at_bound = bool(x_best >= hi - 1e-3 or x_best <= lo + 1e-3)
    i_max, i0_fit, sse_best = _linear_given_k(w, y, k, i0)
    x = np.minimum(w / k, 40.0)
    e = np.exp(-x)
    cols = [-np.expm1(-x), -i_max * (w / (k * k)) * e]
    names = ["i_max", "k"]
    if i0 is None:
        cols.append(np.ones_like(w))
        names.append("i0")
    jac = np.column_stack(cols)
    dof = max(w.size - len(names), 1)
    try:
        cov = (sse_best / dof) * np.linalg.inv(_gram(jac))
        err = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        err = np.full(len(names), np.nan)
    stderr = {n: float(v) for n, v in zip(names, err)}
    if i0 is not None:
        stderr["i0"] = 0.0
    yhat = y - (y - i0_fit - i_max * cols[0])
    return ExponentialFit(float(i_max), k, float(i0_fit), stderr,
                          float(np.sqrt(sse_best / w.size)), fit_percent(y, yhat), int(w.size),
                          at_bound)


def fit_mcr_cubic(omega: np.ndarray, current: np.ndarray) -> CubicFit:
    """Least-squares I = k3 |w|^3 + k2 |w|^2 + k1 |w| + k0 (Eq 6), coefficients [k3, k2, k1, k0]."""
    w, y = _clean(omega, current)
    # scale |w| so the Vandermonde matrix is well conditioned, then map the coefficients back
    s = float(np.max(w)) or 1.0
    x = w / s
    a = np.vander(x, 4)
    ata = _gram(a)
    try:
        coef_s = np.linalg.solve(ata, np.einsum("ij,i->j", a, y))
    except np.linalg.LinAlgError:
        raise NotEnoughDataError("cubic MCR fit is singular (too few distinct rates)") from None
    yhat = np.einsum("ij,j->i", a, coef_s)
    resid = y - yhat
    dof = max(w.size - 4, 1)
    sigma2 = _dot(resid, resid) / dof
    try:
        cov_s = sigma2 * np.linalg.inv(ata)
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
