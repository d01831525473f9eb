"""Compiled (numba) loops of the Wong–Reece contact-sum quadrature (wong_reece._sums_flat).

The quadrature is split in two compiled passes with numpy's own power and expm1 in between,
because that split measured fastest: numpy's float64 exp, expm1 and power are SIMD loops in
this numpy (1.1, 1.8 and 4.6 ns per value) while numba calls the scalar libm for them (a
kernel fusing everything into one loop took 5.1 ms per 10 000 samples at 8 nodes, against 2.5
ms for the split and 10.9 ms for the numpy version). Neither numpy nor numba vectorise float64
sin and cos here (12 ns per value in numpy), so ``node_geometry`` evaluates them as Taylor
polynomials, a loop of multiply-adds the compiler vectorises, on angles within
+-POLY_RANGE rad, where the truncation error is below 2e-18 (the libm is used for a sample
with an angle outside it).

``cache=True`` keeps the compiled code next to this file (or in numba's user cache when that
is not writable), so only the first process compiles (4.0 s of CPU measured, once; 0.3 s to load afterwards). This module is
imported by wong_reece on first use of the model, never at CLI start-up.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Largest |angle| [rad] the polynomials stand for: the 22nd-order Taylor remainder of cos and
# the 23rd of sin at 1.6 rad are 1.3e-19 and 1.9e-18, below one ulp of the values.
POLY_RANGE = 1.6


# Taylor coefficients, highest order first: sin a = a + a a^2 sum_k _SIN[k] (a^2)^(9-k) (orders
# 3..21), cos a = sum_k _COS[k] (a^2)^(11-k) (orders 0..22). Module constants (immutable tuples).
_SIN = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(10, 0, -1))
_COS = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(11, -1, -1))


@njit(cache=True, inline="always")
def _sin_cos(a: float) -> tuple[float, float]:
    """sin a and cos a by their Taylor series to a^21 and a^22 (|a| <= POLY_RANGE), Horner in a^2."""
    a2 = a * a
    s = 0.0
    for coef in _SIN:
        s = coef + a2 * s
    c = 0.0
    for coef in _COS:
        c = coef + a2 * c
    return a + a * a2 * s, c


@njit(cache=True)
def node_geometry(th1: np.ndarray, i: np.ndarray, th2: np.ndarray, rs: np.ndarray,
                  kk: np.ndarray, c1: np.ndarray, c2: np.ndarray, r: float, x: np.ndarray,
                  w: np.ndarray, sin_t: np.ndarray, cos_t: np.ndarray, wt: np.ndarray,
                  base: np.ndarray, arg: np.ndarray) -> None:
    """Per sample s and node j (rear nodes 0..m-1 on [theta2, theta_m], front m..2m-1 on
    [theta_m, theta1]; x, w the rule on [0, 1]) fill, in place:
    sin_t, cos_t = sin th, cos th; wt = the node's weight times its interval;
    base[s, j] = max(cos th_front_j - cos theta1, 0) (the stress shape is base^n, front only:
    the rear stress angle is the front node of the mirrored x);
    arg = -j/k, j = r_s (theta1 - th) - r (1 - i)(sin theta1 - sin th) (E = -expm1(arg)).
    All output arrays C-contiguous."""
    m = x.size
    widest = 0.0
    for s in range(th1.size):            # nodes (held in arg for now) and weights
        t1, t2 = th1[s], th2[s]
        tm = min(max((c1[s] + c2[s] * i[s]) * t1, t2), t1)
        dr, df = tm - t2, t1 - tm
        for j in range(m):
            wt[s, j] = dr * w[j]
            wt[s, m + j] = df * w[j]
            arg[s, j] = t2 + dr * x[j]
            arg[s, m + j] = tm + df * x[j]
        widest = max(widest, abs(t1), abs(t2))
    # one flat loop over the block's nodes: the shape the compiler vectorises
    th, sf, cf = arg.reshape(-1), sin_t.reshape(-1), cos_t.reshape(-1)
    if widest <= POLY_RANGE:
        for t in range(th.size):
            sf[t], cf[t] = _sin_cos(th[t])
    else:
        for t in range(th.size):
            sf[t], cf[t] = math.sin(th[t]), math.cos(th[t])
    for s in range(th1.size):
        t1 = th1[s]
        st1, ct1 = _sin_cos(t1) if abs(t1) <= POLY_RANGE else (math.sin(t1), math.cos(t1))
        for j in range(m):
            base[s, j] = max(cos_t[s, m + j] - ct1, 0.0)
        rsk, ri, ik = rs[s], r * (1.0 - i[s]), -1.0 / kk[s]
        for j in range(2 * m):
            arg[s, j] = (rsk * (t1 - arg[s, j]) - ri * (st1 - sin_t[s, j])) * ik


@njit(cache=True)
def weighted_sums(sin_t: np.ndarray, cos_t: np.ndarray, wt: np.ndarray, shape: np.ndarray,
                  em1: np.ndarray, load_only: bool, out: np.ndarray) -> None:
    """The contact sums from node_geometry's arrays once ``shape`` = base^n (front nodes) and
    ``em1`` = expm1(arg) = -E: out rows s_cos, s_sin, e_sin, es_sin, e_cos, es_cos, e, es
    (wong_reece.ContactSums), or only s_cos, e_sin, es_sin when ``load_only``."""
    m = shape.shape[1]
    for s in range(sin_t.shape[0]):
        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
        for j in range(2 * m):
            sh = shape[s, m - 1 - j] if j < m else shape[s, j - m]
            g = wt[s, j]
            sw = g * sh
            e = -em1[s, j]
            ew = g * e
            sew = sw * e
            sn, cs = sin_t[s, j], cos_t[s, j]
            a0 += sw * cs
            a2 += ew * sn
            a3 += sew * sn
            if not load_only:
                a1 += sw * sn
                a4 += ew * cs
                a5 += sew * cs
                a6 += ew
                a7 += sew
        if load_only:
            out[0, s], out[1, s], out[2, s] = a0, a2, a3
        else:
            out[0, s], out[1, s], out[2, s], out[3, s] = a0, a1, a2, a3
            out[4, s], out[5, s], out[6, s], out[7, s] = a4, a5, a6, a7


@njit(cache=True, inline="always")
def _moves(dP: float, dQ: float, dR: float, P: float, Q: float, R: float, cs: float, sn: float,
           dC: float, dSn: float) -> tuple[float, ...]:
    """One node's share of the derivatives of the eight sums (order of wong_reece.ContactSums)
    when P = w s, Q = w E, R = w s E move by dP, dQ, dR and cos th, sin th by dC, dSn."""
    return (dP * cs + P * dC, dP * sn + P * dSn, dQ * sn + Q * dSn, dR * sn + R * dSn,
            dQ * cs + Q * dC, dR * cs + R * dC, dQ, dR)


@njit(cache=True, inline="always")
def _add(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    """Eight running sums plus eight shares, each in the order the sums were always added."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5],
            a[6] + b[6], a[7] + b[7])


