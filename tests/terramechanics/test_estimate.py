"""Full Wong–Reece estimator on simulated noisy testbed logs (methods.md 2.4 soils)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics.estimate import estimate_wong_reece
from terrainctl.terramechanics.linearized import estimate_linearized
from terrainctl.terramechanics.samples import testbed_samples


def _fit(soil, seed, **kw):
    log, truth = simulate_testbed(soil, seed=seed)
    s = testbed_samples(log)
    e = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp if kw.get("dp", True) else None,
                            groups=s.run)
    return s, e, truth


@pytest.mark.parametrize("soil", ["dry_sand", "sandy_loam", "clayey_soil"])
def test_wong_reece_recovers_c_phi_within_issue_tolerance(soil):
    s, e, truth = _fit(soil, seed=11)
    c_true, phi_true = truth["soil"]["c"], truth["soil"]["phi"]
    assert abs(e.c / c_true - 1) < 0.15
    assert abs(math.degrees(e.phi - phi_true)) < 1.5
    # The intervals are about the right size: over 10 seeds the error / stderr RMS is 1.0-1.5
    # (docs/terramechanics.md), so the truth lies within 3 standard errors.
    assert abs(e.c - c_true) < 3 * e.stderr["c"]
    assert abs(e.phi - phi_true) < 3 * e.stderr["phi"]
    assert (e.ci["c"][1] - e.ci["c"][0]) < 0.8 * c_true
    # theta_m coefficients (not the textbook ones in the truth) are recovered when DP is fitted
    assert e.params["c1"] == pytest.approx(truth["c1"], abs=0.03)
    assert e.params["c2"] == pytest.approx(truth["c2"], abs=0.06)
    assert e.params["n"] == pytest.approx(truth["soil"]["n"], abs=0.1)
    assert e.outputs == ("z", "T", "DP")
    # residuals at the sensor noise level (stationary sd in the truth sidecar)
    assert e.rmse["T"] < 1.6 * truth["noise"]["sd"]["wheel_torque"]
    assert e.rmse["DP"] < 1.6 * truth["noise"]["sd"]["drawbar_pull"]


def test_wong_reece_removes_the_linearization_bias():
    s, e, truth = _fit("dry_sand", seed=2)
    lin = estimate_linearized(s.W, s.T, s.theta1, s.slip, s.wheel.radius, s.wheel.width,
                              shear_k=truth["soil"]["k"])
    c_true = truth["soil"]["c"]
    assert lin.c / c_true > 1.3                      # linearized: biased high
    assert abs(e.c / c_true - 1) < 0.5 * abs(lin.c / c_true - 1)


def test_without_drawbar_pull_fits_w_and_t_and_warns():
    s, e, truth = _fit("sandy_loam", seed=4, dp=False)
    assert e.outputs == ("z", "T")
    assert any("drawbar_pull" in w for w in e.warnings)
    assert abs(math.degrees(e.phi - truth["soil"]["phi"])) < 3.0


def test_correlation_matrix_is_symmetric_unit_diagonal():
    _, e, _ = _fit("clayey_soil", seed=5)
    names = list(e.correlation)
    M = np.array([[e.correlation[a][b] for b in names] for a in names])
    assert np.allclose(np.diag(M), 1.0)
    assert np.allclose(M, M.T)
    assert np.all(np.abs(M) <= 1 + 1e-9)
    assert 0.5 < e.ar1_rho < 0.95    # the simulator's AR(1) noise shows up in the residuals


def test_hidden_bulldozing_makes_the_fit_fail_visibly():
    log, truth = simulate_testbed("dry_sand", seed=3, effects=[("bulldozing", {})])
    s = testbed_samples(log)
    e = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp, groups=s.run)
    # diagnose.md: c driven to its bound, c1 high, torque residual ~3x the noise-level fit
    assert e.rmse["T"] > 2.5 * truth["noise"]["sd"]["wheel_torque"]
    assert e.params["c"] < 0.3 * truth["soil"]["c"]
    assert any("bound" in w for w in e.warnings)
