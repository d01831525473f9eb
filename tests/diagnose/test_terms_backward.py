"""After a term: registry proxies are dropped (diagnose/backward.py); per-run offsets are the
library's last candidate (diagnose/offsets.py)."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose import diagnose
from terrainctl.diagnose.selftest import SPEEDS, robot_logs
from terrainctl.simulate.robot import simulate_robot
from terrainctl.simulate.testbed import simulate_testbed

TEMPERATURE_TERM = "current += b*(motor_temperature - 25)"


def temperature_offset_logs(seed: int) -> list:
    """Six VFR runs whose current reads b (Theta - 25 degC) high, starting at 30-80 degC (the
    case of benchmarks/term_proposal.py)."""
    logs = []
    for k, t0 in enumerate((30.0, 40.0, 50.0, 60.0, 70.0, 80.0)):
        log, _ = simulate_robot(seed=seed * 100 + k, speed=SPEEDS[k],
                                effects=[("temperature-offset", {"start": t0})])
        log.run = f"vfr{k + 1:02d}"
        logs.append(log)
    return logs


@pytest.fixture(scope="module")
def temperature_logs():
    return temperature_offset_logs(505)


def test_proposed_term_drops_the_registry_proxy(temperature_logs):
    """Seed 505: the multiplicative temperature-torque passes the registry's gates first (it
    stands in for the additive offset); given the proposed offset term it no longer does."""
    d = diagnose(temperature_logs, "mcr", max_steps=1, propose=True).to_dict()
    prop = d["proposal"]
    assert d["proposed_terms"][0]["channels"] == ["motor_temperature"]
    assert [e["name"] for e in prop["dropped_effects"]] == ["temperature-torque"]
    assert d["selected"] == [] and d["effect"] is None
    assert d["verdict"] == "unexplained-structure"
    assert "dropped as its proxy: temperature-torque" in d["message"]
    row = next(c for c in d["candidates"] if c["name"] == "temperature-torque")
    assert not row["accepted"] and row["reason"].startswith("accepted, then dropped given")
    # before/after now compare the base model with the base model plus the term
    assert prop["heldout_rmse_before"] == pytest.approx(d["baseline"]["heldout_rmse"])
    assert prop["heldout_rmse_after"] < 0.5 * prop["heldout_rmse_before"]
    (pv,) = d["proposed_terms"][0]["params"].values()
    assert pv["ci"][0] < 0.01 < pv["ci"][1]


def test_with_term_screens_the_registry_given_the_term(temperature_logs):
    """--with-term puts the term in before the registry screen: the proxy is not accepted."""
    d = diagnose(temperature_logs, "mcr", max_steps=1, with_terms=[TEMPERATURE_TERM]).to_dict()
    assert "temperature-torque" not in d["selected"]
    assert d["verdict"] == "no-missing-effect"


@pytest.mark.slow
def test_slip_drag_term_drops_the_registry_proxy():
    """Seed 500 of the slip-drag case: dynamics passes first, the slip-velocity term replaces it."""
    log, _ = simulate_testbed(seed=500, effects=[("battery-sag", {"a": 0.0}), ("slip-drag", {})],
                              duration=15.0)
    d = diagnose([log], "soil", max_steps=1, propose=True).to_dict()
    assert "slip_velocity" in d["proposed_terms"][0]["channels"]
    assert [e["name"] for e in d["proposal"]["dropped_effects"]] == ["dynamics"]
    assert d["selected"] == []


def _shift_current(logs: list, offsets: list[float]) -> list:
    for log, off in zip(logs, offsets):
        for side in ("motor_current_l", "motor_current_r"):
            ch = log[side]
            log.add(side, ch.t, ch.v + off, unit=ch.unit)
    return logs


def test_per_run_offsets_pass_the_gates_only_when_present():
    """Current offsets that differ by run (+-0.1 A against 0.02 A of noise, order unrelated to
    the speed): the offset candidate passes; on the same runs without them it does not."""
    offsets = [0.1, -0.1, 0.05, 0.15, -0.05, -0.15]
    d = diagnose(_shift_current(robot_logs(11), offsets), "mcr", max_steps=1,
                 propose=True).to_dict()
    off = d["proposal"]["offsets"]
    assert off["passes"], off["reason"]
    assert off["heldout_gain"] > 0.2 and off["p_adj"] < 1e-3
    # the offsets are recovered up to their common part (the base model's own level)
    got = np.array(off["values"])
    assert np.corrcoef(got, offsets)[0, 1] > 0.95
    assert d["verdict"] == "unexplained-structure" and "per-run offsets" in d["message"]
    null = diagnose(robot_logs(11), "mcr", max_steps=1, propose=True).to_dict()
    assert not null["proposal"]["offsets"]["passes"]
    assert null["verdict"] == "no-missing-effect"
