"""Known answers for `diagnose --model drawbar` from an independent implementation (issue 11
item 3): tests/diagnose/independent_drawbar.py simulates the triangular-stress wheel the form is
derived from, by its own quadrature and load balance. Rates: benchmarks/diagnose_rates_models.py,
figures in docs/diagnose.md."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose import diagnose

from .independent_drawbar import _channels, draw_case, forces, programme, simulate_case


@pytest.mark.parametrize("seed", range(4))
def test_quadrature_matches_the_closed_triangular_forms(seed):
    # methods.md 2.2, written out here: f0 = r b/(th_m (th1 - th_m)),
    # W = f0 (sigma_m f1 - tau_m f2), DP = f0 (tau_m f1 + sigma_m f2), T = r^2 b tau_m th1/2
    case = draw_case(np.random.default_rng([8, seed]))
    th1 = np.linspace(0.05, 0.5, 7)
    i = np.linspace(0.05, 0.7, 7)
    W, T, DP = forces(case, th1, i)
    thm = th1 / 2
    r, b = case.radius, case.width
    sig = case.K * r ** case.n * (np.cos(thm) - np.cos(th1)) ** case.n
    jm = r * ((th1 - thm) - (1 - i) * (np.sin(th1) - np.sin(thm)))
    tau = (case.c + sig * np.tan(case.phi)) * (1 - np.exp(-jm / case.k))
    f0 = r * b / (thm * (th1 - thm))
    f1 = th1 * np.cos(thm) - thm * np.cos(th1) - th1 + thm
    f2 = thm * np.sin(th1) - th1 * np.sin(thm)
    # Simpson on 101 points of a piecewise-smooth integrand: 1e-7 relative
    np.testing.assert_allclose(W, f0 * (sig * f1 - tau * f2), rtol=1e-7)
    np.testing.assert_allclose(DP, f0 * (tau * f1 + sig * f2), rtol=1e-7)
    np.testing.assert_allclose(T, r * r * b * tau * th1 / 2, rtol=1e-7)


def test_the_form_fits_its_own_wheel_noise_free():
    # the form is first order in theta1; on its parent wheel (theta1 up to 0.45 rad) the least-
    # squares K1..K3 stay near theory (1, 1, 0) and the misfit is < 10 % of the DP noise (0.3 N)
    case = draw_case(np.random.default_rng([0, 0]))
    ch = _channels(case, programme(case, 0), None, 0.0)
    th1 = np.arccos(1 - ch["sinkage"] / case.radius)
    X = np.column_stack([ch["wheel_torque"] / case.radius, -ch["normal_load"] * th1 / 2,
                         ch["normal_load"]])
    coef, *_ = np.linalg.lstsq(X, ch["drawbar_pull"], rcond=None)
    rms = np.sqrt(np.mean((ch["drawbar_pull"] - X @ coef) ** 2))
    assert abs(coef[0] - 1) < 0.03 and abs(coef[1] - 1) < 0.05 and abs(coef[2]) < 0.01
    assert rms < 0.03


def test_planted_dynamics_named():
    case = draw_case(np.random.default_rng([0, 1]))
    log, truth = simulate_case(case, seed=1, effect="dynamics", effect_size=0.10)
    res = diagnose([log], "drawbar", max_steps=1)
    assert res.verdict == "missing-effect" and res.effect == "dynamics", res.message
    # the carriage mass: m = (m/J) J planted; fitted within 30 % (AR(1) noise on V and omega)
    m = truth["value"] * case.mass_per_inertia
    assert abs(res.candidates[0].params["mass"] - m) < 0.3 * m


def test_diagnose_baseline_constants_near_theory_on_a_null():
    # K1..K3 of the form on its parent wheel are (1.01, 1.01, 0) noise-free; fitted by
    # orthogonal distance with noisy T and theta1 as inputs, over the 200 benchmark nulls the
    # 95th percentiles of |K - (1, 1, 0)| were 0.049, 0.088 and 0.020 (maxima 0.18, 0.25,
    # 0.054: K2 carries the sinkage noise through theta1 = arccos(1 - z/r))
    case = draw_case(np.random.default_rng([0, 0]))
    log, _ = simulate_case(case, seed=3)
    p = diagnose([log], "drawbar", max_steps=1).baseline["params"]
    assert abs(p["K1"] - 1) < 0.06 and abs(p["K2"] - 1) < 0.27 and abs(p["K3"]) < 0.05
