"""Known answers of the Wong–Reece model: quadrature, rigid limit, monotone DP, W balance,
compaction counted once."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import integrate

from terrainctl.terramechanics import SOILS, Wheel, forward, solve_entry_angle, wheel_forces
from terrainctl.terramechanics.soils import get_soil
from terrainctl.errors import UsageError

WHEEL = Wheel(0.1, 0.1)
TABLE_SOILS = ["dry_sand", "sandy_loam", "clayey_soil", "dry_sand_lll", "sandy_loam_lll",
               "sandy_loam_michigan", "clayey_soil_thailand", "lete_sand", "lunar_nominal"]


def _reference(theta1, slip, soil, wheel, c1, c2):
    """Textbook integrals by adaptive quadrature (scipy.quad), one sample."""
    r, b = wheel.radius, wheel.width
    K = soil.k_c / b + soil.k_phi
    thm = (c1 + c2 * slip) * theta1

    def sigma(th):
        if th >= thm:
            return K * r ** soil.n * max(math.cos(th) - math.cos(theta1), 0) ** soil.n
        te = theta1 - th * (theta1 - thm) / thm
        return K * r ** soil.n * max(math.cos(te) - math.cos(theta1), 0) ** soil.n

    def tau(th):
        j = r * ((theta1 - th) - (1 - slip) * (math.sin(theta1) - math.sin(th)))
        return (soil.c + sigma(th) * math.tan(soil.phi)) * (1 - math.exp(-j / soil.k))

    q = lambda f: integrate.quad(f, 0, thm, limit=200)[0] + integrate.quad(f, thm, theta1, limit=200)[0]  # noqa: E731
    W = r * b * q(lambda t: tau(t) * math.sin(t) + sigma(t) * math.cos(t))
    DP = r * b * q(lambda t: tau(t) * math.cos(t) - sigma(t) * math.sin(t))
    T = r * r * b * q(tau)
    return W, T, DP


@pytest.mark.parametrize("name", ["dry_sand", "sandy_loam", "clayey_soil", "heavy_clay_wes"])
def test_gauss_legendre_matches_adaptive_quadrature(name):
    soil = SOILS[name]
    for theta1, slip in [(0.2, 0.1), (0.45, 0.6), (0.08, 0.35)]:
        ref = _reference(theta1, slip, soil, WHEEL, 0.3, 0.2)
        got = wheel_forces(theta1, slip, soil, WHEEL, 0.3, 0.2)
        for g, rv in zip(got, ref):
            # 24 nodes per segment: the (cos - cos theta1)^n endpoint behaviour limits accuracy
            # for small n; 0.2 % of the largest force is far below any sensor noise.
            assert abs(float(g[0]) - rv) <= 2e-3 * max(abs(ref[0]), 1.0)


def test_vectorised_equals_per_sample():
    soil = SOILS["sandy_loam"]
    th = np.array([0.1, 0.2, 0.35])
    i = np.array([0.05, 0.3, 0.7])
    W, T, DP = wheel_forces(th, i, soil, WHEEL, 0.35, 0.1)
    for k in range(3):
        w1, t1, d1 = wheel_forces(th[k], i[k], soil, WHEEL, 0.35, 0.1)
        assert np.allclose([W[k], T[k], DP[k]], [w1[0], t1[0], d1[0]], rtol=1e-12)


def test_parameters_as_mapping_with_combined_modulus():
    soil = SOILS["dry_sand"]
    K = soil.k_c / WHEEL.width + soil.k_phi
    d = {"n": soil.n, "K": K, "c": soil.c, "phi": soil.phi, "k": soil.k}
    a = wheel_forces(0.3, 0.4, soil, WHEEL, 0.3, 0.2)
    b = wheel_forces(0.3, 0.4, d, WHEEL, 0.3, 0.2)
    assert np.allclose(a, b, rtol=1e-12)


def test_rigid_terrain_limit_dp_equals_torque_over_radius():
    # Stiffer and stiffer soil: theta1 -> 0 and DP -> T/r. With a finite shear modulus the
    # shear displacement vanishes with the contact, so compare relative to W: the gap
    # (DP - T/r)/W is the compaction term ~ -theta1/2 and goes to zero with theta1.
    soil = SOILS["sandy_loam"]
    gaps, th = [], []
    for scale in (1.0, 1e2, 1e4, 1e6):
        stiff = soil.with_(k_phi=soil.k_phi * scale, k_c=soil.k_c * scale)
        st_ = forward(np.array([50.0]), np.array([0.3]), stiff, WHEEL, 0.3, 0.2)
        gaps.append(float((st_.drawbar_pull[0] - st_.torque[0] / WHEEL.radius) / 50.0))
        th.append(float(st_.theta1[0]))
    assert np.all(np.diff(np.abs(gaps)) < 0)
    assert abs(gaps[-1]) < 1e-3
    for g, t in zip(gaps, th):
        assert -t <= g <= 0.0
    # With the shear strength fully mobilised (k -> 0) the ratio itself goes to 1.
    hard = soil.with_(k_phi=soil.k_phi * 1e6, k_c=soil.k_c * 1e6, k=1e-7)
    st_ = forward(np.array([50.0]), np.array([0.3]), hard, WHEEL, 0.3, 0.2)
    assert float(st_.drawbar_pull[0] * WHEEL.radius / st_.torque[0]) == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("name", TABLE_SOILS)
def test_dp_increases_with_slip(name):
    slip = np.linspace(0.02, 0.9, 40)
    st_ = forward(np.full(slip.size, 60.0), slip, SOILS[name], WHEEL, 0.3, 0.2)
    assert np.all(np.isfinite(st_.drawbar_pull))
    assert np.all(np.diff(st_.drawbar_pull) > 0)
    assert np.all(np.diff(st_.torque) > 0)


@pytest.mark.parametrize("name", ["dry_sand", "sandy_loam", "clayey_soil", "lean_clay_wes"])
def test_load_balance_solved_to_tolerance(name):
    rng = np.random.default_rng(1)
    W = rng.uniform(20, 125, 200)
    i = rng.uniform(0.05, 0.8, 200)
    th1 = solve_entry_angle(W, i, SOILS[name], WHEEL, 0.3, 0.2)
    Wm, _, _ = wheel_forces(th1, i, SOILS[name], WHEEL, 0.3, 0.2)
    assert np.all(np.abs(Wm / W - 1) < 1e-8)
    # sinkage grows with load at fixed slip
    th = solve_entry_angle(np.array([20.0, 60.0, 120.0]), 0.3, SOILS[name], WHEEL, 0.3, 0.2)
    assert np.all(np.diff(th) > 0)


def test_load_the_soil_cannot_carry_gives_nan():
    th = solve_entry_angle(np.array([50.0, 1e7, -1.0]), 0.2, SOILS["sandy_loam"], WHEEL, 0.3, 0.2)
    assert np.isfinite(th[0]) and np.isnan(th[1]) and np.isnan(th[2])


def test_compaction_resistance_is_inside_the_dp_integral_once():
    # Without shear strength and with theta_m = 0 (front stress law over the whole contact),
    # DP is exactly minus Bekker's compaction resistance b K z^(n+1)/(n+1): the integral already
    # holds it, so adding R_c again would count it twice.
    soil = SOILS["dry_sand"].with_(c=0.0, phi=1e-12)
    for theta1 in (0.1, 0.3, 0.5):
        _, T, DP = wheel_forces(theta1, 0.3, soil, WHEEL, 0.0, 0.0, nodes=64)
        z = WHEEL.radius * (1 - math.cos(theta1))
        K = soil.k_c / WHEEL.width + soil.k_phi
        Rc = WHEEL.width * K * z ** (soil.n + 1) / (soil.n + 1)
        assert float(DP[0]) == pytest.approx(-Rc, rel=2e-4)
        assert abs(float(T[0])) < 1e-9


def test_grouser_shear_radius_raises_torque():
    base = wheel_forces(0.3, 0.3, SOILS["dry_sand"], WHEEL, 0.3, 0.2)
    grous = wheel_forces(0.3, 0.3, SOILS["dry_sand"], WHEEL, 0.3, 0.2, shear_radius=0.105)
    assert grous[1][0] > base[1][0] * 1.05


def test_unknown_soil_is_usage_error():
    with pytest.raises(UsageError):
        get_soil("moon cheese")


@settings(max_examples=30, deadline=None)
@given(W=st.floats(5, 200), slip=st.floats(0.0, 0.95), name=st.sampled_from(TABLE_SOILS))
def test_forward_consistent(W, slip, name):
    s = forward(np.array([W]), np.array([slip]), SOILS[name], WHEEL, 0.3, 0.2)
    if np.isfinite(s.theta1[0]):
        assert s.normal_load[0] == pytest.approx(W, rel=1e-8)
        assert 0 < s.sinkage[0] < WHEEL.radius
        assert s.torque[0] >= 0
