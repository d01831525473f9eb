"""The chapter's linearized estimator of c and phi (methods.md 2.2, Iagnemma Eqs 9-18).

Normal and shear stress are approximated by triangles peaking at theta_m (theta2 = 0). With
f1 = theta1 cos theta_m - theta_m cos theta1 - theta1 + theta_m and
f2 = theta_m sin theta1 - theta1 sin theta_m, every sample gives one equation linear in
x = [c, tan phi]:

    kappa2 T = kappa1 c + kappa1 (kappa3 W + kappa4 T) tan phi
    kappa1 = 1 - exp(-(r/k)[(theta1 - theta_m) - (1 - i)(sin theta1 - sin theta_m)])
    kappa2 = 2 / (r^2 b theta1),  kappa3 = theta_m (theta1 - theta_m) / (r b f1),
    kappa4 = 2 f2 / (r^2 b theta1 f1)

Stacked over samples: K1 = K2 x, solved by least squares or by ridge on columns scaled to unit
RMS (column 2 is 1e3-1e5 times column 1, so unscaled ridge would drive c to zero). The
linearization itself is biased (c up to ~3x high on exact data); estimate.py removes that.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ..errors import NotEnoughDataError, UsageError


@dataclass(frozen=True)
class LinearizedRows:
    a_c: np.ndarray      # kappa1
    a_tan: np.ndarray    # kappa1 (kappa3 W + kappa4 T)
    rhs: np.ndarray      # kappa2 T
    valid: np.ndarray    # rows with finite, positive geometry


def theta_m_of(theta1: np.ndarray, slip: np.ndarray, theta_m: str = "half",
               c1: float = 0.43, c2: float = 0.32) -> np.ndarray:
    if theta_m == "half":
        return 0.5 * theta1
    if theta_m == "c1c2":
        return (c1 + c2 * slip) * theta1
    raise UsageError(f"theta_m must be 'half' or 'c1c2', not {theta_m!r}")


def linearized_rows(W: np.ndarray, T: np.ndarray, theta1: np.ndarray, slip: np.ndarray,
                    radius: float, width: float, *, theta_m: str = "half", c1: float = 0.43,
                    c2: float = 0.32, shear_k: float = 0.025) -> LinearizedRows:
    W, T, th1, i = (np.asarray(a, dtype=np.float64) for a in (W, T, theta1, slip))
    r, b = float(radius), float(width)
    thm = theta_m_of(th1, i, theta_m, c1, c2)
    f1 = th1 * np.cos(thm) - thm * np.cos(th1) - th1 + thm
    f2 = thm * np.sin(th1) - th1 * np.sin(thm)
    with np.errstate(divide="ignore", invalid="ignore"):
        k1 = -np.expm1(-(r / shear_k) * ((th1 - thm) - (1.0 - i) * (np.sin(th1) - np.sin(thm))))
        k2 = 2.0 / (r * r * b * th1)
        k3 = thm * (th1 - thm) / (r * b * f1)
        k4 = 2.0 * f2 / (r * r * b * th1 * f1)
        a_tan = k1 * (k3 * W + k4 * T)
        rhs = k2 * T
    valid = (np.isfinite(k1) & np.isfinite(a_tan) & np.isfinite(rhs) & (th1 > 0)
             & (thm > 0) & (thm < th1) & (f1 > 0) & (k1 > 0))
    return LinearizedRows(k1, a_tan, rhs, valid)


@dataclass(frozen=True)
class LinearizedEstimate:
    c: float                 # Pa
    phi: float               # rad
    tan_phi: float
    condition_number: float  # of the column-scaled design matrix
    n_samples: int
    ridge: float
    ci_c: tuple[float, float]      # Pa, 95 %
    ci_phi: tuple[float, float]    # rad, 95 %
    theta_m: str
    shear_k: float
    residual_rms: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"estimator": "linearized", "c_kpa": self.c / 1e3, "phi_deg": float(np.degrees(self.phi)),
                "tan_phi": self.tan_phi, "condition_number": self.condition_number,
                "n_samples": self.n_samples, "ridge": self.ridge,
                "ci": {"c_kpa": [self.ci_c[0] / 1e3, self.ci_c[1] / 1e3],
                       "phi_deg": [float(np.degrees(self.ci_phi[0])), float(np.degrees(self.ci_phi[1]))]},
                "theta_m": self.theta_m, "shear_k_m": self.shear_k, "residual_rms": self.residual_rms,
                **self.extra}


def solve_rows(a_c: np.ndarray, a_tan: np.ndarray, rhs: np.ndarray, ridge: float = 0.0,
               ) -> tuple[np.ndarray, float, np.ndarray, float]:
    """x = [c, tan phi], condition number of the scaled design, covariance of x, residual RMS.

    Columns are scaled to unit RMS; ridge adds ``ridge`` * n_rows to the scaled normal matrix
    (so its strength does not depend on the number of samples)."""
    A = np.column_stack([a_c, a_tan])
    n = A.shape[0]
    if n < 2:
        raise NotEnoughDataError(f"linearized estimator needs >= 2 valid samples, got {n}")
    s = np.sqrt(np.mean(A * A, axis=0))
    s[s == 0] = 1.0
    As = A / s
    G = As.T @ As
    cond = float(np.linalg.cond(As))
    Gr = G + ridge * n * np.eye(2)
    xs = np.linalg.solve(Gr, As.T @ rhs)
    x = xs / s
    res = rhs - A @ x
    dof = max(n - 2, 1)
    s2 = float(res @ res) / dof
    Ginv = np.linalg.inv(Gr)
    cov_s = s2 * Ginv @ G @ Ginv
    cov = cov_s / np.outer(s, s)
    return x, cond, cov, float(np.sqrt(np.mean(res * res)))


def estimate_linearized(W: np.ndarray, T: np.ndarray, theta1: np.ndarray, slip: np.ndarray,
                        radius: float, width: float, *, theta_m: str = "half", c1: float = 0.43,
                        c2: float = 0.32, shear_k: float = 0.025, ridge: float = 0.0,
                        ) -> LinearizedEstimate:
    """Batch estimate over all samples (the chapter's Eq. 17, or its ridge form)."""
    rows = linearized_rows(W, T, theta1, slip, radius, width, theta_m=theta_m, c1=c1, c2=c2,
                           shear_k=shear_k)
    v = rows.valid
    x, cond, cov, rms = solve_rows(rows.a_c[v], rows.a_tan[v], rows.rhs[v], ridge)
    c, tphi = float(x[0]), float(x[1])
    # Coloured sensor noise: inflate the i.i.d. covariance by the AR(1) factor of the residuals
    # (in sample order), as the full estimator does.
    res = rows.rhs[v] - (rows.a_c[v] * c + rows.a_tan[v] * tphi)
    e = res - res.mean()
    rho = float(np.clip((e[1:] @ e[:-1]) / (e @ e), 0.0, 0.98)) if e.size > 2 and e @ e > 0 else 0.0
    cov = cov * (1 + rho) / (1 - rho)
    sd_c, sd_t = float(np.sqrt(max(cov[0, 0], 0))), float(np.sqrt(max(cov[1, 1], 0)))
    phi = float(np.arctan(tphi))
    ci_phi = (float(np.arctan(tphi - 1.96 * sd_t)), float(np.arctan(tphi + 1.96 * sd_t)))
    return LinearizedEstimate(c=c, phi=phi, tan_phi=tphi, condition_number=cond,
                              n_samples=int(np.count_nonzero(v)), ridge=ridge,
                              ci_c=(c - 1.96 * sd_c, c + 1.96 * sd_c), ci_phi=ci_phi,
                              theta_m=theta_m, shear_k=shear_k, residual_rms=rms,
                              extra={"ci_method": ("least-squares covariance s^2 (A^T A)^-1 inflated by the AR(1) "
                                                 "factor (1+rho)/(1-rho) of the residuals; 95 % normal; "
                                                 "excludes the linearization bias"),
                                   "ar1_rho": rho})


@dataclass(frozen=True)
class RunningEstimate:
    end_index: np.ndarray   # index (into the valid rows) of each window's last sample
    c: np.ndarray           # Pa
    phi: np.ndarray         # rad
    condition_number: np.ndarray
    window: int
    # Expanding-window estimate (all samples up to each window end): how the estimate
    # converges as data accumulate, as in the chapter's Figure 8.
    c_cumulative: Optional[np.ndarray] = None
    phi_cumulative: Optional[np.ndarray] = None

    def to_dict(self) -> dict[str, Any]:
        d = {"window": self.window, "end_index": self.end_index.tolist(),
             "c_kpa": (self.c / 1e3).tolist(), "phi_deg": np.degrees(self.phi).tolist(),
             "condition_number": self.condition_number.tolist()}
        if self.c_cumulative is not None and self.phi_cumulative is not None:
            d["c_kpa_cumulative"] = (self.c_cumulative / 1e3).tolist()
            d["phi_deg_cumulative"] = np.degrees(self.phi_cumulative).tolist()
        return d


def running_estimate(W: np.ndarray, T: np.ndarray, theta1: np.ndarray, slip: np.ndarray,
                     radius: float, width: float, *, window: int = 30, theta_m: str = "half",
                     c1: float = 0.43, c2: float = 0.32, shear_k: float = 0.025,
                     ridge: float = 0.0, scale: Optional[np.ndarray] = None) -> RunningEstimate:
    """Estimate over each sliding window of ``window`` consecutive valid samples (the chapter
    used 30), in O(n) from cumulative sums of the 2x2 normal equations. Columns are scaled by
    the global column RMS (``scale`` to override)."""
    if window < 2:
        raise UsageError("window must be >= 2 samples")
    rows = linearized_rows(W, T, theta1, slip, radius, width, theta_m=theta_m, c1=c1, c2=c2,
                           shear_k=shear_k)
    v = rows.valid
    a, b_, y = rows.a_c[v], rows.a_tan[v], rows.rhs[v]
    n = a.size
    if n < window:
        raise NotEnoughDataError(f"running estimate needs >= {window} valid samples, got {n}")
    s = scale if scale is not None else np.sqrt([np.mean(a * a), np.mean(b_ * b_)])
    a, b_ = a / s[0], b_ / s[1]

    def wsum(x: np.ndarray) -> np.ndarray:
        cs = np.concatenate([[0.0], np.cumsum(x)])
        return cs[window:] - cs[:-window]

    def solve2(gaa, gab, gbb, ya, yb, lam):
        det = (gaa + lam) * (gbb + lam) - gab * gab
        with np.errstate(divide="ignore", invalid="ignore"):
            return (((gbb + lam) * ya - gab * yb) / det / s[0],
                    ((gaa + lam) * yb - gab * ya) / det / s[1])

    def csum(x: np.ndarray) -> np.ndarray:
        return np.cumsum(x)[window - 1:]

    cnt = np.arange(window, n + 1, dtype=float)
    cc, ct = solve2(csum(a * a), csum(a * b_), csum(b_ * b_), csum(a * y), csum(b_ * y), ridge * cnt)

    gaa, gab, gbb = wsum(a * a), wsum(a * b_), wsum(b_ * b_)
    ya, yb = wsum(a * y), wsum(b_ * y)
    lam = ridge * window
    gaa_r, gbb_r = gaa + lam, gbb + lam
    det = gaa_r * gbb_r - gab * gab
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = (gbb_r * ya - gab * yb) / det / s[0]
        xt = (gaa_r * yb - gab * ya) / det / s[1]
        tr = gaa + gbb
        disc = np.sqrt(np.maximum(tr * tr / 4 - (gaa * gbb - gab * gab), 0.0))
        ev_max, ev_min = tr / 2 + disc, np.maximum(tr / 2 - disc, 0.0)
        cond = np.sqrt(ev_max / ev_min)
    return RunningEstimate(end_index=np.arange(window - 1, n), c=xc, phi=np.arctan(xt),
                           condition_number=cond, window=window, c_cumulative=cc,
                           phi_cumulative=np.arctan(ct))
