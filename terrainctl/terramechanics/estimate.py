"""Full Wong–Reece estimator: bounded nonlinear least squares of the whole model.

Each sample's measured entry angle theta1 = acos(1 - z/r) and slip i go into the Wong–Reece
integrals (wong_reece.wheel_forces); the parameters are fitted so that the predicted W, T and,
when measured, DP match the measurements:

    min_p  sum_j [(W_j - W(p))/s_W]^2 + [(T_j - T(p))/s_T]^2 + [(DP_j - DP(p))/s_DP]^2

p = (c, phi, k, n, K, c1, c2) with K = k_c/b + k_phi (one wheel width cannot separate k_c and
k_phi). Each output is divided by its noise scale s (stage 1: 2 % of the output's RMS; stage 2:
the stage-1 residual RMS of that output), so no output dominates by its units.
Parameters known from other tests (``known_parameters``, `fit --known`) are held fixed; on
stiff soil that pins phi (through k) but not c (docs/terramechanics.md, LETE sand).

Confidence intervals: the Gauss–Newton covariance (J^T J)^-1 of the normalised problem times
the residual variance, inflated by the AR(1) variance factor (1 + rho)/(1 - rho) with rho the
lag-1 autocorrelation of the normalised residuals (sensor noise on a testbed is coloured; the
i.i.d. interval would be several times too narrow). 95 % normal intervals; phi, k and K are
fitted in transformed coordinates and their intervals mapped back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..errors import NotEnoughDataError, UsageError
from ..threads import single_thread
from .linearized import estimate_linearized
from .soils import Wheel
from .model import FIT_BOUNDS, PARAMS, WongReeceModel
from .model import from_fit as _from_fit
from .model import to_fit as _to_fit
from .wong_reece import wheel_forces

# The parameter table, bounds and transforms are the one model's (terramechanics.model).
Z95 = 1.959963984540054
STAGE_A_SAMPLES = 600

# Parameters a user may know from other tests (a bevameter's plate-sinkage test gives n, k_c,
# k_phi; a shear test gives k), in the units of the soil table of methods.md 2.4, with the factor
# to SI. c and phi are what the fit is for, so they cannot be given.
KNOWN_UNITS: dict[str, tuple[str, float]] = {
    "n": ("-", 1.0),
    "k_c": ("kN/m^(n+1)", 1e3),
    "k_phi": ("kN/m^(n+2)", 1e3),
    "k": ("m", 1.0),
    "c1": ("-", 1.0),
    "c2": ("-", 1.0),
}


@dataclass(frozen=True)
class WongReeceEstimate:
    params: dict[str, float]          # SI: c Pa, phi rad, k m, n, K, c1, c2
    ci: dict[str, tuple[float, float]]   # SI, 95 %
    stderr: dict[str, float]          # SI (linearised through the transform)
    correlation: dict[str, dict[str, float]]
    fitted: tuple[str, ...]
    outputs: tuple[str, ...]          # ("W", "T", "DP") or ("W", "T")
    rmse: dict[str, float]            # per output, N or N*m
    noise_scale: dict[str, float]
    n_samples: int
    condition_number: float           # of the normalised, column-scaled Jacobian
    ar1_rho: float
    variance_inflation: float
    warnings: list[str] = field(default_factory=list)
    success: bool = True
    nfev: int = 0
    start: dict[str, float] = field(default_factory=dict)
    # d ln W / d ln theta1 per sample at the stage-A solution: the chord of the load balance,
    # part of the objective's definition (diagnose --model soil fits the same objective).
    balance_slope: Optional[np.ndarray] = field(default=None, repr=False, compare=False)

    @property
    def c(self) -> float:
        return self.params["c"]

    @property
    def phi(self) -> float:
        return self.params["phi"]

    def to_dict(self) -> dict[str, Any]:
        def rep(name: str, v: float) -> float:
            return v / 1e3 if name == "c" else float(np.degrees(v)) if name == "phi" else v
        units = {"c": "kPa", "phi": "deg", "k": "m", "n": "-", "K": "N/m^(n+2)", "c1": "-", "c2": "-"}
        return {
            "estimator": "wong-reece",
            "c_kpa": self.c / 1e3, "phi_deg": float(np.degrees(self.phi)),
            "ci": {"c_kpa": [self.ci["c"][0] / 1e3, self.ci["c"][1] / 1e3],
                   "phi_deg": [float(np.degrees(self.ci["phi"][0])), float(np.degrees(self.ci["phi"][1]))],
                   **{k: list(v) for k, v in self.ci.items() if k not in ("c", "phi")}},
            "params": {k: {"value": rep(k, v), "unit": units[k], "fitted": k in self.fitted,
                           "stderr": rep(k, self.stderr[k]) if k in self.stderr else None}
                       for k, v in self.params.items()},
            "correlations": self.correlation,
            "outputs": list(self.outputs), "rmse": self.rmse, "noise_scale": self.noise_scale,
            "n_samples": self.n_samples, "condition_number": self.condition_number,
            "ci_method": ("Gauss-Newton covariance of the noise-normalised fit, inflated by the "
                          "AR(1) factor (1+rho)/(1-rho) of the residuals; 95 % normal"),
            "ar1_rho": self.ar1_rho, "variance_inflation": self.variance_inflation,
            "warnings": list(self.warnings), "success": self.success, "nfev": self.nfev,
            "start": self.start,
        }


def known_parameters(known: Mapping[str, float], wheel: Wheel) -> dict[str, float]:
    """SI values to hold fixed in the fit from parameters known in the soil table's units.

    k_c and k_phi come together: one wheel width only sees K = k_c/b + k_phi."""
    bad = [p for p in known if p not in KNOWN_UNITS]
    if bad:
        raise UsageError(f"cannot take {', '.join(bad)} as known; choose from "
                         + ", ".join(f"{p} ({u})" for p, (u, _) in KNOWN_UNITS.items()))
    if ("k_c" in known) != ("k_phi" in known):
        raise UsageError("k_c and k_phi must be given together (the fit uses K = k_c/b + k_phi)")
    si = {p: float(v) * KNOWN_UNITS[p][1] for p, v in known.items()}
    out = {p: v for p, v in si.items() if p not in ("k_c", "k_phi")}
    if "k_c" in si:
        out["K"] = si["k_c"] / wheel.width + si["k_phi"]
    for p, v in out.items():
        lo, hi = FIT_BOUNDS[p]
        u = _to_fit(p, v) if v > 0 or p not in ("k", "K") else -np.inf
        if not (np.isfinite(v) and lo <= u <= hi):
            shown = f"K = k_c/b + k_phi = {v:.4g} N/m^(n+2)" if p == "K" else f"{p} = {v:g}"
            raise UsageError(f"known {shown} is outside the fit's range "
                             f"[{_report(p, _from_fit(p, lo))}, {_report(p, _from_fit(p, hi))}]")
    return out


def _lag1(x: np.ndarray, groups: np.ndarray) -> float:
    """Lag-1 autocorrelation pooled over contiguous groups (runs, outputs)."""
    num = den = 0.0
    for g in np.unique(groups):
        e = x[groups == g]
        e = e - e.mean()
        if e.size > 2:
            num += float(e[1:] @ e[:-1])
            den += float(e @ e)
    return num / den if den > 0 else 0.0


def estimate_wong_reece(W: np.ndarray, T: np.ndarray, theta1: np.ndarray, slip: np.ndarray,
                        wheel: Wheel, dp: Optional[np.ndarray] = None, *,
                        fit: Optional[Sequence[str]] = None, fixed: Optional[dict[str, float]] = None,
                        start: Optional[dict[str, float]] = None, groups: Optional[np.ndarray] = None,
                        nodes: int = 8, max_nfev: int = 100) -> WongReeceEstimate:
    """Fit the Wong–Reece parameters to per-sample W, T (and DP) at measured theta1, slip.

    ``fit`` names the free parameters (default: those of PARAMS not in ``fixed``); ``fixed``
    gives SI values for the others (defaults k = 0.025 m, c1 = 0.4, c2 = 0.15 when neither
    fitted nor given). ``known_parameters`` turns user knowledge into ``fixed``."""
    # Small dense problems (a 7000 x 7 SVD per iteration) run 10-60x slower when OpenBLAS
    # spreads them over threads on a busy machine; one thread is always fastest here.
    with single_thread():
        return _estimate_wong_reece(W, T, theta1, slip, wheel, dp, fit=fit, fixed=fixed,
                                    start=start, groups=groups, nodes=nodes, max_nfev=max_nfev)


def _estimate_wong_reece(W: np.ndarray, T: np.ndarray, theta1: np.ndarray, slip: np.ndarray,
                         wheel: Wheel, dp: Optional[np.ndarray], *, fit: Optional[Sequence[str]],
                         fixed: Optional[dict[str, float]], start: Optional[dict[str, float]],
                         groups: Optional[np.ndarray], nodes: int, max_nfev: int) -> WongReeceEstimate:
    """The fit behind ``estimate_wong_reece``: stage A (measured theta1 as input, residuals in
    W, T, DP on a subsample), stage B (load-balanced: theta1 from the W balance, sinkage an
    output; refitted once when the noise scales move), then the AR(1)-inflated covariance.

    Long because the stages are closures over the same data, parameter mapping and scales
    (``params_of``, ``pred_b``, ``resid``), read top to bottom in the order the fit runs;
    start values, covariance and warnings are their own functions."""
    W, T, th1, i = (np.asarray(a, dtype=np.float64) for a in (W, T, theta1, slip))
    use_dp = dp is not None and np.all(np.isfinite(dp))
    DP = np.asarray(dp, dtype=np.float64) if use_dp else None
    n_s = W.size
    if n_s < 10:
        raise NotEnoughDataError(f"Wong-Reece estimator needs >= 10 valid samples, got {n_s}")
    free = tuple(fit) if fit is not None else tuple(p for p in PARAMS if p not in (fixed or {}))
    bad = [p for p in free if p not in PARAMS]
    if bad:
        raise UsageError(f"unknown Wong-Reece parameter(s) {', '.join(bad)}; known: {', '.join(PARAMS)}")
    groups = np.zeros(n_s, dtype=int) if groups is None else np.unique(groups, return_inverse=True)[1]

    base = _start_values(W, T, th1, i, wheel, free, fixed, start, nodes)

    lo = np.array([FIT_BOUNDS[p][0] for p in free])
    hi = np.array([FIT_BOUNDS[p][1] for p in free])
    x0 = np.clip(np.array([_to_fit(p, base[p]) for p in free]), lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))

    def params_of(x: np.ndarray) -> dict[str, float]:
        d = dict(base)
        for p, u in zip(free, x):
            d[p] = float(_from_fit(p, u))
        return d

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = params_of(x)
        return wheel_forces(th1, i, _soil(d), wheel, d["c1"], d["c2"], nodes=nodes)

    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(a * a)))

    # Stage A: measured theta1 as input, residuals in W, T, DP (cheap; only a start, so on at
    # most STAGE_A_SAMPLES evenly spread samples).
    sub = np.unique(np.linspace(0, n_s - 1, min(n_s, STAGE_A_SAMPLES)).round().astype(int))
    outs_a = ("W", "T", "DP") if use_dp else ("W", "T")
    meas_a = {"W": W[sub], "T": T[sub], "DP": DP[sub] if use_dp else None}
    scales_a = {o: max(0.02 * rms(meas_a[o]), 1e-9) for o in outs_a}

    def resid_a(x: np.ndarray) -> np.ndarray:
        d = params_of(x)
        w, t, dd = wheel_forces(th1[sub], i[sub], _soil(d), wheel, d["c1"], d["c2"], nodes=nodes)
        pred = {"W": w, "T": t, "DP": dd}
        return np.concatenate([(pred[o] - meas_a[o]) / scales_a[o] for o in outs_a])

    sol = least_squares(resid_a, x0, bounds=(lo, hi), x_scale="jac", method="trf",
                        max_nfev=max_nfev, ftol=1e-6, xtol=1e-6)
    nfev = int(sol.nfev)

    # Stage B: load-balanced. W is the accurate input; theta1 follows from the W balance and
    # the sinkage becomes an output, so sinkage noise no longer enters T and DP predictions
    # (at low sinkage it is the largest error source). theta1 comes from two chord-Newton
    # steps in ln theta1 from the measured value, with each sample's slope d lnW / d ln theta1
    # taken once at the stage-A solution.
    z_meas = wheel.radius * (1.0 - np.cos(th1))
    model = WongReeceModel(wheel, nodes=nodes)
    slope = model.balance_slope(params_of(sol.x), th1, i)

    def predict_balanced(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        b = model.balanced(params_of(x), th1, i, W, slope)
        return b.z, b.T, b.DP, b.W

    outputs = ("z", "T", "DP") if use_dp else ("z", "T")
    meas = {"z": z_meas, "T": T, "DP": DP}

    def pred_b(x: np.ndarray) -> dict[str, np.ndarray]:
        zb, tb, db, _ = predict_balanced(x)
        return {"z": zb, "T": tb, "DP": db}

    p0 = pred_b(sol.x)
    scales = {o: max(rms(p0[o] - meas[o]), 1e-6 * max(rms(meas[o]), 1e-12)) for o in outputs}

    def resid(x: np.ndarray) -> np.ndarray:
        pred = pred_b(x)
        return np.concatenate([(pred[o] - meas[o]) / scales[o] for o in outputs])

    def jac(x: np.ndarray) -> np.ndarray:
        # Analytic (implicit differentiation of the load balance): finite differences re-solved
        # the balance once per parameter, most of the estimator's time on 10 000 samples. They
        # remain where the chord steps converge too little for the implicit derivative.
        _, d = model.balanced_jacobian(params_of(x), th1, i, W, slope)
        if d is None:
            f0 = resid(x)
            out = np.empty((f0.size, x.size))
            for k in range(x.size):
                h = 1.5e-8 * max(1.0, abs(x[k]))
                xp = x.copy()
                xp[k] = x[k] + h if x[k] + h <= hi[k] else x[k] - h
                out[:, k] = (resid(xp) - f0) / (xp[k] - x[k])
            return out
        chain = [_dfrom_fit(p, u) for p, u in zip(free, x)]
        return np.vstack([np.column_stack([d[o][p] * g for p, g in zip(free, chain)]) / scales[o]
                          for o in outputs])

    sol = least_squares(resid, sol.x, jac=jac, bounds=(lo, hi), x_scale="jac", method="trf",
                        max_nfev=max_nfev, ftol=1e-6, xtol=1e-6)
    nfev += int(sol.nfev)
    p1 = pred_b(sol.x)
    new_scales = {o: max(rms(p1[o] - meas[o]), 1e-6 * max(rms(meas[o]), 1e-12)) for o in outputs}
    if any(abs(new_scales[o] / scales[o] - 1) > 0.2 for o in outputs):
        scales = new_scales
        sol = least_squares(resid, sol.x, jac=jac, bounds=(lo, hi), x_scale="jac", method="trf",
                            max_nfev=max_nfev, ftol=1e-6, xtol=1e-6)
        nfev += int(sol.nfev)

    x = sol.x
    r = sol.fun
    J = sol.jac
    n_res, n_p = J.shape
    zb, tb, db, wb = predict_balanced(x)
    pred = {"z": zb, "T": tb, "DP": db}
    rmse = {o: rms(pred[o] - meas[o]) for o in outputs}
    rmse["W_balance"] = rms(wb - W)
    gid = np.concatenate([groups + k * (groups.max() + 1) for k in range(len(outputs))])
    rho = float(np.clip(_lag1(r, gid), 0.0, 0.98))
    inflation = (1 + rho) / (1 - rho)
    s2 = float(r @ r) / max(n_res - n_p, 1)
    cov, cond = _covariance(J, s2, inflation)
    sd_fit = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd_fit, sd_fit)
    values = params_of(x)
    ci: dict[str, tuple[float, float]] = {}
    stderr: dict[str, float] = {}
    for k, p in enumerate(free):
        lo_u, hi_u = x[k] - Z95 * sd_fit[k], x[k] + Z95 * sd_fit[k]
        a, b = float(_from_fit(p, lo_u)), float(_from_fit(p, hi_u))
        ci[p] = (min(a, b), max(a, b))
        deriv = {"c": 1e3, "phi": np.pi / 180, "k": values["k"], "K": values["K"]}.get(p, 1.0)
        stderr[p] = float(abs(deriv) * sd_fit[k])
    for p in PARAMS:
        if p not in free:
            ci[p] = (values[p], values[p])
    correlation = {p: {q: float(corr[a, b]) for b, q in enumerate(free)} for a, p in enumerate(free)}

    warnings = _fit_warnings(free, x, lo, hi, corr, values, stderr, cond, use_dp)
    return WongReeceEstimate(params=values, ci=ci, stderr=stderr, correlation=correlation,
                             fitted=free, outputs=outputs, rmse=rmse, noise_scale=scales,
                             n_samples=n_s, condition_number=cond, ar1_rho=rho,
                             variance_inflation=inflation, warnings=warnings,
                             success=bool(sol.success), nfev=nfev,
                             start={p: float(base[p]) for p in PARAMS}, balance_slope=slope)


def _start_values(W: np.ndarray, T: np.ndarray, th1: np.ndarray, i: np.ndarray, wheel: Wheel,
                  free: tuple[str, ...], fixed: Optional[dict[str, float]],
                  start: Optional[dict[str, float]], nodes: int) -> dict[str, float]:
    """Start (and fixed) values of every parameter: c and phi from the linearized estimator
    (biased but the right size), the pressure-sinkage modulus from the load balance, the rest
    typical values; ``start`` and ``fixed`` override."""
    base = {"k": 0.025, "n": 1.0, "c1": 0.4, "c2": 0.15}
    try:
        lin = estimate_linearized(W, T, th1, i, wheel.radius, wheel.width, shear_k=0.025)
        base["c"] = float(np.clip(lin.c, 100.0, 50e3))
        base["phi"] = float(np.clip(lin.phi, np.radians(5), np.radians(50)))
    except Exception:  # noqa: BLE001 - a start value only; fall back to typical soil values
        base["c"], base["phi"] = 1e3, np.radians(30)
    base["K"] = 1e6
    base.update(start or {})
    base.update(fixed or {})
    fit_k_start = "K" not in (start or {}) and "K" not in (fixed or {})
    if fit_k_start:
        w0, _, _ = wheel_forces(th1, i, _soil(base), wheel, base["c1"], base["c2"], nodes=nodes)
        ratio = np.median(W / np.maximum(w0, 1e-9))
        base["K"] = float(np.clip(base["K"] * ratio, 1e4, 1e9))
    if "n" in free and "n" not in (start or {}):
        # W ~ K theta1^(2n+1) roughly: the slope of ln W on ln theta1 starts n.
        slope = np.polyfit(np.log(th1), np.log(W), 1)[0]
        base["n"] = float(np.clip((slope - 1.0) / 2.0, 0.1, 1.9))
        if fit_k_start:
            w0, _, _ = wheel_forces(th1, i, _soil(base), wheel, base["c1"], base["c2"], nodes=nodes)
            base["K"] = float(np.clip(base["K"] * np.median(W / np.maximum(w0, 1e-9)), 1e4, 1e9))
    return base


def _covariance(J: np.ndarray, s2: float, inflation: float) -> tuple[np.ndarray, float]:
    """Parameter covariance (fit units) from the Jacobian of the scaled residuals, times the
    residual variance ``s2`` and the AR(1) ``inflation``, and the condition number of the
    column-normalised Jacobian."""
    n_p = J.shape[1]
    col = np.sqrt(np.sum(J * J, axis=0))
    col[col == 0] = 1.0
    Js = J / col
    cond = float(np.linalg.cond(Js))
    try:
        cov_s = np.linalg.pinv(Js.T @ Js)
        cov = cov_s / np.outer(col, col) * s2 * inflation
    except np.linalg.LinAlgError:
        cov = np.full((n_p, n_p), np.nan)
    return cov, cond


def _fit_warnings(free: tuple[str, ...], x: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  corr: np.ndarray, values: dict[str, float], stderr: dict[str, float],
                  cond: float, use_dp: bool) -> list[str]:
    """What the user should know about a fit: parameters that trade off or sit at a bound,
    c1/c2 without drawbar pull, a poorly determined c, an ill-conditioned problem."""
    warnings: list[str] = []
    for a, p in enumerate(free):
        for b in range(a + 1, len(free)):
            if np.isfinite(corr[a, b]) and abs(corr[a, b]) > 0.995:
                warnings.append(f"{p} and {free[b]} trade off (correlation {corr[a, b]:+.2f}): "
                                "the data barely separate them")
        span = hi[a] - lo[a]
        if x[a] - lo[a] < 1e-3 * span or hi[a] - x[a] < 1e-3 * span:
            warnings.append(f"{p} is at its bound ({_report(p, values[p])}): an effect the model "
                            "lacks, or a parameter the data do not identify")
    if not use_dp and any(p in free for p in ("c1", "c2")):
        warnings.append("no drawbar_pull: c1, c2 fitted from W and T only are poorly identified "
                        "(DP predictions from this fit are unreliable)")
    rel = stderr.get("c", 0.0) / max(values["c"], 1.0)
    if "c" in free and rel > 0.5:
        warnings.append(f"c is poorly determined (stderr {stderr['c'] / 1e3:.2g} kPa): "
                        "vary slip and load more")
    if cond > 1e6:
        warnings.append(f"ill-conditioned fit (condition number {cond:.3g})")
    return warnings


def _dfrom_fit(name: str, u: float) -> float:
    """d (SI value) / d (fit coordinate) of model.from_fit."""
    return {"c": 1e3, "phi": np.pi / 180}.get(name, float(np.exp(u)) if name in ("k", "K") else 1.0)


def _report(name: str, v: float) -> str:
    if name == "c":
        return f"{v / 1e3:.3g} kPa"
    if name == "phi":
        return f"{np.degrees(v):.3g} deg"
    return f"{v:.3g}"


def _soil(d: dict[str, float]) -> dict[str, float]:
    return {"n": d["n"], "K": d["K"], "c": d["c"], "phi": d["phi"], "k": d["k"]}
