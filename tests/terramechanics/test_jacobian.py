"""The analytic Jacobian of the load-balanced Wong–Reece model against finite differences.

Reference: central differences of the EXACTLY balanced model (wong_reece.solve_entry_angle to
rtol 1e-13 in ln W, then wheel_forces, both with the estimator's 8 nodes), over the issue-11
soil family. Tolerance: with relative step h = 1e-5 the central difference's truncation error
is ~h^2 = 1e-10 of the column's scale and the balance's own error (1e-13 in ln W, so ~1e-13 in
ln theta1) enters as ~1e-13 / h = 1e-8; 1e-5 of each column's largest entry leaves a factor
1000 for ill-conditioned samples and still fails for any wrong term (a missing Leibniz term
or a wrong sign is an O(1) relative error).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.terramechanics.jacobian import contact_sum_derivatives
from terrainctl.terramechanics.model import PARAMS, WongReeceModel
from terrainctl.terramechanics.soils import Wheel
from terrainctl.terramechanics.wong_reece import contact_sums, solve_entry_angle, wheel_forces

NODES = 8
H = 1e-5
RTOL = 1e-5

family = st.fixed_dictionaries({
    "n": st.floats(0.3, 1.6), "c": st.floats(200.0, 10e3), "phi": st.floats(15.0, 40.0),
    "k": st.floats(0.005, 0.040), "c1": st.floats(0.3, 0.5), "c2": st.floats(0.1, 0.4),
    "p_1cm": st.floats(8e3, 6e4), "radius": st.sampled_from([0.08, 0.1, 0.125, 0.15]),
    "width": st.sampled_from([0.06, 0.1, 0.15]), "seed": st.integers(0, 2**16),
})


def _params(d: dict) -> dict[str, float]:
    return {"c": d["c"], "phi": math.radians(d["phi"]), "k": d["k"], "n": d["n"],
            "K": d["p_1cm"] / 0.01 ** d["n"], "c1": d["c1"], "c2": d["c2"]}


def _exact(p: dict[str, float], wheel: Wheel, W: np.ndarray, slip: np.ndarray) -> dict[str, np.ndarray]:
    soil = {k: p[k] for k in ("c", "phi", "k", "n", "K")}
    th = solve_entry_angle(W, slip, soil, wheel, p["c1"], p["c2"], rtol=1e-13, nodes=NODES)
    _, T, DP = wheel_forces(th, slip, soil, wheel, p["c1"], p["c2"], nodes=NODES)
    return {"z": wheel.radius * (1.0 - np.cos(th)), "T": T, "DP": DP, "theta1": th}


@settings(max_examples=25, deadline=None)
@given(family)
def test_balanced_jacobian_matches_central_differences_of_the_exact_balance(d):
    rng = np.random.default_rng(d["seed"])
    wheel = Wheel(radius=d["radius"], width=d["width"])
    p = _params(d)
    slip = rng.uniform(0.02, 0.7, 12)
    # loads that sink the wheel to entry angles 0.08-0.5 rad
    th_target = rng.uniform(0.08, 0.5, 12)
    W, _, _ = wheel_forces(th_target, slip, {k: p[k] for k in ("c", "phi", "k", "n", "K")}, wheel,
                           p["c1"], p["c2"], nodes=NODES)
    ref = _exact(p, wheel, W, slip)
    model = WongReeceModel(wheel, nodes=NODES)
    slope = model.balance_slope(p, ref["theta1"], slip)
    # start the chord steps at the balanced angle: balanced() is then the exact balance
    b, J = model.balanced_jacobian(p, ref["theta1"], slip, W, slope)
    np.testing.assert_allclose(b.T, ref["T"], rtol=1e-9)
    for name in PARAMS:
        h = H * max(abs(p[name]), 1e-3)
        up, dn = dict(p), dict(p)
        up[name] += h
        dn[name] -= h
        fu, fd = _exact(up, wheel, W, slip), _exact(dn, wheel, W, slip)
        for out in ("z", "T", "DP"):
            num = (fu[out] - fd[out]) / (2 * h)
            scale = float(np.max(np.abs(num)))
            err = float(np.max(np.abs(J[out][name] - num)))
            assert err <= RTOL * scale + 1e-12 * float(np.max(np.abs(ref[out]))) / h, \
                f"d{out}/d{name}: |analytic - FD| {err:.3g} against column scale {scale:.3g}"


@settings(max_examples=25, deadline=None)
@given(family)
def test_contact_sum_derivatives_match_central_differences(d):
    rng = np.random.default_rng(d["seed"])
    wheel = Wheel(radius=d["radius"], width=d["width"])
    th1 = rng.uniform(0.05, 0.6, 10)
    slip = rng.uniform(0.02, 0.7, 10)
    n, k, c1, c2 = d["n"], d["k"], d["c1"], d["c2"]
    ds, thm = contact_sum_derivatives(th1, slip, wheel.radius, c1, c2, n, k, nodes=NODES)
    ratio = thm / th1    # theta_m moves with theta1 at fixed c1, c2: hold theta_m via c1

    def sums(t1: np.ndarray, nn: float, kk: float, cc1: np.ndarray) -> dict[str, np.ndarray]:
        s = contact_sums(t1, slip, wheel, cc1, 0.0, nn, kk, nodes=NODES)
        return {f: getattr(s, f) for f in ("s_cos", "s_sin", "e_sin", "es_sin", "e_cos", "es_cos", "e", "es")}

    h = H
    moves = {
        # theta1 at fixed theta_m: c1' = theta_m / theta1'
        "theta1": (lambda e: sums(th1 + e, n, k, thm / (th1 + e)), h),
        "theta_m": (lambda e: sums(th1, n, k, ratio + e / th1), h),
        "n": (lambda e: sums(th1, n + e, k, ratio), h),
        "k": (lambda e: sums(th1, n, k + e * k, ratio), h * k),
    }
    for name, (f, step) in moves.items():
        fu, fd = f(h), f(-h)
        for key in fu:
            num = (fu[key] - fd[key]) / (2 * step)
            scale = max(float(np.max(np.abs(num))), 1e-12)
            err = float(np.max(np.abs(ds[name][key] - num)))
            assert err <= RTOL * scale + 1e-9, f"d {key} / d {name}: {err:.3g} vs {scale:.3g}"
