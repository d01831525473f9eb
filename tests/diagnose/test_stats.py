"""Statistics: HAC against statsmodels, Holm, score-test size on coloured noise."""

from __future__ import annotations

import numpy as np
import statsmodels.api as sm

from terrainctl.diagnose.stats import (binned_residuals, cross_correlation, effective_n, hac_meat,
                                       holm, lag1_autocorr, score_test)

from .helpers import ar1


def test_hac_matches_statsmodels_single_run():
    rng = np.random.default_rng(0)
    n = 400
    X = np.column_stack([np.ones(n), rng.standard_normal(n)])
    e = ar1(rng, n, 1.0, 0.7)
    y = X @ [1.0, 2.0] + e
    res = sm.OLS(y, X).fit(cov_type="HAC", cov_kwds={"maxlags": 20, "use_correction": False})
    r = y - X @ res.params
    U = X * r[:, None]
    A = np.linalg.inv(X.T @ X)
    ours = A @ hac_meat(U, np.zeros(n, int), 20) @ A
    np.testing.assert_allclose(ours, res.cov_params(), rtol=1e-8)


def test_hac_panels_do_not_cross_runs():
    U = np.ones((10, 1))
    runs = np.repeat([0, 1], 5)
    # within each run of 5 ones with lag <= 2 Bartlett weights: 5 + 2*(4*2/3 + 3*1/3) per run
    expect = 2 * (5 + 2 * (4 * (2 / 3) + 3 * (1 / 3)))
    assert np.isclose(hac_meat(U, runs, 2)[0, 0], expect)


def test_holm_known_values():
    p = holm([0.01, 0.04, 0.03, float("nan")])
    assert np.allclose(p[:3], [0.03, 0.06, 0.06])
    assert np.isnan(p[3])


def test_score_test_size_on_ar1_noise():
    """Under H0 with rho = 0.8 the HAC score test rejects near 5 % (naive would be ~50 %)."""
    rng = np.random.default_rng(1)
    rej = 0
    reps = 200
    for _ in range(reps):
        runs = np.repeat(np.arange(8), 150)
        x = np.tile(np.linspace(0, 1, 150), 8)
        J = np.column_stack([np.ones(x.size), x])
        e = np.concatenate([ar1(rng, 150, 1.0, 0.8) for _ in range(8)])
        e = e - J @ np.linalg.lstsq(J, e, rcond=None)[0]
        st = score_test(e, J, (x ** 2)[:, None], 1, runs)
        rej += st.p < 0.05
    assert rej / reps < 0.12


def test_score_test_detects_real_term():
    rng = np.random.default_rng(2)
    runs = np.repeat(np.arange(8), 150)
    x = np.tile(np.linspace(0, 1, 150), 8)
    J = np.column_stack([np.ones(x.size), x])
    e = 0.3 * np.sin(6 * x) + np.concatenate([ar1(rng, 150, 0.1, 0.8) for _ in range(8)])
    e = e - J @ np.linalg.lstsq(J, e, rcond=None)[0]
    st = score_test(e, J, np.sin(6 * x)[:, None], 1, runs)
    assert st.kind == "hac" and st.p < 1e-6


def test_run_level_regressor_is_cluster_or_not_testable():
    rng = np.random.default_rng(3)
    runs = np.repeat(np.arange(3), 100)
    J = np.ones((300, 1))
    g = np.repeat([1.0, 2.0, 4.0], 100)[:, None]
    st = score_test(rng.standard_normal(300), J, g, 1, runs)
    assert st.kind == "not-testable"       # only 3 runs vary
    runs8 = np.repeat(np.arange(8), 50)
    g8 = np.repeat(np.arange(8.0), 50)[:, None]
    st8 = score_test(rng.standard_normal(400), np.ones((400, 1)), g8, 1, runs8)
    assert st8.kind == "cluster-by-run"


def test_binned_ci_widens_with_autocorrelation():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 1, 2000)
    white = rng.standard_normal(2000)
    red = ar1(rng, 2000, 1.0, 0.9)
    runs = np.zeros(2000, int)
    w = binned_residuals(x, white, runs)
    r = binned_residuals(np.sort(x), red, runs)
    width_w = np.mean([b.ci_high - b.ci_low for b in w])
    width_r = np.mean([b.ci_high - b.ci_low for b in r])
    assert width_r > 2.5 * width_w
    assert abs(lag1_autocorr(red, runs) - 0.9) < 0.05
    assert np.isclose(effective_n(100, 0.8), 100 * 0.2 / 1.8)


def test_bartlett_band_wider_for_coloured_series():
    rng = np.random.default_rng(5)
    n = 3000
    runs = np.zeros(n, int)
    e = ar1(rng, n, 1.0, 0.9)
    u = ar1(rng, n, 1.0, 0.9)
    cc = cross_correlation(e, u, runs, "u")
    naive = 2.58 / np.sqrt(n)
    assert cc.band > 2.5 * naive
    # independent coloured series mostly stay inside the corrected band
    assert cc.max_abs < 1.5 * cc.band
