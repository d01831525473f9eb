"""Increasing-rate phase detection against the simulator's true half-cycle boundaries."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.errors import ChannelMissingError, NotEnoughDataError, UsageError
from terrainctl.log import Log
from terrainctl.segment import fixed_windows, segment_log
from terrainctl.simulate.robot import simulate_robot


def _score(log, truth, tol, skip_gaps=()):
    res = segment_log(log)
    kept = [d for d in res.segments if d.kept]
    followed = [s for s in truth["segments"] if s["followed"]
                and not any(a - 0.1 <= s["end_s"] and s["start_s"] <= b + 0.1 for a, b in skip_gaps)]
    hits = sum(any(abs(d.start_s - s["start_s"]) <= tol and abs(d.end_s - s["end_s"]) <= tol
                   for d in kept) for s in followed)
    return hits / len(followed), res, followed


@pytest.mark.parametrize("terrain,seed", [("grass", 0), ("gravel", 1), ("sand", 2), ("pavement", 3)])
def test_vfr_half_cycles_found_within_one_sample(terrain, seed):
    log, truth = simulate_robot("vfr", terrain=terrain, seed=seed)
    frac, res, followed = _score(log, truth, tol=1.0 / truth["rate_hz"])
    assert len(followed) >= 25
    assert frac >= 0.95
    # both directions, alternating, with the command frequency of each half cycle
    kept = [d for d in res.segments if d.kept]
    assert {d.direction for d in kept} == {"left", "right"}
    for d in kept:
        match = min(truth["segments"], key=lambda s: abs(s["start_s"] - d.start_s))
        assert d.frequency_hz == pytest.approx(match["frequency_hz"], rel=0.15)
        assert np.sign(d.peak_rate) == np.sign(match["peak_rate"])
        assert abs(d.peak_rate) == pytest.approx(abs(match["peak_rate"]), abs=0.01)
        assert d.speed == pytest.approx(0.1)


def test_vfr_boundaries_over_seeds_and_husky():
    hits = total = 0
    for seed in range(20, 26):
        log, truth = simulate_robot("vfr", terrain="dirt", seed=seed)
        frac, _, followed = _score(log, truth, tol=1.0 / truth["rate_hz"])
        hits += frac * len(followed)
        total += len(followed)
    assert hits / total >= 0.95
    # Husky: 1 Hz bandwidth, currents at 6.5 Hz (detection smoothed over a current period)
    log, truth = simulate_robot("vfr", robot="husky", terrain="grass", seed=3)
    frac, res, followed = _score(log, truth, tol=1.0 / truth["rate_hz"])
    assert len(followed) >= 20 and frac >= 0.95


def test_cycles_not_followed_are_rejected():
    log, truth = simulate_robot("vfr", seed=0, vfr_t_min=0.25)
    res = segment_log(log)
    amp = truth["amplitude"]
    for d in res.segments:
        if d.kept:
            assert abs(d.peak_rate) > 0.3 * amp
    weak = [d for d in res.segments if not d.kept and "not followed" in d.reason]
    assert weak, "the high-frequency cycles the robot cannot follow must be reported as rejected"


@pytest.mark.parametrize("effect", [("noise", {"scale": 2.0}), ("gyro-bias", {"bias": 0.03, "drift": 3e-4})])
def test_robust_to_noise_and_bias(effect):
    log, truth = simulate_robot("vfr", terrain="gravel", seed=5, effects=[effect])
    tol = (2.0 if effect[0] == "noise" else 1.0) / truth["rate_hz"]
    frac, res, _ = _score(log, truth, tol=tol)
    assert frac >= 0.9
    if effect[0] == "gyro-bias":
        assert res.bias == pytest.approx(0.03, abs=0.002)


def test_robust_to_dropouts():
    log, truth = simulate_robot("vfr", seed=6, duration=60.0,
                                effects=[("dropouts", {"rate": 10.0, "duration": 0.3})])
    gaps = log["gyro_z"].gaps()
    assert gaps
    frac, res, _ = _score(log, truth, tol=0.01, skip_gaps=gaps)
    assert frac >= 0.9
    for d in res.segments:
        if d.kept:  # a kept phase never spans a message gap
            assert not any(d.start_s < b and a < d.end_s for a, b in gaps)


def test_speed_groups_and_direction():
    log, truth = simulate_robot("vfr", seed=0, speed=[0.1, 0.3])
    res = segment_log(log)
    speeds = sorted({round(d.speed, 2) for d in res.segments if d.kept})
    assert speeds == [0.1, 0.3]


def test_fsp_holds():
    log, truth = simulate_robot("fsp", seed=0)
    res = segment_log(log)
    assert res.kind == "hold"
    kept = res.kept()
    assert len(kept) == len(truth["holds"])
    for d, h in zip(kept, truth["holds"]):
        assert d.direction == h["direction"]
        assert d.peak_rate == pytest.approx(h["command_rate"], abs=0.02)


def test_gyro_only_log_and_missing_gyro():
    log, _ = simulate_robot("vfr", seed=0)
    g = log["gyro_z"]
    only = Log({}, "x", [])
    only.add("gyro_z", g.t, g.v)
    res = segment_log(only)
    assert sum(d.kept for d in res.segments) >= 28
    with pytest.raises(ChannelMissingError):
        segment_log(Log({}, "x", []))
    with pytest.raises(UsageError):
        segment_log(only, kind="zigzag")
    tiny = Log({}, "x", [])
    tiny.add("gyro_z", np.arange(5.0), np.zeros(5))
    with pytest.raises(NotEnoughDataError):
        segment_log(tiny)


def test_fixed_windows():
    t = np.arange(0, 10.001, 0.01)
    w = fixed_windows(t, 2.0, 0.5)
    assert w.shape == (9, 2)
    np.testing.assert_allclose(w[:, 1] - w[:, 0], 2.0)
    np.testing.assert_allclose(np.diff(w[:, 0]), 1.0)
    assert w[-1, 1] <= t[-1] + 1e-9
    assert fixed_windows(t, 20.0).shape == (0, 2)
    with pytest.raises(UsageError):
        fixed_windows(t, 0.0)
    with pytest.raises(UsageError):
        fixed_windows(t, 1.0, 1.0)
