"""Full Wong–Reece estimator on simulated noisy testbed logs (methods.md 2.4 soils)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.errors import UsageError
from terrainctl.terramechanics.estimate import estimate_wong_reece, known_parameters
from terrainctl.terramechanics.linearized import estimate_linearized
from terrainctl.terramechanics.samples import testbed_samples
from terrainctl.terramechanics.soils import Wheel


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


def test_known_parameters_convert_table_units_to_the_fit():
    wheel = Wheel(0.1, 0.1)
    si = known_parameters({"n": 0.79, "k_c": 102.0, "k_phi": 5301.0, "k": 0.02}, wheel)
    # K = k_c/b + k_phi with the table's kN converted once: 102e3/0.1 + 5301e3
    assert si == pytest.approx({"n": 0.79, "K": 6.321e6, "k": 0.02}, rel=1e-12)
    with pytest.raises(UsageError, match="together"):
        known_parameters({"k_c": 102.0}, wheel)
    with pytest.raises(UsageError, match="as known"):
        known_parameters({"c": 1.3}, wheel)      # c is what the fit is for
    with pytest.raises(UsageError, match="outside"):
        known_parameters({"n": 3.0}, wheel)
    with pytest.raises(UsageError, match="outside"):
        known_parameters({"k": 0.0}, wheel)


def test_known_pressure_sinkage_is_held_fixed_and_the_rest_fitted():
    log, truth = simulate_testbed("lete_sand", seed=12)
    s = testbed_samples(log)
    soil = truth["soil"]
    fixed = known_parameters({"n": soil["n"], "k_c": soil["k_c"] / 1e3, "k_phi": soil["k_phi"] / 1e3},
                             s.wheel)
    e = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp, groups=s.run, fixed=fixed)
    assert e.fitted == ("c", "phi", "k", "c1", "c2")
    assert e.params["n"] == soil["n"] and e.params["K"] == fixed["K"]
    assert set(e.correlation) == set(e.fitted)
    assert e.to_dict()["params"]["K"]["fitted"] is False
    # LETE sand with n, K known, 10 seeds: c sd 15 % of truth, phi sd 0.7 deg
    # (docs/terramechanics.md); 3 sd bounds on one seed.
    assert abs(e.c / soil["c"] - 1) < 0.45
    assert abs(math.degrees(e.phi - soil["phi"])) < 2.1
