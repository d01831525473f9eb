"""The speed paths of the soil model give the same numbers as the plain ones.

The contact-sum kernel (wong_reece._sums_flat, compiled node loops in kernels.py with
polynomial sine and cosine) works in place in a workspace over blocks of samples and takes the
rear stress from the mirrored front nodes; here it is checked against the Gauss-Legendre sums
written out node by node with the libm, over the issue's soil family, across block boundaries
and past the polynomials' range, and at a high order against the integrals by adaptive
quadrature (scipy.quad). The evaluation cache of WongReeceModel must hand back exactly what a fresh model
computes, never a neighbour's result, and read-only arrays.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

from terrainctl.terramechanics import wong_reece as wr
from terrainctl.terramechanics.model import EvaluationCache, WongReeceModel
from terrainctl.terramechanics.soils import Wheel

WHEEL = Wheel(0.1, 0.1)
SUMS = ("s_cos", "s_sin", "e_sin", "es_sin", "e_cos", "es_cos", "e", "es")


def _plain_sums(th1: float, i: float, c1: float, c2: float, n: float, k: float,
                rs: float, r: float, nodes: int) -> dict[str, float]:
    """The eight sums of one sample, node by node, with the rear stress angle mapped directly."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    x, w = (x + 1) / 2, w / 2
    thm = min(max((c1 + c2 * i) * th1, 0.0), th1)
    out = dict.fromkeys(SUMS, 0.0)
    for lo, hi, rear in ((0.0, thm, True), (thm, th1, False)):
        for xj, wj in zip(x, w):
            th = lo + (hi - lo) * xj
            a = th1 - xj * (th1 - thm) if rear else th
            s = max(math.cos(a) - math.cos(th1), 0.0) ** n
            j = rs * (th1 - th) - r * (1 - i) * (math.sin(th1) - math.sin(th))
            e = 1 - math.exp(-j / k)
            g = (hi - lo) * wj
            out["s_cos"] += g * s * math.cos(th)
            out["s_sin"] += g * s * math.sin(th)
            out["e_sin"] += g * e * math.sin(th)
            out["es_sin"] += g * s * e * math.sin(th)
            out["e_cos"] += g * e * math.cos(th)
            out["es_cos"] += g * s * e * math.cos(th)
            out["e"] += g * e
            out["es"] += g * s * e
    return out


family = st.fixed_dictionaries({
    "n": st.floats(0.3, 1.6), "k": st.floats(0.005, 0.04), "c1": st.floats(0.3, 0.5),
    "c2": st.floats(0.1, 0.4), "seed": st.integers(0, 2**31 - 1),
})


