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

# Samples per block of the derivative pass (its temporaries stay in cache).
CHUNK = 512
SUMS = ("s_cos", "s_sin", "e_sin", "es_sin", "e_cos", "es_cos", "e", "es")
DIRECTIONS = ("theta1", "theta_m", "n", "k")


def _dsums_flat(th1: np.ndarray, i: np.ndarray, th2: np.ndarray, rs: np.ndarray, n: np.ndarray,
                kk: np.ndarray, thm: np.ndarray, r: float, nodes: int) -> np.ndarray:
    """(4 directions, 8 sums, samples): d sums / d (theta1 at fixed theta_m, theta_m, n, k).

    The rear stress angle theta1 - x (theta1 - theta_m) is the front node of the mirrored x
    (the rule is symmetric), so its cosine, sine and the stress shape come from the front half.
    The node derivatives of theta_m and theta1 are constant vectors over the nodes, so the
    terms where only the nodes move (X d cos th, X d sin th) are matrix products with them."""
    x, w = _gauss(nodes)
    m = x.size
    zero = np.zeros(m)
    front = thm[:, None] + (th1 - thm)[:, None] * x[None, :]
    rear = th2[:, None] + (thm - th2)[:, None] * x[None, :]
    th = np.concatenate([rear, front], axis=1)
    g = np.concatenate([(thm - th2)[:, None] * w[None, :], (th1 - thm)[:, None] * w[None, :]], axis=1)
    C, Sn = np.cos(th), np.sin(th)
    sin_a = np.concatenate([Sn[:, m:][:, ::-1], Sn[:, m:]], axis=1)
    arg_f = np.maximum(C[:, m:] - np.cos(th1)[:, None], 0.0)
    pos_f = arg_f > 0
    safe_f = np.where(pos_f, arg_f, 1.0)
    S_f = np.where(pos_f, safe_f ** (n[0] if np.all(n == n[0]) else n[:, None]), 0.0)
    L_f = np.where(pos_f, np.log(safe_f), 0.0)
    S, safe, L = (np.concatenate([a[:, ::-1], a], axis=1) for a in (S_f, safe_f, L_f))
    dS_darg = n[:, None] * S / safe
    jd = rs[:, None] * (th1[:, None] - th) - r * (1.0 - i)[:, None] * (np.sin(th1)[:, None] - Sn)
    Ex = np.exp(-jd / kk[:, None])
    E = 1.0 - Ex
    P, Q = g * S, g * E
    R = P * E
    # per-direction node derivatives (theta1 at fixed theta_m; theta_m): dth, dg, da, d1
    geo = (
        (np.concatenate([zero, x]), np.concatenate([zero, w]), np.concatenate([1.0 - x, x]), 1.0),
        (np.concatenate([x, 1.0 - x]), np.concatenate([w, -w]), np.concatenate([x, 1.0 - x]), 0.0),
    )
    dth_all = np.stack([geo[0][0], geo[1][0]], axis=1)                  # (2m, 2)
    # sum X dC = -(X sin th) . dth, sum X dSn = (X cos th) . dth, for X = P, Q, R
    moved = np.stack([P * Sn, P * C, Q * Sn, Q * C, R * Sn, R * C]) @ dth_all   # (6, s, 2)
    node = {"PdC": -moved[0], "PdSn": moved[1], "QdSn": moved[3], "QdC": -moved[2],
            "RdSn": moved[5], "RdC": -moved[4]}
    out = np.empty((4, 8, th1.size))
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
    ones = np.ones(2 * m)           # row sums by BLAS: half the time of .sum(axis=1)
    sin1, cos1 = np.sin(th1)[:, None], np.cos(th1)[:, None]
    ri = r * (1.0 - i)[:, None]
    for q, (dth, dg, da, d1) in enumerate(geo):
        dth2 = dth[None, :]
        dS = dS_darg * (d1 * sin1 - sin_a * da[None, :])
        dj = rs[:, None] * (d1 - dth2) - ri * (d1 * cos1 - C * dth2)
        dE = Ex * dj / kk[:, None]
        dP = dg[None, :] * S + g * dS
        dQ = dg[None, :] * E + g * dE
        dR = dP * E + P * dE
        out[q] = [dot(dP, C) + node["PdC"][:, q], dot(dP, Sn) + node["PdSn"][:, q],
                  dot(dQ, Sn) + node["QdSn"][:, q], dot(dR, Sn) + node["RdSn"][:, q],
                  dot(dQ, C) + node["QdC"][:, q], dot(dR, C) + node["RdC"][:, q],
                  dQ @ ones, dR @ ones]
    # n: only s moves; k: only E moves
    dP = P * L
    dR = dP * E
    out[2] = [dot(dP, C), dot(dP, Sn), np.zeros(th1.size), dot(dR, Sn), np.zeros(th1.size),
              dot(dR, C), np.zeros(th1.size), dR @ ones]
    dQ = g * (-Ex * jd / (kk * kk)[:, None])
    dR = S * dQ
    out[3] = [np.zeros(th1.size), np.zeros(th1.size), dot(dQ, Sn), dot(dR, Sn), dot(dQ, C),
              dot(dR, C), dQ @ ones, dR @ ones]
    return out


def contact_sum_derivatives(theta1: Any, slip: Any, radius: float, c1: float, c2: float,
                            n: float, k: float, *, shear_radius: Any = None, theta2: float = 0.0,
                            nodes: int = 8) -> tuple[dict[str, dict[str, np.ndarray]], np.ndarray]:
    """{direction: {sum name: d sum}} for directions theta1 (theta_m held), theta_m, n, k, and
    theta_m = clip((c1 + c2 i) theta1, theta2, theta1) itself (1-D samples)."""
    th1 = np.atleast_1d(np.asarray(theta1, dtype=np.float64))
    size = th1.size
    i = np.broadcast_to(np.asarray(slip, dtype=np.float64), (size,))
    rs = np.broadcast_to(np.asarray(radius if shear_radius is None else shear_radius,
                                    dtype=np.float64), (size,))
    th2 = np.full(size, float(theta2))
    nn, kk = np.full(size, float(n)), np.full(size, float(k))
    thm = np.clip((c1 + c2 * i) * th1, th2, th1)
    out = np.empty((4, 8, size))
    for lo in range(0, size, CHUNK):
        sl = slice(lo, min(lo + CHUNK, size))
        out[:, :, sl] = _dsums_flat(th1[sl], i[sl], th2[sl], rs[sl], nn[sl], kk[sl], thm[sl],
                                    float(radius), nodes)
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