@njit(cache=True, inline="always")
def _node(dth: float, dg: float, da: float, d1: float, g: float, sn: float, cs: float,
          sh: float, dsh: float, sin_a: float, e: float, e_x: float, P: float, Q: float,
          R: float, st1: float, ct1: float, rsk: float, ri: float,
          k: float) -> tuple[float, ...]:
    """A node's share in a direction that moves the entry angle by d1, the node by dth, its
    weight by dg and its stress angle by da (the node's g, sn, ... as in sum_derivatives;
    scalars, not a tuple: a 16-tuple argument measured 15 % slower)."""
    dS = dsh * (d1 * st1 - sin_a * da)
    dj = rsk * (d1 - dth) - ri * (d1 * ct1 - cs * dth)
    dE = e_x * dj / k
    dP = dg * sh + g * dS
    return _moves(dP, dg * e + g * dE, dP * e + P * dE, P, Q, R, cs, sn, -sn * dth, cs * dth)


@njit(cache=True)
def sum_derivatives(sin_t: np.ndarray, cos_t: np.ndarray, wt: np.ndarray, shape: np.ndarray,
                    base: np.ndarray, logb: np.ndarray, arg: np.ndarray, ex: np.ndarray,
                    th1: np.ndarray, i: np.ndarray, rs: np.ndarray, kk: np.ndarray,
                    n: np.ndarray, r: float, x: np.ndarray, w: np.ndarray,
                    out: np.ndarray) -> None:
    """d sums / d (theta1 at fixed theta_m, theta_m, n, k) into out (4, 8, samples), from
    node_geometry's arrays (arg = -j/k) once shape = base^n, logb = ln base (0 where base is
    0) and ex = exp(arg) (jacobian._dsums_flat has the formulas). Per node, with x its
    place on [0, 1]: the rear stress angle a = theta1 - x (theta1 - theta_m) is the front node
    of the mirrored x, so its sine, shape and logarithm are the mirrored front's.
    Directions theta1 / theta_m: rear node dth 0 / x, dg 0 / w, da 1 - x / x; front node
    dth x / 1 - x, dg w / -w, da x / 1 - x.

    The 32 running sums of a sample are four tuples of eight, held in registers: with a heap
    array of 32 they were loaded and stored at every node (2.03 against 1.70 ms per 2048
    samples at 8 nodes, one thread at load 4, best of 8 alternating runs; the same additions in
    the same order, so the same results to the bit: 30 random blocks compared)."""
    m = x.size
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for s in range(th1.size):
        a_t1, a_tm, a_n, a_k = zero, zero, zero, zero
        t1, ns, k = th1[s], n[s], kk[s]
        st1, ct1 = _sin_cos(t1) if abs(t1) <= POLY_RANGE else (math.sin(t1), math.cos(t1))
        rsk, ri = rs[s], r * (1.0 - i[s])
        for j in range(2 * m):
            rear = j < m
            f = m - 1 - j if rear else j - m           # front node holding the stress angle
            xj = x[j] if rear else x[j - m]
            wj = w[j] if rear else w[j - m]
            g, sn, cs = wt[s, j], sin_t[s, j], cos_t[s, j]
            sh, bs = shape[s, f], base[s, f]
            dsh = ns * sh / bs if bs > 0.0 else 0.0      # d shape / d (cos a - cos theta1)
            e_x = ex[s, j]
            e = 1.0 - e_x
            P = g * sh
            Q = g * e
            R = P * e
            sa = sin_t[s, m + f]
            if rear:
                a_t1 = _add(a_t1, _node(0.0, 0.0, 1.0 - xj, 1.0, g, sn, cs, sh, dsh, sa, e, e_x,
                                        P, Q, R, st1, ct1, rsk, ri, k))
                a_tm = _add(a_tm, _node(xj, wj, xj, 0.0, g, sn, cs, sh, dsh, sa, e, e_x, P, Q, R,
                                        st1, ct1, rsk, ri, k))
            else:
                a_t1 = _add(a_t1, _node(xj, wj, xj, 1.0, g, sn, cs, sh, dsh, sa, e, e_x, P, Q, R,
                                        st1, ct1, rsk, ri, k))
                a_tm = _add(a_tm, _node(1.0 - xj, -wj, 1.0 - xj, 0.0, g, sn, cs, sh, dsh, sa, e,
                                        e_x, P, Q, R, st1, ct1, rsk, ri, k))
            dP = P * logb[s, f]                            # n: only the shape moves
            a_n = _add(a_n, _moves(dP, 0.0, dP * e, P, Q, R, cs, sn, 0.0, 0.0))
            dQ = g * (e_x * arg[s, j] / k)                 # k: only E moves, dE = -e^(-j/k) j/k^2
            a_k = _add(a_k, _moves(0.0, dQ, sh * dQ, P, Q, R, cs, sn, 0.0, 0.0))
        for v in range(8):
            out[0, v, s] = a_t1[v]
            out[1, v, s] = a_tm[v]
            out[2, v, s] = a_n[v]
            out[3, v, s] = a_k[v]
