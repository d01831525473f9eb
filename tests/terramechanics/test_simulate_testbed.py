"""Testbed simulator: effects move the signals in the documented direction and size, noise is
AR(1) of the stated size, same seed -> same bytes, round trip through the CSV reader."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrainctl.errors import UsageError
from terrainctl.io import load_log, write_log
from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics import effects as fx

QUIET = [("noise", {"level": 0.0})]
KW = dict(loads=(30.0, 90.0), duration=20.0, rate_hz=10.0, seed=7)


def sim(effects=(), **kw):
    args = dict(KW)
    args.update(kw)
    log, truth = simulate_testbed("dry_sand", effects=list(QUIET) + list(effects), **args)
    return log, truth


def v(log, name):
    return log[name].v.astype(float)


def test_bulldozing_lowers_dp_by_the_bekker_term():
    base, _ = sim()
    eff, truth = sim([("bulldozing", {"scale": 0.2})])
    z = v(base, "sinkage")
    dd = v(eff, "drawbar_pull") - v(base, "drawbar_pull")
    s = truth["soil"]
    expected = -0.2 * fx.bulldozing_resistance_simple(z, s["c"], s["phi"], s["gamma"], 0.1)
    assert np.all(dd < 0)
    assert np.allclose(dd, expected, rtol=1e-9)
    assert np.corrcoef(dd, z)[0, 1] < -0.9          # grows with sinkage
    assert np.allclose(v(eff, "wheel_torque"), v(base, "wheel_torque"))


def test_slip_sinkage_raises_sinkage_with_slip():
    base, _ = sim()
    eff, _ = sim([("slip-sinkage", {})])
    i = 1 - v(base, "carriage_speed") / (0.1 * v(base, "wheel_omega"))
    ratio = v(eff, "sinkage") / v(base, "sinkage")
    assert np.allclose(ratio, (1 + i) / (1 - 0.5 * i), rtol=1e-9)
    lin, _ = sim([("slip-sinkage", {"S": 0.5})])
    assert np.allclose(v(lin, "sinkage") / v(base, "sinkage"), 1 + 0.5 * i, rtol=1e-9)


def test_grouser_raises_torque_and_ripples_at_n_omega():
    base, _ = sim()
    taller, _ = sim([("grouser", {"ripple": 0.0})])
    assert np.all(v(taller, "wheel_torque") > v(base, "wheel_torque"))
    flat, _ = sim([("grouser", {"height": 0.0, "ripple": 0.05, "count": 12})])
    rel = v(flat, "wheel_torque") / v(base, "wheel_torque") - 1
    t, om = base["wheel_omega"].t, v(base, "wheel_omega")
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (om[1:] + om[:-1]) * np.diff(t))])
    assert np.allclose(rel, 0.05 * np.sin(12 * psi), atol=1e-9)


def test_temperature_torque_needs_more_current_when_hot():
    base, _ = sim()
    hot, truth = sim([("temperature-torque", {"alpha": -0.002})])
    temp = v(hot, "motor_temperature")
    di = v(hot, "motor_current") - v(base, "motor_current")
    assert temp.max() > truth["thermal"]["ambient"] + 2          # the motor heats with I^2
    assert np.all(di >= -1e-12)
    assert np.corrcoef(di, temp)[0, 1] > 0.5
    # torque sensor unaffected; the current-to-torque map at the nominal K_t now reads high
    assert np.allclose(v(hot, "wheel_torque"), v(base, "wheel_torque"))


def test_rate_shear_strengthens_fast_shear_and_weakens_slow():
    base, _ = sim()
    eff, _ = sim([("rate-shear", {"beta": 0.05, "v_ref": 0.01})])
    om = v(base, "wheel_omega")
    i = 1 - v(base, "carriage_speed") / (0.1 * om)
    vs = 0.1 * om * i
    dT = v(eff, "wheel_torque") - v(base, "wheel_torque")
    assert np.all(dT[vs > 0.015] > 0)
    assert np.all(dT[vs < 0.007] < 0)


def test_dynamics_adds_inertia_torque():
    base, _ = sim(sweep="steps")
    eff, _ = sim([("dynamics", {"inertia": 0.08})], sweep="steps")
    dT = v(eff, "wheel_torque") - v(base, "wheel_torque")
    runs = eff["run"].v
    for r in np.unique(runs):
        m = runs == r
        expect = 0.08 * np.gradient(v(base, "wheel_omega")[m], base["wheel_omega"].t[m])
        assert np.allclose(dT[m], expect, atol=1e-12)
    assert np.abs(dT).max() > 0.01   # speed steps make it visible


def test_sensor_noise_is_ar1_of_the_stated_size():
    log, truth = simulate_testbed("sandy_loam", seed=3, duration=120, loads=(50.0,))
    e = v(log, "carriage_speed") - truth["carriage_speed"]
    sd = truth["noise"]["sd"]["carriage_speed"]
    rho = truth["noise"]["rho"]
    assert np.std(e) == pytest.approx(sd, rel=0.25)
    lag1 = np.corrcoef(e[1:], e[:-1])[0, 1]
    assert lag1 == pytest.approx(rho, abs=0.06)


def test_same_seed_same_bytes_and_round_trip(tmp_path):
    a, ta = simulate_testbed("clayey_soil", seed=5, loads=(40.0, 100.0), duration=10)
    b, tb = simulate_testbed("clayey_soil", seed=5, loads=(40.0, 100.0), duration=10)
    c, _ = simulate_testbed("clayey_soil", seed=6, loads=(40.0, 100.0), duration=10)
    pa, pb, pc = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    write_log(a, pa, "csv", truth=ta)
    write_log(b, pb, "csv", truth=tb)
    write_log(c, pc, "csv")
    assert pa.read_bytes() == pb.read_bytes()
    assert (tmp_path / "a.csv.truth.json").read_bytes() == (tmp_path / "b.csv.truth.json").read_bytes()
    assert pa.read_bytes() != pc.read_bytes()
    back = load_log([pa])
    for name in ("normal_load", "wheel_torque", "sinkage", "drawbar_pull", "motor_current"):
        assert np.allclose(back[name].v.astype(float), a[name].v.astype(float), rtol=1e-9, atol=1e-12)
    assert list(np.unique(back["run"].v)) == ["run01", "run02"]
    assert back.meta["truth"]["soil"]["c"] == pytest.approx(4140.0)
    assert back.meta["truth"]["c1"] != 0.43      # truth theta_m coefficients are not textbook


def test_truth_sidecar_holds_what_scoring_needs():
    _, truth = simulate_testbed("dry_sand", effects=[("bulldozing", {"scale": 0.3})], duration=5)
    assert truth["wheel"] == {"radius": 0.1, "width": 0.1}
    assert truth["effects"] == [{"name": "bulldozing", "params": {"scale": 0.3, "full": 0.0}}]
    assert set(truth["noise"]["sd"]) >= {"normal_load", "wheel_torque", "sinkage", "drawbar_pull"}
    assert truth["current_to_torque"]["kt"] > 0
    assert [r["load_n"] for r in truth["runs"]][:2] == [20.0, 35.0]


@pytest.mark.parametrize("kw", [dict(rate_hz=50), dict(effects=[("wobble", {})]),
                                dict(effects=[("grouser", {"colour": 1.0})]),
                                dict(loads=(1e6,)), dict(slip_range=(0.5, 0.2)),
                                {"loads": (30.0, 90.0), "run_speeds": (0.05,)},
                                {"loads": (30.0, 90.0), "run_speeds": (0.05, 0.0)}])
def test_bad_options_are_usage_errors(kw):
    with pytest.raises(UsageError):
        simulate_testbed("dry_sand", duration=5, **kw)


def test_each_run_at_its_own_carriage_speed():
    log, truth = sim(run_speeds=(0.02, 0.1))
    V, run = v(log, "carriage_speed"), log["run"].v
    for label, speed in zip(("run01", "run02"), (0.02, 0.1)):
        assert np.allclose(V[run == label], speed)   # noise level 0
    assert truth["carriage_speed"] == [0.02, 0.1]
    # the wheel turns five times faster at the same slip programme
    w = v(log, "wheel_omega")
    assert np.median(w[run == "run02"]) / np.median(w[run == "run01"]) == pytest.approx(5.0, rel=0.02)


def test_bearing_capacity_and_bulldozing_sanity():
    nc, nq, ng = fx.bearing_capacity_factors(np.array([1e-9, math.radians(30)]))
    assert nc[0] == pytest.approx(math.pi + 2, rel=1e-6)
    assert nq[1] == pytest.approx(18.40, rel=1e-3)
    z = np.array([0.0, 0.005, 0.01, 0.02])
    full = fx.bulldozing_resistance(z, 1000.0, math.radians(30), 15000.0, 0.1, 0.1)
    simple = fx.bulldozing_resistance_simple(z, 1000.0, math.radians(30), 15000.0, 0.1)
    assert full[0] == 0 and simple[0] == 0
    assert np.all(np.diff(full) > 0) and np.all(np.diff(simple) > 0)


@pytest.mark.parametrize("fmt,name", [("mcap", "tb.mcap"), ("mcap-json", "tb.json.mcap"),
                                      ("bag", "tb.bag"), ("ros2", "tb_ros2")])
def test_every_format_reads_back_to_the_same_samples(tmp_path, fmt, name):
    from terrainctl.terramechanics.samples import testbed_samples
    log, truth = simulate_testbed("sandy_loam", seed=2, loads=(40.0, 90.0), duration=8)
    path = tmp_path / name
    write_log(log, path, fmt, truth=truth)
    back = load_log([path])
    a, b = testbed_samples(log), testbed_samples(back)
    assert b.n == a.n
    for k in ("W", "T", "z", "slip", "dp"):
        assert np.allclose(getattr(b, k), getattr(a, k), rtol=1e-6, atol=1e-9)
    assert sorted(set(b.run)) == ["run01", "run02"]


def test_runs_of_several_logs_stay_distinct():
    from terrainctl.terramechanics.samples import concat_samples, testbed_samples
    a, _ = simulate_testbed("sandy_loam", seed=2, loads=(40.0,), duration=5)
    b, _ = simulate_testbed("sandy_loam", seed=3, loads=(60.0,), duration=5)
    a.run, b.run = "A", "B"
    s = concat_samples([testbed_samples(a), testbed_samples(b)])
    assert sorted(set(s.run)) == ["A:run01", "B:run01"]
    assert s.n == 100 and s.n_total == 100
