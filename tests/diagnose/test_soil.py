"""Soil (Wong–Reece) model: planted bulldozing is named, --with lowers the error and moves
c, phi toward the truth; no planted effect gives no alarm."""

from __future__ import annotations

import math

import pytest

from terrainctl.diagnose import diagnose
from terrainctl.simulate.testbed import simulate_testbed

# 8 runs x 15 s at 10 Hz: 1200 samples, enough for all three gates, quick enough for CI.
SIM = dict(duration=15.0, rate_hz=10.0)


@pytest.fixture(scope="module")
def bulldozing_result():
    log, truth = simulate_testbed(seed=11, effects=[("bulldozing", {})], **SIM)
    return diagnose([log], "soil", with_=["bulldozing"], max_steps=1), truth


@pytest.fixture(scope="module")
def bulldozing_screen():
    log, truth = simulate_testbed(seed=12, effects=[("bulldozing", {})], **SIM)
    return diagnose([log], "soil", max_steps=1), truth


def test_bulldozing_named_first(bulldozing_screen):
    res, _ = bulldozing_screen
    assert res.verdict == "missing-effect"
    assert res.effect == "bulldozing"
    assert res.candidates[0].name == "bulldozing" and res.candidates[0].accepted
    assert res.candidates[0].heldout_rmse_change < -0.2
    assert "--with bulldozing" in res.message


def test_with_bulldozing_lowers_error_and_recovers_truth(bulldozing_result):
    res, truth = bulldozing_result
    before, after = res.baseline, res.after
    assert after["heldout_rmse"] < 0.75 * before["heldout_rmse"]
    c_true, phi_true = truth["soil"]["c"], truth["soil"]["phi"]
    # without the term c and phi absorb the resistance (docs/diagnose.md: c up to its bound)
    err_before = abs(before["params"]["phi"] - phi_true)
    err_after = abs(after["params"]["phi"] - phi_true)
    assert err_after < err_before
    assert err_after < math.radians(1.5)
    assert abs(after["params"]["c"] - c_true) < 0.3 * c_true
    scale = after["params"]["bulldozing.scale"]
    assert abs(scale - 0.1) < 0.03          # the simulator's default scale
    assert res.verdict == "no-missing-effect"
    # the re-screen lists the other registry effects, none accepted
    assert {c.name for c in res.candidates} == {"slip-sinkage", "grouser", "rate-shear",
                                                 "temperature-torque", "dynamics"}
    assert not any(c.accepted for c in res.candidates)
    shifts = {s["name"]: s for s in res.shifts}
    assert shifts["bulldozing.scale"]["before"] is None


def test_no_effect_no_alarm():
    log, _ = simulate_testbed(seed=13, **SIM)
    res = diagnose([log], "soil", max_steps=1)
    assert res.verdict == "no-missing-effect", res.message
    assert res.effect is None
    assert res.residual_structure.r2_cv < 0.15
