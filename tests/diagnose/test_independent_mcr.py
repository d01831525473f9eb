"""Known answers for `diagnose --model mcr` from an independent implementation (issue 11 item 3):
tests/diagnose/independent_mcr.py derives the motor current from a skid-steer friction model of
its own; the estimator must recover what it planted. Rates over 200 replicates:
benchmarks/diagnose_rates_models.py, figures in docs/diagnose.md."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from terrainctl.diagnose import diagnose
from terrainctl.mcr.models import mcr_exponential

from .independent_mcr import (
    G0,
    draw_case,
    high_rolling_resistance,
    side_currents,
    simulate_case,
)


@pytest.mark.parametrize("seed", range(5))
def test_friction_model_gives_the_mcr_curve_above_the_kink(seed):
    # the two implementations meet only in the closed form the friction model reduces to
    case = draw_case(np.random.default_rng([5, seed]))
    w = np.linspace(-1.4, 1.4, 57)
    il, ir = side_currents(case, w, np.full(w.size, 0.2), np.full(w.size, 25.0))
    mine = 0.5 * (il + ir)
    theirs = mcr_exponential(np.abs(w), case.i_max, case.k_w, case.i0)
    # below the kink (M/B < R/2) the inner side still pulls and the mean sits at
    # i0 + R r/(2 N_g K_t); above it the two agree to rounding
    roll = case.c_rr * case.mass * 9.80665 * case.radius / (2 * case.kt_ng)
    above = mine > case.i0 + roll + 1e-9
    assert above.sum() > 45
    np.testing.assert_allclose(mine[above], theirs[above], rtol=1e-12)
    assert np.all(mine >= theirs - 1e-12) and np.all(mine[~above] <= case.i0 + roll + 1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_diagnose_baseline_recovers_the_planted_curve_on_nulls(seed):
    case = draw_case(np.random.default_rng([6, seed]))
    logs, truth = simulate_case(case, seed=seed)
    res = diagnose(logs, "mcr", max_steps=1)
    assert res.verdict == "no-missing-effect", res.message
    p = res.baseline["params"]
    # ~1000 increasing-rate samples, current noise 1-4 % of I_max (AR(1) up to rho 0.85 inflates
    # the standard error ~3.5x) and the window-averaged gyro: a few tenths of a percent of
    # statistical error on i_max, K_w; 3 % / 6 % leave room for the kink and the averaging
    assert abs(p["i_max"] - truth["i_max"]) < 0.03 * truth["i_max"]
    assert abs(p["k"] - truth["k"]) < 0.06 * truth["k"]
    assert abs(p["i0"] - truth["i0"]) < 0.03 * truth["i_max"]


@pytest.mark.parametrize("seed", [0, 1])
def test_current_stamps_on_the_gyro_grid_are_no_false_alarm(seed):
    # currents at 25 Hz on the 100 Hz IMU grid (one clock, as the project's simulator writes):
    # every averaging window edge falls on a gyro stamp. Counting samples in an inclusive window
    # then took one more on one side by rounding, a half-period offset that a steep knee
    # (K_w 0.2 rad/s) at 1 Hz VFR turned into "unexplained structure" (black box r2_cv
    # 0.56-0.74 on four such nulls) and i_max off by up to 2 %; the running-integral window
    # gives no-missing-effect and the curve to within 0.3 %
    case = draw_case(np.random.default_rng([40, seed]))
    case = replace(case, manoeuvre="vfr", k_w=0.2, amplitude=1.2, wheel_hz=25.0, rho=0.0)
    case = replace(case, current_sd=0.002 * case.i_max)
    logs, truth = simulate_case(case, seed=seed, on_grid=True)
    assert logs[0].channels["motor_current_l"].t[1] == 1.0 / 25.0
    res = diagnose(logs, "mcr", max_steps=1)
    assert res.verdict == "no-missing-effect", res.message
    p = res.baseline["params"]
    # noise 0.2 % of I_max over ~1000 samples: statistical error ~0.1 %; 1 % bounds the
    # remaining window-averaging bias (the current is not linear in w over a 40 ms window)
    assert abs(p["i_max"] - truth["i_max"]) < 0.01 * truth["i_max"]
    assert abs(p["k"] - truth["k"]) < 0.01 * truth["k"]


def _recovered(seed: int, effect: str):
    case = draw_case(np.random.default_rng([7, seed]))
    logs, truth = simulate_case(case, seed=seed, effect=effect, effect_size=0.10)
    res = diagnose(logs, "mcr", max_steps=1)
    assert res.verdict == "missing-effect" and res.effect == effect, res.message
    return res.candidates[0], truth


@pytest.mark.parametrize("seed", [0, 1])
def test_speed_law_named_and_its_exponent_recovered(seed):
    cand, truth = _recovered(seed, "speed-dependence")
    # mu (v0/v)^e on the saturating part is the registry's (v_ref/v)^a with a = e (v_ref only
    # rescales I_max); the exponent's standard error over six speeds is a few hundredths
    assert abs(cand.params["a"] - truth["value"]) < 0.25 * truth["value"]


def test_temperature_torque_named_with_the_physical_sign():
    cand, truth = _recovered(0, "temperature-torque")
    # K_t = K_t0 (1 + alpha (Theta - 25)) in the simulator, I = I_MCR / (1 + alpha (Theta - 25))
    # in the registry: one convention, alpha < 0 (K_t falls when hot)
    assert truth["value"] < 0 and cand.params["alpha"] < 0
    assert abs(cand.params["alpha"] - truth["value"]) < 0.25 * abs(truth["value"])


def test_viscous_named_and_sized_when_the_rates_reach_six_k_w():
    # at the family's amplitudes (increasing-rate |w| mostly below 2.5 K_w) a viscous term that
    # moves the current by 10 % is absorbed by I_max and K_w (non-absorbable share ~1e-4 of its
    # square norm, benchmarks/diagnose_power_mcr.py); rates to 6 K_w identify it
    case = draw_case(np.random.default_rng([7, 0]))
    case = replace(case, amplitude=6.0 * case.k_w)
    logs, truth = simulate_case(case, seed=0, effect="viscous", effect_size=0.10)
    res = diagnose(logs, "mcr", max_steps=1)
    assert res.verdict == "missing-effect" and res.effect == "viscous", res.message
    # lateral shear c_v a|w| N per wheel adds 4 a^2 c_v N r / (B K_t N_g) |w| to the mean current
    b = 4 * case.a ** 2 * truth["value"] * case.mass * G0 / 4 * case.radius / (case.track * case.kt_ng)
    # measured within 1.5 % on three draws; 10 % leaves room for the noise (1-4 % of I_max)
    assert abs(res.candidates[0].params["b"] - b) < 0.10 * b


def test_high_rolling_resistance_is_structure_outside_the_mcr_curve():
    # the inner side pulls up to 1 - exp(-w_k/K_w) = 0.2: the mean current is flat below w_k,
    # a shape the exponential cannot take. The misfit is seen (never "no missing effect");
    # the registry's nearest term, viscous b|w|, is what it gets named as (a proxy). The
    # BorealTC Husky runs show no such flat start (benchmarks/mcr_flat_start.py), so the MCR
    # model has none: the family keeps the kink below 0.03 K_w
    case = high_rolling_resistance(draw_case(np.random.default_rng([6, 0])))
    logs, _ = simulate_case(case, seed=0)
    res = diagnose(logs, "mcr", max_steps=1)
    assert res.verdict != "no-missing-effect", res.message
    assert res.effect == "viscous" or "omega" in res.residual_structure.variables


def test_selftest_mcr_draws_from_a_family_and_plants_at_ten_percent():
    from terrainctl.diagnose.selftest import (
        MCR_PLANTS,
        _current_change,
        _mcr_case,
        family_robot,
        robot_logs,
    )
    draws = [family_robot(np.random.default_rng(s)) for s in range(30)]
    assert {d["robot"] for d in draws} == {"p2at", "husky"} and len({d["terrain"] for d in draws}) >= 5
    seed = 20_003
    sim = family_robot(np.random.default_rng([seed, 12]))
    for plant, spec in MCR_PLANTS.items():
        logs, _ = _mcr_case(seed, plant)
        plain = robot_logs(seed, effects=[(plant, {**spec["params"], spec["size_param"]: 0.0})],
                           temperature_starts=spec.get("starts"), **sim)
        # two secant steps on a nearly linear size: within 3 % of the 10 % asked for
        assert abs(_current_change(logs, plain) - 0.10) < 0.003, plant
