"""Analytic derivatives of the Wong–Reece contact sums and of the load-balanced outputs.

The contact sums (wong_reece.ContactSums) are Gauss–Legendre sums over nodes placed on
[theta2, theta_m] and [theta_m, theta1]; their derivatives with respect to the entry angle
theta1 (theta_m held), theta_m, the exponent n and the shear modulus k are the same sums of the
differentiated integrand plus the moving nodes and weights (the quadrature rule itself is
differentiated, so the result is the exact derivative of the discrete model the estimator
fits, not of the continuous integral). Per node, with x the node on [0, 1] of either side:

    rear  th = theta2 + (theta_m - theta2) x,  stress angle a = theta1 - x (theta1 - theta_m)
    front th = theta_m + (theta1 - theta_m) x, stress angle a = th
    s = (cos a - cos theta1)^n,  E = 1 - exp(-j/k),
    j = r_s (theta1 - th) - r (1 - i)(sin theta1 - sin th)

W, T and DP are linear in the modulus M = K r^n, in c and in M tan phi given the sums
(wong_reece.forces_from_sums), so their partials in K, c and phi need no quadrature.

The load balance W(theta1, p) = W_meas is differentiated implicitly at the balanced entry
angle: d theta1/dp = -(dW/dp)/(dW/d theta1). WongReeceModel.balanced reaches the balance by
two chord-Newton steps, so this is the derivative of the exactly balanced model; the two
differ by about the steps' contraction factor squared, (1 - s/s_chord)^2 with s the true
d ln W / d ln theta1 and s_chord the steps' fixed slope (0.3 % on a typical testbed fit).
Far from the start's parameters the chord converges badly (a slip-sinkage log fitted with
phi on its bound: factor 0.26, ln W still 0.23 off) and the callers differentiate by finite
differences instead (WongReeceModel.balanced_jacobian returns no derivatives).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .wong_reece import ContactSums, _gauss, contact_sums

# Samples per block of the derivative pass (its node arrays stay in cache).
CHUNK = 2048
SUMS = ("s_cos", "s_sin", "e_sin", "es_sin", "e_cos", "es_cos", "e", "es")
DIRECTIONS = ("theta1", "theta_m", "n", "k")


def _dsums_flat(th1: np.ndarray, i: np.ndarray, th2: np.ndarray, rs: np.ndarray, n: np.ndarray,
                kk: np.ndarray, c1: np.ndarray, c2: np.ndarray, r: float, nodes: int) -> np.ndarray:
    """(4 directions, 8 sums, samples): d sums / d (theta1 at fixed theta_m, theta_m, n, k).

    Per node, with dth, dg, da the node's, its weight's and its stress angle's derivative in
    the direction and d1 = d theta1 (1 for theta1, 0 for theta_m):
    d s = n s / (cos a - cos theta1) (d1 sin theta1 - sin a da), d j = r_s (d1 - dth) -
    r (1 - i)(d1 cos theta1 - cos th dth), d E = e^(-j/k) dj / k; each sum X cos th (X sin th)
    moves by dX cos th - X sin th dth (dX sin th + X cos th dth). In n only s moves (d s = s ln
    (cos a - cos theta1)), in k only E (d E = -e^(-j/k) j / k^2). The node loop is compiled
    (kernels.sum_derivatives); the power, logarithm and exponential are numpy's SIMD loops.
    Arguments: C-contiguous float64 arrays (theta_m = clip((c1 + c2 i) theta1, theta2, theta1))."""
    from . import kernels

    x, w = _gauss(nodes)
    m, s = x.size, th1.size
    sin_t, cos_t, wt, arg = (np.empty((s, 2 * m)) for _ in range(4))
    base = np.empty((s, m))
    kernels.node_geometry(th1, i, th2, rs, kk, c1, c2, r, x, w, sin_t, cos_t, wt, base, arg)
    pos = base > 0     # a node without stress (or with a NaN base) adds nothing, as before
    shape = np.where(pos, np.power(base, n[0] if np.all(n == n[0]) else n[:, None]), 0.0)
    logb = np.log(np.where(pos, base, 1.0))
    ex = np.exp(arg)
    out = np.empty((4, 8, s))
    kernels.sum_derivatives(sin_t, cos_t, wt, shape, base, logb, arg, ex, th1, i, rs, kk, n,
                            r, x, w, out)
    return out


def contact_sum_derivatives(theta1: Any, slip: Any, radius: float, c1: float, c2: float,
                            n: float, k: float, *, shear_radius: Any = None, theta2: float = 0.0,
                            nodes: int = 8) -> tuple[dict[str, dict[str, np.ndarray]], np.ndarray]:
    """{direction: {sum name: d sum}} for directions theta1 (theta_m held), theta_m, n, k, and
    theta_m = clip((c1 + c2 i) theta1, theta2, theta1) itself (1-D samples)."""
    th1 = np.array(np.atleast_1d(np.asarray(theta1, dtype=np.float64)))
    size = th1.size

    def flat(a: Any) -> np.ndarray:     # a fresh C-contiguous copy, as contact_sums passes
        return np.array(np.broadcast_to(np.asarray(a, dtype=np.float64), (size,)))

    i = flat(slip)
    rs = flat(radius if shear_radius is None else shear_radius)
    th2, nn, kk, cc1, cc2 = (flat(float(v)) for v in (theta2, n, k, c1, c2))
    thm = np.clip((c1 + c2 * i) * th1, th2, th1)
    out = np.empty((4, 8, size))
    for lo in range(0, size, CHUNK):
        sl = slice(lo, min(lo + CHUNK, size))
        out[:, :, sl] = _dsums_flat(th1[sl], i[sl], th2[sl], rs[sl], nn[sl], kk[sl], cc1[sl],
                                    cc2[sl], float(radius), nodes)
    return {d: dict(zip(SUMS, out[q])) for q, d in enumerate(DIRECTIONS)}, thm


def _force_partials(sm: Any, K: float, c: float, phi: float, f: np.ndarray, rs: np.ndarray,
                    r: float, b: float, n: float) -> dict[str, np.ndarray]:
    """(W, T, DP) as functions of the 8 sums and of M, c, tan phi: value and partials w.r.t.
    each sum (used with the sums' derivatives) and w.r.t. K, c, phi, n through M = K r^n."""
    M = K * r ** n
    tp = np.tan(phi)
    frs = f * rs * b
    W = r * b * M * sm["s_cos"] + frs * (c * sm["e_sin"] + M * tp * sm["es_sin"])
    DP = frs * (c * sm["e_cos"] + M * tp * sm["es_cos"]) - r * b * M * sm["s_sin"]
    T = frs * rs * (c * sm["e"] + M * tp * sm["es"])
    # dF/dM (times dM/dK = r^n, dM/dn = M ln r), dF/dc, dF/dphi
    dWdM = r * b * sm["s_cos"] + frs * tp * sm["es_sin"]
    dDPdM = frs * tp * sm["es_cos"] - r * b * sm["s_sin"]
    dTdM = frs * rs * tp * sm["es"]
    sec2 = 1.0 + tp * tp
    return {
        "W": W, "T": T, "DP": DP,
        "W.M": dWdM, "T.M": dTdM, "DP.M": dDPdM,
        "W.c": frs * sm["e_sin"], "T.c": frs * rs * sm["e"], "DP.c": frs * sm["e_cos"],
        "W.phi": frs * M * sec2 * sm["es_sin"], "T.phi": frs * rs * M * sec2 * sm["es"],
        "DP.phi": frs * M * sec2 * sm["es_cos"], "M": M,
    }


def _force_sum_dot(dsm: dict[str, np.ndarray], K: float, c: float, phi: float, f: np.ndarray,
                   rs: np.ndarray, r: float, b: float, n: float) -> dict[str, np.ndarray]:
    """Directional derivative of (W, T, DP) when the sums move by dsm (forces are linear in
    the sums)."""
    fp = _force_partials(dsm, K, c, phi, f, rs, r, b, n)
    return {o: fp[o] for o in ("W", "T", "DP")}


def balanced_derivatives(sums: ContactSums, theta1: np.ndarray, slip: np.ndarray,
                         p: dict[str, float], shear_scale: Any, shear_radius: Any,
                         nodes: int) -> dict[str, dict[str, np.ndarray]]:
    """{output z/T/DP: {parameter: d output / d parameter}} at the balanced entry angle theta1
    (sums: the contact sums there) for parameters c, phi, k, n, K, c1, c2 (SI), the load held."""
    r, b = sums.radius, sums.width
    size = theta1.size
    f = np.broadcast_to(np.asarray(shear_scale, dtype=np.float64), (size,))
    rs = sums.rs
    K, c, phi, n = float(p["K"]), float(p["c"]), float(p["phi"]), float(p["n"])
    base = {name: getattr(sums, name) for name in SUMS}
    fp = _force_partials(base, K, c, phi, f, rs, r, b, n)
    ds, thm = contact_sum_derivatives(theta1, slip, r, float(p["c1"]), float(p["c2"]), n,
                                      float(p["k"]), shear_radius=shear_radius, nodes=nodes)
    d = {q: _force_sum_dot(ds[q], K, c, phi, f, rs, r, b, n) for q in DIRECTIONS}
    i = np.broadcast_to(np.asarray(slip, dtype=np.float64), (size,))
    free_m = (thm > 0.0) & (thm < theta1)
    ratio = float(p["c1"]) + float(p["c2"]) * i
    dthm_dth1 = np.where(free_m, ratio, np.where(thm >= theta1, 1.0, 0.0))
    outs = ("W", "T", "DP")
    # partials at fixed theta1 of each parameter, then the implicit theta1 response
    partial = {
        "c": {o: fp[f"{o}.c"] for o in outs},
        "phi": {o: fp[f"{o}.phi"] for o in outs},
        "K": {o: fp[f"{o}.M"] * r ** n for o in outs},
        "n": {o: fp[f"{o}.M"] * fp["M"] * np.log(r) + d["n"][o] for o in outs},
        "k": {o: d["k"][o] for o in outs},
        "c1": {o: d["theta_m"][o] * np.where(free_m, theta1, 0.0) for o in outs},
        "c2": {o: d["theta_m"][o] * np.where(free_m, theta1 * i, 0.0) for o in outs},
    }
    dth = {o: d["theta1"][o] + d["theta_m"][o] * dthm_dth1 for o in outs}
    dW_dth = np.where(np.abs(dth["W"]) > 0, dth["W"], np.inf)
    res: dict[str, dict[str, np.ndarray]] = {"z": {}, "T": {}, "DP": {}}
    dz_dth = r * np.sin(theta1)
    for name, part in partial.items():
        dtheta = -part["W"] / dW_dth
        res["z"][name] = dz_dth * dtheta
        res["T"][name] = part["T"] + dth["T"] * dtheta
        res["DP"][name] = part["DP"] + dth["DP"] * dtheta
    # d ln W / d ln theta1 at the balance: how far the chord steps' slope is from it says how
    # well the steps converged (model.WongReeceModel.balanced_jacobian)
    res["balance"] = {"slope": theta1 * dth["W"] / np.maximum(np.abs(fp["W"]), 1e-300)}
    return res


__all__ = ["balanced_derivatives", "contact_sum_derivatives", "contact_sums"]