@settings(max_examples=25, deadline=None)
@given(family, st.sampled_from([1, 7, wr.CHUNK - 1, wr.CHUNK + 3]))
def test_kernel_matches_the_plain_sums_across_blocks(p, size):
    rng = np.random.default_rng(p["seed"])
    th1 = rng.uniform(0.02, 0.8, size)
    slip = rng.uniform(-0.2, 0.8, size)
    rs = 0.1 + rng.uniform(0.0, 0.01, size)
    got = wr.contact_sums(th1, slip, WHEEL, p["c1"], p["c2"], p["n"], p["k"], shear_radius=rs, nodes=8)
    pick = sorted({0, size // 2, size - 1})
    for j in pick:
        ref = _plain_sums(th1[j], slip[j], p["c1"], p["c2"], p["n"], p["k"], rs[j], 0.1, 8)
        scale = max(abs(v) for v in ref.values())
        for name in SUMS:
            assert abs(getattr(got, name)[j] - ref[name]) <= 1e-12 * scale, (name, j)
    load = wr.contact_sums(th1, slip, WHEEL, p["c1"], p["c2"], p["n"], p["k"], shear_radius=rs,
                           nodes=8, load_only=True)
    for name in ("s_cos", "e_sin", "es_sin"):
        np.testing.assert_array_equal(getattr(load, name), getattr(got, name))
    assert load.s_sin is None
    w_full = wr.forces_from_sums(got, 0.0, 2e6, 1500.0, 0.5)[0]
    w_load, t_none, dp_none = wr.forces_from_sums(load, 0.0, 2e6, 1500.0, 0.5)
    np.testing.assert_array_equal(w_load, w_full)
    assert t_none is None and dp_none is None


def test_kernel_past_the_polynomial_range_matches_the_plain_sums():
    """Entry angles beyond kernels.POLY_RANGE take the libm sine and cosine."""
    from terrainctl.terramechanics.kernels import POLY_RANGE
    th1 = np.array([0.3, POLY_RANGE + 0.05, 2.0])
    slip = np.array([0.2, 0.3, -0.1])
    got = wr.contact_sums(th1, slip, WHEEL, 0.4, 0.2, 0.9, 0.02, nodes=8)
    for j in range(th1.size):
        ref = _plain_sums(th1[j], slip[j], 0.4, 0.2, 0.9, 0.02, 0.1, 0.1, 8)
        scale = max(abs(v) for v in ref.values())
        for name in SUMS:
            assert abs(getattr(got, name)[j] - ref[name]) <= 1e-12 * scale, (name, j)


def _quad_sums(th1: float, i: float, c1: float, c2: float, n: float, k: float,
               r: float) -> dict[str, float]:
    """The eight integrals by adaptive quadrature, from the equations (methods.md 2.1)."""
    thm = min(max((c1 + c2 * i) * th1, 0.0), th1)

    def s(th: float) -> float:
        a = th if th >= thm else th1 - (th1 - thm) * (th / thm if thm > 0 else 0.0)
        return max(math.cos(a) - math.cos(th1), 0.0) ** n

    def e(th: float) -> float:
        return 1 - math.exp(-(r * (th1 - th) - r * (1 - i) * (math.sin(th1) - math.sin(th))) / k)

    forms = {"s_cos": lambda t: s(t) * math.cos(t), "s_sin": lambda t: s(t) * math.sin(t),
             "e_sin": lambda t: e(t) * math.sin(t), "es_sin": lambda t: s(t) * e(t) * math.sin(t),
             "e_cos": lambda t: e(t) * math.cos(t), "es_cos": lambda t: s(t) * e(t) * math.cos(t),
             "e": e, "es": lambda t: s(t) * e(t)}
    return {name: integrate.quad(f, 0.0, thm, limit=200, epsabs=1e-15)[0]
            + integrate.quad(f, thm, th1, limit=200, epsabs=1e-15)[0] for name, f in forms.items()}


@settings(max_examples=15, deadline=None)
@given(family)
def test_kernel_at_high_order_converges_to_the_integrals(p):
    """The stress (cos a - cos theta1)^n has an n-power singularity at theta1 and theta2, where
    Gauss-Legendre converges like m^-(2n+2): at m = 64 and n >= 0.3, 64^-2.6 = 2e-5 of the
    integral's scale; 1e-3 leaves room for the constant, and catches any error in the kernel's
    geometry (a wrong node, weight or mirrored stress is off by percent)."""
    rng = np.random.default_rng(p["seed"])
    th1, slip = float(rng.uniform(0.05, 0.8)), float(rng.uniform(-0.2, 0.8))
    got = wr.contact_sums(np.array([th1]), np.array([slip]), WHEEL, p["c1"], p["c2"], p["n"],
                          p["k"], nodes=64)
    ref = _quad_sums(th1, slip, p["c1"], p["c2"], p["n"], p["k"], 0.1)
    scale = max(abs(v) for v in ref.values())
    for name in SUMS:
        assert abs(getattr(got, name)[0] - ref[name]) <= 1e-3 * scale, name


def _inputs(seed: int, size: int = 400):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0.1, 0.4, size)
    slip = rng.uniform(0.0, 0.6, size)
    p = {"c": 1500.0, "phi": 0.55, "k": 0.02, "n": 0.9, "K": 2e6, "c1": 0.4, "c2": 0.15}
    model = WongReeceModel(WHEEL)
    W, _, _ = model.forces(p, th, slip)
    W = W * rng.uniform(0.9, 1.1, size)
    return p, th, slip, W, model.balance_slope(p, th, slip)


def _same(a, b):
    for name in ("theta1", "z", "T", "DP", "W"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_cached_evaluations_equal_fresh_ones_and_are_read_only():
    p, th, slip, W, slope = _inputs(3)
    model = WongReeceModel(WHEEL)
    first = model.balanced(p, th, slip, W, slope)
    again = model.balanced(p, th.copy(), slip.copy(), W.copy(), slope.copy())
    assert again is first                      # same content: the kept evaluation
    _same(first, WongReeceModel(WHEEL).balanced(p, th, slip, W, slope))
    with pytest.raises(ValueError):
        first.T[0] = 0.0
    b, d = model.balanced_jacobian(p, th, slip, W, slope)
    assert b is first
    _, d2 = WongReeceModel(WHEEL).balanced_jacobian(p, th, slip, W, slope)
    for o in d:
        for name in d[o]:
            np.testing.assert_array_equal(d[o][name], d2[o][name])
    assert model.balanced_jacobian(p, th, slip, W, slope)[1] is d


def test_a_changed_input_or_parameter_is_not_served_from_the_cache():
    p, th, slip, W, slope = _inputs(4)
    model = WongReeceModel(WHEEL)
    base = model.balanced(p, th, slip, W, slope)
    W2 = W.copy()
    W2[-1] *= 1.01                               # one sample differs
    moved = model.balanced(p, th, slip, W2, slope)
    assert moved is not base and moved.T[-1] != base.T[-1]
    _same(moved, WongReeceModel(WHEEL).balanced(p, th, slip, W2, slope))
    p2 = {**p, "n": p["n"] + 1e-9}
    assert model.balanced(p2, th, slip, W, slope) is not base
    scaled = model.balanced(p, th, slip, W, slope, shear_scale=np.full(th.size, 1.01))
    assert scaled is not base
    _same(scaled, WongReeceModel(WHEEL).balanced(p, th, slip, W, slope,
                                                  shear_scale=np.full(th.size, 1.01)))


def test_cache_keeps_within_its_budget_and_protects_what_is_asked_for_again():
    cache = EvaluationCache(budget_bytes=480 * 100 * 8, probation=3, protected=2)

    def arrays(v: int) -> tuple[np.ndarray]:
        return (np.full(100, float(v)),)

    for v in range(5):
        cache.put(("k",), arrays(v), v)
    assert cache.get(("k",), arrays(4))[2] == 4          # newest kept, now protected
    for v in range(5, 12):
        cache.put(("k",), arrays(v), v)
    assert cache.get(("k",), arrays(4))[2] == 4          # survived 7 newer one-off entries
    assert cache.get(("k",), arrays(0)) is None
    kept = len(cache._probation) + len(cache._protected)
    assert kept <= 8
    tiny = EvaluationCache(budget_bytes=1.0)
    tiny.put(("k",), arrays(1), 1)
    assert tiny.get(("k",), arrays(1))[2] == 1           # the newest stays even over budget
