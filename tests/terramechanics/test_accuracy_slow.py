"""Statistical accuracy over several seeds (slow): the issue's targets hold on every seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics.estimate import estimate_wong_reece
from terrainctl.terramechanics.samples import testbed_samples


@pytest.mark.slow
@pytest.mark.parametrize("soil", ["dry_sand", "sandy_loam", "clayey_soil"])
def test_wong_reece_targets_hold_over_seeds(soil):
    c_err, phi_err, z = [], [], []
    for seed in range(20, 26):
        log, truth = simulate_testbed(soil, seed=seed)
        s = testbed_samples(log)
        e = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp, groups=s.run)
        c_err.append(e.c / truth["soil"]["c"] - 1)
        phi_err.append(math.degrees(e.phi - truth["soil"]["phi"]))
        z.append((e.c - truth["soil"]["c"]) / e.stderr["c"])
    assert np.max(np.abs(c_err)) < 0.15
    assert np.max(np.abs(phi_err)) < 1.5
    assert abs(np.mean(c_err)) < 0.05                 # no bias beyond a few percent
    assert 0.4 < np.sqrt(np.mean(np.square(z))) < 2.0  # intervals of about the right size
