"""MCR fits, noise, slip and features against known answers and the simulator's truth."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.errors import ChannelMissingError, NotEnoughDataError
from terrainctl.log import Log
from terrainctl.mcr import (FEATURE_KEYS, analyze_mcr, fit_mcr_cubic, fit_mcr_exponential,
                            mcr_cubic, mcr_exponential, mcr_feature_vector, mcr_samples,
                            mcr_window_features, noise_std)
from terrainctl.simulate.robot import TERRAINS, simulate_robot


@settings(max_examples=25, deadline=None)
@given(i_max=st.floats(0.5, 20.0), k=st.floats(0.05, 1.0), i0=st.floats(0.0, 5.0))
def test_exponential_recovers_noise_free_curve(i_max, k, i0):
    w = np.linspace(-3 * k, 3 * k, 200)
    f = fit_mcr_exponential(w, mcr_exponential(w, i_max, k, i0))
    assert f.i_max == pytest.approx(i_max, rel=1e-5)
    assert f.k == pytest.approx(k, rel=1e-5)
    assert f.i0 == pytest.approx(i0, abs=1e-5 * (1 + i_max))
    assert f.rmse < 1e-6 * (1 + i_max)
    assert f.fit_percent == pytest.approx(100.0, abs=1e-3)


def test_exponential_stderr_matches_scatter():
    rng = np.random.default_rng(0)
    est = []
    for _ in range(40):
        w = rng.uniform(0, 0.8, 400)
        i = mcr_exponential(w, 2.0, 0.3, 0.5) + rng.normal(0, 0.05, w.size)
        est.append(fit_mcr_exponential(w, i))
    i_max = np.array([e.i_max for e in est])
    se = np.median([e.stderr["i_max"] for e in est])
    # the reported standard error is the spread of the estimate over repeated experiments
    assert np.std(i_max) == pytest.approx(se, rel=0.35)
    assert np.mean(i_max) == pytest.approx(2.0, abs=3 * se / np.sqrt(len(est)) + 1e-3)


def test_cubic_known_answer_and_stderr():
    coef = [1.5, -3.0, 2.5, 0.7]
    w = np.linspace(0, 1.0, 300)
    c = fit_mcr_cubic(np.concatenate([w, -w]), np.concatenate([mcr_cubic(w, coef)] * 2))
    np.testing.assert_allclose(c.coef, coef, rtol=1e-8, atol=1e-9)
    assert c.rmse < 1e-9
    rng = np.random.default_rng(1)
    y = mcr_cubic(w, coef) + rng.normal(0, 0.02, w.size)
    c2 = fit_mcr_cubic(w, y)
    assert all(abs(a - b) < 4 * e for a, b, e in zip(c2.coef, coef, c2.stderr))
    assert noise_std(w, y, c2) == pytest.approx(0.02, rel=0.15)


def test_fit_needs_samples():
    with pytest.raises(NotEnoughDataError):
        fit_mcr_exponential(np.zeros(3), np.ones(3))
    with pytest.raises(NotEnoughDataError):
        fit_mcr_exponential(np.zeros(20), np.ones(20))


@pytest.mark.parametrize("terrain", sorted(TERRAINS))
def test_vfr_imax_and_k_within_5_percent(terrain):
    # three sweeps (~70 s): one 23-s sweep gives K to ~2.6 % (1 sigma) on grass, too close to 5 %
    log, truth = simulate_robot("vfr", terrain=terrain, seed=11, duration=70.0)
    r = analyze_mcr(log)
    e = r.fits.exponential
    m = truth["mcr"]
    assert e.i_max == pytest.approx(m["i_max"], rel=0.05)
    assert e.k == pytest.approx(m["k"], rel=0.05)
    assert e.i0 == pytest.approx(m["i0"], abs=0.05)
    assert 0 < e.stderr["i_max"] < 0.05 * e.i_max and 0 < e.stderr["k"] < 0.05 * e.k
    assert r.segments >= 80
    for side in (r.fits_left, r.fits_right):
        assert side.exponential.i_max == pytest.approx(m["i_max"], rel=0.08)


def test_noise_feature_orders_terrains():
    noise = {t: analyze_mcr(simulate_robot("vfr", terrain=t, seed=3)[0]).noise_std
             for t in ("dirt", "gravel", "sand")}
    # gravel ~2x: the gyro-noise share (errors in |w|) is common to all three, so a bit less
    assert noise["gravel"] > 1.5 * max(noise["dirt"], noise["sand"])
    assert noise["dirt"] < noise["sand"] < noise["gravel"]


@pytest.mark.parametrize("terrain", sorted(TERRAINS))
def test_sand_signature_only_on_sand(terrain):
    log, _ = simulate_robot("vfr", terrain=terrain, seed=12)
    r = analyze_mcr(log)
    sf = r.slip_features
    assert sf["slip_high_freq"] < 0            # every terrain slips at high frequency
    if terrain == "sand":
        assert sf["slip_low_freq"] < 0 and sf["sand_signature"] == 1.0
    else:
        assert sf["slip_low_freq"] > 0 and sf["sand_signature"] == 0.0
    assert len(r.slip) >= 25
    assert all(p.direction in ("left", "right") for p in r.slip)


def test_by_speed_groups_follow_truth():
    log, truth = simulate_robot("vfr", terrain="dirt", speed=[0.1, 0.2, 0.4], seed=4,
                                effects=[("speed-dependence", {"exponent": 0.3})])
    r = analyze_mcr(log)
    assert [g["speed"] for g in r.by_speed] == pytest.approx([0.1, 0.2, 0.4])
    for g, t in zip(r.by_speed, truth["by_speed"]):
        assert g["fits"]["exponential"]["i_max"] == pytest.approx(t["i_max"], rel=0.05)
        assert g["segments"] >= 25
    imax = [g["fits"]["exponential"]["i_max"] for g in r.by_speed]
    assert imax[0] > imax[1] > imax[2]     # lower speed, more current


@pytest.mark.parametrize("manoeuvre,rel", [("spiral", 0.05), ("fsp", 0.12)])
def test_holds_fit(manoeuvre, rel):
    log, truth = simulate_robot(manoeuvre, terrain="pavement", seed=2)
    e = analyze_mcr(log).fits.exponential
    assert e.i_max == pytest.approx(truth["mcr"]["i_max"], rel=rel)
    assert e.k == pytest.approx(truth["mcr"]["k"], rel=2 * rel)


def test_husky_slow_currents():
    log, truth = simulate_robot("vfr", robot="husky", terrain="grass", seed=0, duration=90.0)
    r = analyze_mcr(log)
    e = r.fits.exponential
    assert e.i_max == pytest.approx(truth["mcr"]["i_max"], rel=0.1)
    assert e.k == pytest.approx(truth["mcr"]["k"], rel=0.15)


def test_samples_table_and_features():
    log, truth = simulate_robot("vfr", terrain="gravel", seed=1)
    df = mcr_samples(log)
    for col in ("t", "omega", "current", "speed", "side", "segment", "motor_temperature", "battery_voltage"):
        assert col in df.columns
    assert set(df["side"]) == {"l", "r"}
    assert (df["segment"] >= 0).all()
    fv = mcr_feature_vector(log)
    assert set(fv) == set(FEATURE_KEYS)
    assert all(isinstance(v, float) for v in fv.values())
    assert fv["i_max"] == pytest.approx(truth["mcr"]["i_max"], rel=0.05)
    wf = mcr_window_features(log, 5.0, overlap=0.5)
    assert list(wf.columns[:2]) == ["start_s", "end_s"] and set(FEATURE_KEYS) <= set(wf.columns)
    assert len(wf) >= 6
    assert np.nanmedian(wf["i_max"]) == pytest.approx(truth["mcr"]["i_max"], rel=0.2)


def _straight_log() -> Log:
    t = np.arange(0, 20, 0.01)
    rng = np.random.default_rng(0)
    lg = Log({}, "x", [], run="straight")
    lg.add("gyro_z", t, rng.normal(0, 0.003, t.size))
    lg.add("motor_current_l", t, 1 + rng.normal(0, 0.05, t.size))
    lg.add("motor_current_r", t, 1 + rng.normal(0, 0.05, t.size))
    return lg


def test_not_enough_turning():
    with pytest.raises(NotEnoughDataError, match="not enough turning"):
        analyze_mcr(_straight_log())
    lg = _straight_log()
    del lg.channels["motor_current_l"], lg.channels["motor_current_r"]
    with pytest.raises(ChannelMissingError):
        analyze_mcr(lg)
    # window features of a straight log: NaN rows, not an error
    wf = mcr_window_features(_straight_log(), 5.0)
    assert len(wf) == 3 and wf["i_max"].isna().all()   # full 5-s windows in 19.99 s
