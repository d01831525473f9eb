"""False alarms: no hidden effect must give "no-missing-effect" in >= 19 of 20 seeded
replicates (slow), and the one-step held-out folds must match full refits."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose import diagnose
from terrainctl.diagnose.adapters import SoilAdapter
from terrainctl.diagnose.effects import builtin_registry
from terrainctl.diagnose.engine import build_state, output_weights
from terrainctl.diagnose.selftest import robot_logs
from terrainctl.simulate.testbed import simulate_testbed


@pytest.mark.slow
def test_soil_no_effect_19_of_20():
    verdicts = []
    for seed in range(20):
        log, _ = simulate_testbed(seed=1000 + seed, duration=15.0)
        verdicts.append(diagnose([log], "soil", max_steps=1).verdict)
    assert sum(v == "no-missing-effect" for v in verdicts) >= 19, verdicts


@pytest.mark.slow
def test_mcr_no_effect_19_of_20():
    verdicts = [diagnose(robot_logs(2000 + s), "mcr", max_steps=1).verdict for s in range(20)]
    assert sum(v == "no-missing-effect" for v in verdicts) >= 19, verdicts


def test_one_step_folds_match_full_refits():
    log, _ = simulate_testbed(seed=41, effects=[("bulldozing", {})], duration=10.0,
                              loads=(30, 60, 90, 120))
    ad = SoilAdapter()
    ds = ad.dataset([log])
    w, first = output_weights(ad, ds)
    eff = builtin_registry().get("soil", "bulldozing")
    x0 = np.append(first.x, 0.05)
    fast = build_state(ad, ds, [eff], w, x0)
    exact = build_state(ad, ds, [eff], w, x0, exact_cv=True)
    np.testing.assert_allclose(fast.cv.sse, exact.cv.sse, rtol=0.05)
