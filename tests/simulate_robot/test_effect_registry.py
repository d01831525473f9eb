"""The robot simulator's effect registry: every effect has a hook at a known stage, the order
the user names effects in does not change a log's bytes, an effect changes only the signals its
stage reaches, and the same-seed noise of every other signal is left as it was."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.simulate.robot import simulate_robot
from terrainctl.simulate.robot_effects import EFFECTS, REGISTRY, STAGES

# Which recorded channels each stage may change (a stage reaches the ones downstream of it).
CURRENT_SIDE = {"motor_current_l", "motor_current_r", "motor_temperature", "battery_voltage"}
REACHES = {
    "i_max": CURRENT_SIDE, "current": CURRENT_SIDE, "torque": CURRENT_SIDE,
    # temperature-offset also sets the motor's start temperature ("start")
    "sensor": CURRENT_SIDE,
    "gyro_bias": {"gyro_z"},
}


def _run(effects, seed=3):
    return simulate_robot("vfr", terrain="dirt", seed=seed, duration=20.0,
                          effects=[(e, {}) for e in effects])


def test_every_effect_has_a_hook_at_a_known_stage():
    assert set(REGISTRY) == set(EFFECTS)
    for name, spec in REGISTRY.items():
        assert spec.stage in STAGES, name
        assert callable(spec.apply)
        assert dict(spec.defaults) == EFFECTS[name]


def test_effect_order_does_not_change_the_bytes():
    names = list(EFFECTS)
    a, ta = _run(names)
    b, tb = _run(names[::-1])
    assert set(a.channels) == set(b.channels)
    for ch in a.channels:
        assert a[ch].t.tobytes() == b[ch].t.tobytes(), ch
        assert a[ch].v.tobytes() == b[ch].v.tobytes(), ch
    # the truth lists the effects in the order given, with the same parameters
    assert [e["name"] for e in tb["effects"]] == [e["name"] for e in ta["effects"]][::-1]


@pytest.mark.parametrize("name", [n for n, s in REGISTRY.items() if s.stage in REACHES])
def test_an_effect_changes_only_what_its_stage_reaches(name):
    base, _ = _run([])
    log, _ = _run([name])
    changed = {ch for ch in base.channels
               if base[ch].v.dtype != object and not np.array_equal(base[ch].v, log[ch].v)}
    assert changed, f"{name} changed nothing"
    assert changed <= REACHES[REGISTRY[name].stage], (name, changed)
