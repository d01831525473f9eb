"""Autocorrelation-aware statistics for residual diagnostics.

Robot logs carry coloured sensor noise (AR(1) with rho ~ 0.8 is common), so every test here
either uses a HAC (Newey-West, Bartlett kernel) covariance computed within runs, a
cluster-by-run covariance for regressors that are constant within a run, or an effective
sample size. i.i.d. formulas (F tests, 2/sqrt(N) bands) are badly anti-conservative on such
data (see docs/diagnose.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps


def run_slices(runs: np.ndarray) -> list[np.ndarray]:
    """Index arrays of each contiguous run (rows are ordered by time within a run)."""
    runs = np.asarray(runs)
    if runs.size == 0:
        return []
    cut = np.nonzero(runs[1:] != runs[:-1])[0] + 1
    bounds = np.concatenate([[0], cut, [runs.size]])
    return [np.arange(bounds[k], bounds[k + 1]) for k in range(bounds.size - 1)]


def lag1_autocorr(x: np.ndarray, runs: np.ndarray | None = None) -> float:
    """Pooled lag-1 autocorrelation within runs (never across a run boundary)."""
    x = np.asarray(x, dtype=float)
    if runs is None:
        runs = np.zeros(x.size, dtype=int)
    num = den = 0.0
    for idx in run_slices(runs):
        v = x[idx] - x[idx].mean()
        if v.size < 3:
            continue
        num += float(v[1:] @ v[:-1])
        den += float(v @ v)
    if den <= 0:
        return 0.0
    return float(np.clip(num / den, -0.99, 0.99))


def andrews_bandwidth(x: np.ndarray, runs: np.ndarray) -> int:
    """Data-driven Bartlett bandwidth (Andrews 1991, AR(1) plug-in), at least 20 lags.

    For rho = 0.8 and 250 samples a run this gives ~20, the value that held the false-alarm rate
    near nominal in the experiments behind docs/diagnose.md."""
    rho = lag1_autocorr(x, runs)
    sizes = [idx.size for idx in run_slices(runs)]
    n_run = float(np.median(sizes)) if sizes else float(len(x))
    alpha = 4 * rho ** 2 / ((1 - rho) ** 2 * (1 + rho) ** 2)
    bw = 1.1447 * (alpha * n_run) ** (1.0 / 3.0)
    lags = max(20, int(math.ceil(bw)))
    return int(min(lags, max(1, int(n_run // 4))))


def hac_meat(U: np.ndarray, runs: np.ndarray, lags: int) -> np.ndarray:
    """Newey-West long-run covariance of per-sample score rows U (n, p), summed over runs.

    Lags never cross a run boundary, so runs are treated as independent panels."""
    U = np.asarray(U, dtype=float)
    if U.ndim == 1:
        U = U[:, None]
    p = U.shape[1]
    S = np.zeros((p, p))
    for idx in run_slices(runs):
        u = U[idx]
        S += u.T @ u
        L = min(lags, u.shape[0] - 1)
        for lag in range(1, L + 1):
            w = 1.0 - lag / (L + 1.0)
            G = u[lag:].T @ u[:-lag]
            S += w * (G + G.T)
    return S


def cluster_meat(U: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """Cluster-by-run covariance of the score sums (for regressors constant within a run)."""
    U = np.asarray(U, dtype=float)
    if U.ndim == 1:
        U = U[:, None]
    S = np.zeros((U.shape[1], U.shape[1]))
    for idx in run_slices(runs):
        s = U[idx].sum(axis=0)
        S += np.outer(s, s)
    return S


# Fewest runs for the jackknife intervals (below, the HAC covariance with a normal reference).
JACKKNIFE_RUNS = 5


def run_jackknife(x: np.ndarray, fold_x: Sequence[np.ndarray]) -> np.ndarray | None:
    """Delete-one-run jackknife covariance (G-1)/G sum_g (x_g - x)(x_g - x)' (CR3, centred at
    the full-data estimate) from the leave-one-run-out fold estimates.

    Why not the HAC sandwich for intervals: its Bartlett kernel within runs does not see
    misfit that is shared within a run and differs between runs (a soil model's residual on
    one load), which a term persistent within a run (a battery level per run) picks up. Over
    replicates the testbed coefficients scattered 1.3-1.4 times their HAC standard errors
    (docs/diagnose.md, "Measured: proposal, nulls and --with-term"). CR3 with a t(G-1) reference
    is the few-cluster choice of MacKinnon, Nielsen and Webb (2023); the cluster sandwich
    (CR1) cannot serve here, its meat has rank G - 1 with as many parameters as runs."""
    if len(fold_x) < JACKKNIFE_RUNS:
        return None
    D = np.array(fold_x) - x[None, :]
    G = D.shape[0]
    return (G - 1) / G * (D.T @ D)


def residualize(G: np.ndarray, J: np.ndarray) -> np.ndarray:
    """G with its projection on the columns of J removed (Frisch-Waugh-Lovell)."""
    if J.size == 0:
        return G
    coef, *_ = np.linalg.lstsq(J, G, rcond=None)
    return G - J @ coef


@dataclass(frozen=True)
class ScoreTest:
    stat: float           # robust chi-square (or F * df for the cluster version)
    df: int
    p: float
    t: float              # signed sqrt of the stat for one column (used by the bootstrap)
    kind: str             # "hac" | "cluster-by-run" | "not-testable"
    between_run_fraction: float


def score_test(r: np.ndarray, J: np.ndarray, G: np.ndarray, n_out: int, runs: np.ndarray,
               lags: int | None = None, min_runs_varying: int = 5,
               between_threshold: float = 0.8) -> ScoreTest:
    """Robust test that the columns G add nothing beyond the base Jacobian J.

    r (n_out*n,), J (n_out*n, p), G (n_out*n, k) are stacked output-major (all samples of output 0,
    then output 1, ...). The score of each time sample sums over outputs, so a sample's outputs
    share one HAC term. Regressors that live mostly between runs get a cluster-by-run covariance
    with an F reference on (runs - 1) degrees of freedom, or "not-testable" with too few runs.
    """
    r = np.asarray(r, float)
    n = r.size // n_out
    Gt = residualize(G, J)
    e0 = r - J @ np.linalg.lstsq(J, r, rcond=None)[0] if J.size else r
    keep = np.linalg.norm(Gt, axis=0) > 1e-9 * max(1.0, float(np.linalg.norm(G)))
    if not keep.any():
        return ScoreTest(0.0, 0, 1.0, 0.0, "not-testable", float("nan"))
    Gt = Gt[:, keep]
    s = (Gt * e0[:, None]).sum(axis=0)
    # Wald form of the auxiliary regression r ~ [J, G] (as statsmodels' HAC t test): the meat
    # uses the unrestricted residual, so a real effect does not inflate its own variance.
    e1 = e0 - Gt @ np.linalg.lstsq(Gt, e0, rcond=None)[0]
    U = (Gt * e1[:, None]).reshape(n_out, n, -1).sum(axis=0)
    # Share of the candidate's (residualized) variation that is between runs.
    per_sample = Gt.reshape(n_out, n, -1).sum(axis=0)
    tot = float((per_sample ** 2).sum())
    between = 0.0
    slices = run_slices(runs)
    for idx in slices:
        between += idx.size * float((per_sample[idx].mean(axis=0) ** 2).sum())
    frac = between / tot if tot > 0 else 0.0
    # Columns can coincide at the null (two parameters with the same first-order effect).
    k = int(np.linalg.matrix_rank(Gt / np.linalg.norm(Gt, axis=0), tol=1e-6))
    if frac > between_threshold:
        varying = _distinct_run_levels(per_sample, slices)
        if varying < min_runs_varying:
            return ScoreTest(float("nan"), k, float("nan"), float("nan"), "not-testable", frac)
        M = cluster_meat(U, runs)
        R = len(slices)
        stat = _quad(s, M * R / max(R - 1, 1))
        p = float(sps.f.sf(stat / k, k, max(R - 1, 1)))
        kind = "cluster-by-run"
    else:
        L = lags if lags is not None else andrews_bandwidth(e0.reshape(n_out, n).sum(axis=0), runs)
        M = hac_meat(U, runs, L)
        stat = _quad(s, M)
        p = float(sps.chi2.sf(stat, k))
        kind = "hac"
    t = math.copysign(math.sqrt(max(stat, 0.0)), float(s[0])) if k == 1 else math.sqrt(max(stat, 0.0))
    return ScoreTest(float(stat), k, p, t, kind, frac)


def _distinct_run_levels(per_sample: np.ndarray, slices: list[np.ndarray]) -> int:
    means = np.array([per_sample[idx].mean(axis=0) for idx in slices])
    if means.size == 0:
        return 0
    spread = np.abs(means - np.median(means, axis=0)).max(axis=1)
    scale = max(float(np.abs(means).max()), 1e-300)
    return int(np.sum(spread > 1e-3 * scale)) + 1


def _quad(s: np.ndarray, M: np.ndarray) -> float:
    Minv = np.linalg.pinv(M, rcond=1e-12)
    return float(s @ Minv @ s)


def holm(p: list[float], m: int | None = None) -> list[float]:
    """Holm step-down adjusted p-values (NaN entries stay NaN and do not count).

    m: size of the whole family when p holds only its smallest members (at least len(p))."""
    arr = np.asarray(p, float)
    out = np.full(arr.shape, np.nan)
    ok = np.nonzero(np.isfinite(arr))[0]
    m = max(ok.size, int(m or 0))
    if ok.size == 0:
        return out.tolist()
    order = ok[np.argsort(arr[ok])]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * arr[i]))
        out[i] = running
    return out.tolist()


def effective_n(n: int, rho: float) -> float:
    """AR(1) effective sample size for a mean: n (1 - rho)/(1 + rho), at least 1."""
    rho = float(np.clip(rho, -0.99, 0.99))
    return max(1.0, n * (1 - rho) / (1 + rho))


@dataclass(frozen=True)
class Bin:
    lo: float
    hi: float
    center: float
    n: int
    n_eff: float
    mean: float
    ci_low: float
    ci_high: float

    def to_dict(self) -> dict:
        return {"lo": self.lo, "hi": self.hi, "center": self.center, "n": self.n,
                "n_eff": self.n_eff, "mean": self.mean, "ci": [self.ci_low, self.ci_high]}


def binned_residuals(x: np.ndarray, e: np.ndarray, runs: np.ndarray, n_bins: int = 8,
                     level: float = 0.95) -> list[Bin]:
    """Mean residual in quantile bins of x, with CIs from an AR(1) effective sample size.

    rho is the residual's pooled lag-1 autocorrelation; within a bin neighbours in time are
    mostly neighbours in x too, so the full-series rho is a fair (slightly conservative) choice."""
    x = np.asarray(x, float)
    e = np.asarray(e, float)
    ok = np.isfinite(x) & np.isfinite(e)
    if ok.sum() < 2 * n_bins:
        return []
    rho = max(0.0, lag1_autocorr(e, runs))
    edges = np.unique(np.quantile(x[ok], np.linspace(0, 1, n_bins + 1)))
    if edges.size < 3:
        return []
    which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
    z = sps.norm.ppf(0.5 + level / 2)
    out: list[Bin] = []
    sd_all = float(np.std(e[ok]))
    for b in range(edges.size - 1):
        m = ok & (which == b)
        nb = int(m.sum())
        if nb < 2:
            continue
        ne = effective_n(nb, rho)
        mu = float(e[m].mean())
        sd = float(np.std(e[m], ddof=1)) if nb > 1 else sd_all
        half = z * sd / math.sqrt(ne)
        out.append(Bin(float(edges[b]), float(edges[b + 1]), float(np.median(x[m])), nb, ne, mu,
                       mu - half, mu + half))
    return out


@dataclass(frozen=True)
class CrossCorr:
    variable: str
    lags: list[int]
    values: list[float]
    band: float            # 99 % band (Bartlett variance for two coloured series)
    max_abs: float
    lag_at_max: int

    @property
    def exceeds(self) -> bool:
        return self.max_abs > self.band

    def to_dict(self) -> dict:
        return {"variable": self.variable, "lags": self.lags, "values": self.values,
                "band": self.band, "max_abs": self.max_abs, "lag_at_max": self.lag_at_max,
                "exceeds_band": self.exceeds}


def _acf(x: np.ndarray, K: int) -> np.ndarray:
    x = x - x.mean()
    d = float(x @ x)
    if d <= 0:
        return np.zeros(K + 1)
    return np.array([float(x[k:] @ x[: x.size - k]) / d for k in range(K + 1)])


def cross_correlation(e: np.ndarray, u: np.ndarray, runs: np.ndarray, name: str,
                      max_lag: int = 20, level: float = 0.99) -> CrossCorr | None:
    """Residual-input cross-correlation pooled over runs with a Bartlett-corrected band.

    Under independence var(r_eu(k)) ~ sum_j rho_e(j) rho_u(j) / N; the i.i.d. 1/N badly understates
    it when both series are coloured."""
    e = np.asarray(e, float)
    u = np.asarray(u, float)
    ok = np.isfinite(e) & np.isfinite(u)
    if ok.sum() < 4 * max_lag:
        return None
    num = np.zeros(2 * max_lag + 1)
    see = suu = 0.0
    bart = 0.0
    N = 0
    for idx in run_slices(runs):
        idx = idx[ok[idx]]
        if idx.size < 2 * max_lag + 2:
            continue
        a = e[idx] - e[idx].mean()
        b = u[idx] - u[idx].mean()
        see += float(a @ a)
        suu += float(b @ b)
        for j, k in enumerate(range(-max_lag, max_lag + 1)):
            num[j] += float(a[k:] @ b[: b.size - k]) if k >= 0 else float(a[: a.size + k] @ b[-k:])
        K = min(idx.size - 1, 5 * max_lag)
        ra, rb = _acf(a, K), _acf(b, K)
        bart += idx.size * (1.0 + 2.0 * float(ra[1:] @ rb[1:]))
        N += idx.size
    if N == 0 or see <= 0 or suu <= 0:
        return None
    vals = num / math.sqrt(see * suu)
    var = max(bart / N, 1e-12) / N
    band = float(sps.norm.ppf(0.5 + level / 2) * math.sqrt(var))
    j = int(np.argmax(np.abs(vals)))
    return CrossCorr(name, list(range(-max_lag, max_lag + 1)), [float(v) for v in vals], band,
                     float(abs(vals[j])), j - max_lag)
