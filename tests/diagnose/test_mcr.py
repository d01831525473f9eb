"""MCR model: planted speed dependence / viscous / temperature-torque are named and recovered;
an effect outside the registry (battery sag) is "unexplained-structure" naming battery_voltage,
and a user effects file for it is accepted and lowers the error."""

from __future__ import annotations

import pytest

from terrainctl.diagnose import diagnose
from terrainctl.diagnose.selftest import BATTERY_EFFECT_FILE, battery_sag_logs, robot_logs


def _named_and_improves(res, name):
    assert res.verdict == "missing-effect", res.message
    assert res.effect == name and res.candidates[0].name == name
    before = res.selection.base.metrics["current"].heldout_rmse
    after = res.selection.final.metrics["current"].heldout_rmse
    assert after < before
    return res.candidates[0]


def test_speed_dependence_named_and_exponent_recovered():
    res = diagnose(robot_logs(1, effects=[("speed-dependence", {})]), "mcr", max_steps=1)
    c = _named_and_improves(res, "speed-dependence")
    # truth: I_max (v_ref/v)^0.3; speed is constant within a run, so the test is cluster-by-run
    assert c.test_kind == "cluster-by-run"
    assert abs(c.params["a"] - 0.3) < 0.06


@pytest.mark.slow
def test_viscous_named_when_rates_saturate():
    # 80 deg/s amplitude: the curve saturates, so b|w| is not absorbed by I_max and K_w
    res = diagnose(robot_logs(1, effects=[("viscous", {})], amplitude=1.4), "mcr", max_steps=1)
    c = _named_and_improves(res, "viscous")
    assert abs(c.params["b"] - 0.6) < 0.15


@pytest.mark.slow
def test_temperature_torque_named_with_runs_at_different_temperatures():
    res = diagnose(robot_logs(1, effects=[("temperature-torque", {})],
                              temperature_starts=[30, 40, 50, 60, 70, 80]), "mcr", max_steps=1)
    c = _named_and_improves(res, "temperature-torque")
    # the simulator's K_t = K_t0 (1 + alpha (Theta - 25)) with alpha -0.004: the same alpha
    assert abs(c.params["alpha"] + 0.004) < 0.001


@pytest.fixture(scope="module")
def battery_logs():
    return battery_sag_logs(1)


def test_battery_sag_is_unexplained_structure(battery_logs):
    res = diagnose(battery_logs, "mcr", max_steps=2)
    assert res.verdict == "unexplained-structure", res.message
    assert "battery_voltage" in res.residual_structure.variables
    assert "battery_voltage" in res.message
    assert res.effect is None or res.effect != "battery-sag"


def test_user_effect_file_is_accepted_and_lowers_error(battery_logs, tmp_path):
    f = tmp_path / "battery_effect.py"
    f.write_text(BATTERY_EFFECT_FILE)
    res = diagnose(battery_logs, "mcr", effects_files=[f], max_steps=2)
    c = _named_and_improves(res, "battery-sag")
    assert c.heldout_rmse_change < -0.2
    assert res.residual_structure.r2_cv < 0.15
    # I V = const gives I = I_MCR * 13 / V ~ I_MCR (1 + (13 - V)/13): a ~ 0.08-0.1
    assert 0.05 < c.params["a"] < 0.13


def test_no_effect_no_alarm_mcr():
    res = diagnose(robot_logs(5), "mcr", max_steps=1)
    assert res.verdict == "no-missing-effect", res.message


def test_husky_null_whose_currents_were_paired_with_a_period_mean_is_no_false_alarm():
    """Selftest null seed 10002 (a Husky on dirt, 6.5 Hz currents): its currents are instant
    samples, and paired with the gyro averaged over their period (4 % attenuation of a 1 Hz
    turn) it named temperature-torque (held-out gain 4.7 %). The simulator now declares the
    instant pairing, as an owner would in a profile or metadata file."""
    from terrainctl.diagnose.selftest import _mcr_case
    logs, akw = _mcr_case(10002, None)
    assert logs[0].meta["metadata"]["vehicle"] == "husky"
    res = diagnose(logs, "mcr", max_steps=1, seed=0, **akw)
    assert res.verdict == "no-missing-effect", res.message
