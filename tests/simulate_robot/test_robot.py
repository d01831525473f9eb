"""Skid-steer robot simulator: manoeuvre programmes, physics directions, effects, determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.errors import UsageError
from terrainctl.io import load_log, write_log
from terrainctl.simulate.robot import EFFECTS, TERRAINS, simulate_robot

DEG = math.pi / 180.0


def _turning_mask(log, lo=0.3):
    g = log["gyro_z"]
    return g.t, np.abs(g.v) > lo


def _current_mean(log):
    return 0.5 * (log["motor_current_l"].v + log["motor_current_r"].v)


def test_vfr_command_follows_period_schedule():
    t0, dt = 2.0, 0.1
    log, truth = simulate_robot("vfr", seed=0, vfr_t0=t0, vfr_dt=dt, vfr_t_min=0.4)
    periods = np.array(truth["vfr"]["periods"])
    k = np.arange(periods.size)
    np.testing.assert_allclose(periods, t0 - k * dt, atol=1e-12)
    # the logged command: upward zero crossings are one period apart, shrinking by dt per cycle
    c = log["cmd_yaw_rate"]
    s = np.sign(c.v)
    nz = np.flatnonzero(s != 0)
    up = nz[1:][(s[nz][1:] > 0) & (s[nz][:-1] < 0)]
    t_up = c.t[up]
    measured = np.diff(t_up)[:8]           # periods of cycles 1..8 (10 Hz commands: +-0.1 s)
    np.testing.assert_allclose(measured, periods[1:9], atol=0.1 + 1e-9)
    slope = np.polyfit(np.arange(measured.size), measured, 1)[0]
    assert slope == pytest.approx(-dt, abs=0.02)
    # command resolution 1 deg/s, command rate 10 Hz, amplitude 45 deg/s
    q = c.v / DEG
    np.testing.assert_allclose(q, np.round(q), atol=1e-9)
    assert np.median(np.diff(c.t)) == pytest.approx(0.1)
    assert np.max(np.abs(q)) == pytest.approx(45.0, abs=0.5)


def test_rate_tracking_bandwidth_and_lag():
    log, truth = simulate_robot("vfr", seed=1)
    segs = truth["segments"]
    low = [abs(s["peak_rate"]) for s in segs if s["frequency_hz"] < 0.6]
    high = [abs(s["peak_rate"]) for s in segs if s["frequency_hz"] > 2.0]
    amp = truth["amplitude"]
    assert min(low) > 0.95 * amp            # followed well below the 1.5 Hz bandwidth
    assert all(h < 0.5 * amp for h in high)  # hardly followed far above it
    assert not any(s["followed"] for s in segs if s["frequency_hz"] > 2.0)


def test_same_seed_same_bytes(tmp_path):
    paths = []
    for i, seed in enumerate((7, 7, 8)):
        log, truth = simulate_robot("vfr", terrain="sand", seed=seed,
                                    effects=[("gyro-bias", {}), ("dropouts", {})])
        p = tmp_path / f"r{i}.csv"
        write_log(log, p, "csv", truth=truth)
        paths.append(p)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()


def test_csv_round_trip_with_sidecar(tmp_path):
    log, truth = simulate_robot("fsp", robot="husky", terrain="dirt", seed=3)
    p = tmp_path / "fsp.csv"
    write_log(log, p, "csv", truth=truth)
    back = load_log([p])
    for name in ("gyro_z", "motor_current_l", "wheel_speed_r", "cmd_yaw_rate"):
        np.testing.assert_allclose(back[name].t, log[name].t, atol=1e-9)
        np.testing.assert_allclose(back[name].v, log[name].v, rtol=1e-9, atol=1e-9)
    assert back.meta["truth"]["terrain"] == "dirt"
    assert back.meta["truth"]["robot"]["name"] == "husky"


def test_currents_are_instant_samples_and_the_log_says_so(tmp_path):
    """The simulated current is the model's value at the stamp, so the log declares the instant
    pairing (an owner knows how the robot's current sensor reports), and it survives a CSV file
    (the metadata file beside it); diagnose --selftest relies on it (docs/profiles.md)."""
    from terrainctl.io import log_metadata
    from terrainctl.log import Pairing
    from terrainctl.mcr.samples import pairing_of
    log, truth = simulate_robot("vfr", robot="husky", terrain="dirt", seed=2)
    assert pairing_of(log) == Pairing("instant", 0.0)
    p = tmp_path / "h.csv"
    write_log(log, p, "csv", truth=truth, metadata=log_metadata(log))
    assert pairing_of(load_log([p])) == Pairing("instant", 0.0)
    # noise-free check of the instant: the current with its noise switched off is the curve at
    # the true rate interpolated at the current stamps (the husky's hysteresis and breakaway
    # only act on falling rates and after rests: compare on rising, rolling samples)
    quiet, _ = simulate_robot("vfr", robot="husky", terrain="dirt", seed=2,
                              effects=[("noise", {"scale": 0.0})])
    tc = quiet["motor_current_l"].t
    mean = 0.5 * (quiet["motor_current_l"].v + quiet["motor_current_r"].v)
    w = np.interp(tc, quiet["gyro_z"].t, quiet["gyro_z"].v)
    rising = np.gradient(np.abs(w), tc) > 0.05
    tp = TERRAINS["dirt"]
    curve = 4.0 * (tp.i0 + tp.i_max * (1.0 - np.exp(-np.abs(w) / tp.k)))
    sel = rising & (tc > 3.0)
    # the side asymmetry cancels in the mean, and the gyro's noise is off with the rest
    assert np.median(np.abs(mean[sel] - curve[sel])) < 0.02 * float(np.median(curve[sel]))


def test_husky_wheel_topics_at_6_5_hz():
    log, _ = simulate_robot("vfr", robot="husky", seed=0)
    assert log["motor_current_l"].rate_hz == pytest.approx(6.5, rel=1e-6)
    assert log["gyro_z"].rate_hz == pytest.approx(100.0, rel=1e-6)


def test_hysteresis_lower_current_on_decreasing_rate():
    log, truth = simulate_robot("vfr", terrain="pavement", seed=2, effects=[("noise", {"scale": 0.01})])
    g = log["gyro_z"]
    w = np.abs(g.v)
    dw = np.gradient(w, g.t)
    i = _current_mean(log)
    band = (w > 0.3) & (w < 0.5)
    up = i[band & (dw > 0.3)].mean()
    down = i[band & (dw < -0.3)].mean()
    # decreasing |w| loses ~hysteresis (25 %) of the curve above I0
    m = truth["mcr"]
    curve = m["i_max"] * (1 - np.exp(-0.4 / m["k"]))
    assert up - down == pytest.approx(0.25 * curve, rel=0.2)


def test_breakaway_current_from_standstill():
    log, truth = simulate_robot("spiral", terrain="grass", seed=0, effects=[("noise", {"scale": 0.01})])
    i = _current_mean(log)
    t = log["motor_current_l"].t
    m = truth["mcr"]
    start = (t > 0.0) & (t < 0.3)
    later = (t > 1.0) & (t < 1.5)   # driving straight, breakaway decayed
    assert i[start].max() > m["i0"] + 0.7 * truth["robot"]["breakaway_current"]
    assert i[later].mean() == pytest.approx(m["i0"], abs=0.05)


def test_gravel_noise_twice_sand_and_dirt():
    assert TERRAINS["gravel"].noise >= 1.9 * max(TERRAINS["sand"].noise, TERRAINS["dirt"].noise)
    assert TERRAINS["dirt"].noise == min(TERRAINS[t].noise for t in ("dirt", "gravel", "sand"))


@pytest.mark.parametrize("terrain,sign_low", [("sand", -1), ("grass", 1), ("pavement", 1)])
def test_slip_skid_in_encoder_signals(terrain, sign_low):
    log, truth = simulate_robot("vfr", terrain=terrain, seed=4, effects=[("noise", {"scale": 0.01})])
    g = log["gyro_z"]
    odo = np.interp(g.t, log["odom_yaw_rate"].t, log["odom_yaw_rate"].v)
    for seg in truth["segments"]:
        if not seg["followed"]:
            continue
        m = np.abs(g.t - seg["end_s"]) <= 0.05
        d = np.sign(seg["peak_rate"]) * np.mean(g.v[m] - odo[m])
        s = TERRAINS[terrain].slip_ratio(seg["frequency_hz"])
        if seg["frequency_hz"] < 1.0:
            # above ~1 Hz the lagging peak falls in the next (faster) command cycle
            assert d == pytest.approx(abs(seg["peak_rate"]) * s, abs=0.012)
        if seg["frequency_hz"] < 0.6:
            assert np.sign(d) == sign_low
        if seg["frequency_hz"] > 1.3:
            assert d < 0   # every terrain slips at high frequency


def _turning_current(log, lo=0.3):
    g = log["gyro_z"]
    w = np.interp(log["motor_current_l"].t, g.t, g.v)
    sel = np.abs(w) > lo
    return _current_mean(log)[sel], np.abs(w[sel])


def test_effect_speed_dependence_lower_speed_more_current():
    log, truth = simulate_robot("vfr", speed=[0.1, 0.4], seed=0,
                                effects=[("speed-dependence", {"exponent": 0.3})])
    g = {b["speed"]: b for b in truth["by_speed"]}
    assert g[0.1]["i_max"] / g[0.4]["i_max"] == pytest.approx(4 ** 0.3, rel=1e-9)
    i = _current_mean(log)
    t = log["motor_current_l"].t
    w = np.abs(np.interp(t, log["gyro_z"].t, log["gyro_z"].v))
    turn = w > 0.5
    slow = i[turn & (t < g[0.1]["end_s"])].mean()
    fast = i[turn & (t >= g[0.4]["start_s"])].mean()
    assert slow > fast + 0.3


def test_effect_viscous_adds_c_times_rate():
    base, _ = simulate_robot("vfr", seed=5)
    visc, _ = simulate_robot("vfr", seed=5, effects=[("viscous", {"c": 0.5})])
    w = np.abs(np.interp(base["motor_current_l"].t, base["gyro_z"].t, base["gyro_z"].v))
    diff = _current_mean(visc) - _current_mean(base)
    sel = w > 0.2
    # same seed, same noise: the difference is the viscous term itself (gyro noise only)
    np.testing.assert_allclose(diff[sel], 0.5 * w[sel], atol=0.02)


def test_effect_temperature_torque_raises_current():
    base, _ = simulate_robot("vfr", seed=6)
    hot, truth = simulate_robot("vfr", seed=6, effects=[("temperature-torque", {"alpha": -0.004, "start": 60.0})])
    temp = hot["motor_temperature"].v
    ratio = _current_mean(hot) / _current_mean(base)
    expected = 1.0 / (1.0 - 0.004 * (temp - 25.0))
    sel = _current_mean(base) > 1.0
    np.testing.assert_allclose(ratio[sel], expected[sel], rtol=0.05)
    assert np.median(ratio[sel]) > 1.1


def test_effect_dynamics_more_current_on_rising_rate():
    base, _ = simulate_robot("vfr", seed=7, effects=[("noise", {"scale": 0.01})])
    dyn, _ = simulate_robot("vfr", seed=7, effects=[("noise", {"scale": 0.01}), ("dynamics", {"inertia": 0.08})])
    g = base["gyro_z"]
    w = g.v
    rising = np.sign(w) * np.gradient(w, g.t)
    diff = _current_mean(dyn) - _current_mean(base)
    assert diff[rising > 1.0].mean() > 0.05
    assert diff[rising < -1.0].mean() < -0.05


def test_effect_gyro_bias_noise_dropouts_clock_offset():
    base, _ = simulate_robot("vfr", seed=8)
    biased, _ = simulate_robot("vfr", seed=8, effects=[("gyro-bias", {"bias": 0.02, "drift": 0.0})])
    np.testing.assert_allclose(biased["gyro_z"].v - base["gyro_z"].v, 0.02, atol=1e-12)

    noisy, _ = simulate_robot("vfr", seed=8, effects=[("noise", {"scale": 3.0})])
    from terrainctl.segment.phases import white_noise_std
    r = white_noise_std(noisy["gyro_z"].v) / white_noise_std(base["gyro_z"].v)
    assert r == pytest.approx(3.0, rel=0.15)

    dropped, truth = simulate_robot("vfr", seed=8, duration=120.0,
                                    effects=[("dropouts", {"rate": 10.0, "duration": 0.5})])
    gaps = dropped["gyro_z"].gaps()
    assert len(gaps) >= 5
    assert len(truth["dropouts"]["imu"]) >= len(gaps)
    assert dropped["gyro_z"].n < 0.97 * int(truth["duration_s"] * 100)

    shifted, truth = simulate_robot("vfr", seed=8, effects=[("clock-offset", {"offset": 0.07})])
    assert truth["clock_offset_s"] == 0.07
    np.testing.assert_allclose(shifted["gyro_z"].t - base["gyro_z"].t, 0.07, atol=1e-12)
    np.testing.assert_allclose(shifted["motor_current_l"].t, base["motor_current_l"].t)


def test_speed_groups_and_long_duration():
    log, truth = simulate_robot("vfr", speed=[0.1, 0.2, 0.4], seed=0)
    assert [g["speed"] for g in truth["by_speed"]] == [0.1, 0.2, 0.4]
    cs = log["cmd_speed"]
    for g in truth["by_speed"]:
        m = (cs.t >= g["start_s"]) & (cs.t < g["end_s"])
        assert np.all(cs.v[m] == g["speed"])
    long, t2 = simulate_robot("vfr", duration=600.0, seed=0)
    assert long.duration_s == pytest.approx(600.0, abs=0.02)
    assert len(t2["segments"]) > 10 * len(truth["segments"]) / 3


def test_truth_contents():
    _, truth = simulate_robot("vfr", terrain="gravel", seed=0, effects=[("viscous", {})])
    for key in ("mcr", "by_speed", "effects", "segments", "terrain_intervals", "geometry", "vfr"):
        assert key in truth
    assert truth["effects"] == [{"name": "viscous", "params": EFFECTS["viscous"]}]
    assert {iv["side"] for iv in truth["terrain_intervals"]} == {"l", "r"}
    assert truth["mcr"]["i_max"] == TERRAINS["gravel"].i_max
    json.dumps(truth)


def test_bad_inputs():
    with pytest.raises(UsageError):
        simulate_robot("vfr", effects=[("bulldozing", {})])
    with pytest.raises(UsageError):
        simulate_robot("vfr", effects=[("viscous", {"nope": 1.0})])
    with pytest.raises(UsageError):
        simulate_robot("vfr", terrain="lava")
    with pytest.raises(UsageError):
        simulate_robot("zigzag")
    with pytest.raises(UsageError):
        simulate_robot("vfr", speed=[0.1, -0.2])


def test_cli_simulate_vfr_fsp_spiral(tmp_path):
    runner = CliRunner()
    for m in ("vfr", "fsp", "spiral"):
        out = tmp_path / f"{m}.csv"
        res = runner.invoke(app, ["simulate", m, "--terrain", "sand", "--speed", "0.1,0.2",
                                  "--effect", "gyro-bias:bias=0.01", "-o", str(out), "--seed", "3"])
        assert res.exit_code == 0, res.output
        truth = json.loads((tmp_path / f"{m}.csv.truth.json").read_text())
        assert truth["manoeuvre"] == m and truth["speeds"] == [0.1, 0.2]
        assert truth["effects"][0]["params"]["bias"] == 0.01
    res = runner.invoke(app, ["simulate", "vfr", "--effect", "lava", "-o", str(tmp_path / "x.csv")])
    assert res.exit_code == 2
    assert "Traceback" not in res.output
