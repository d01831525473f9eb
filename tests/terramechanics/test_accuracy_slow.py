"""Statistical accuracy over several seeds (slow): the issue's targets hold on every seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics.estimate import KNOWN_UNITS, estimate_wong_reece, known_parameters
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


def _lete_errors(seeds, known=(), noise=None):
    c_err, phi_err, z = [], [], []
    for seed in seeds:
        log, truth = simulate_testbed("lete_sand", seed=seed, noise=noise)
        s = testbed_samples(log)
        soil = truth["soil"]
        given = {p: soil[p] / KNOWN_UNITS[p][1] for p in known}
        e = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp, groups=s.run,
                                fixed=known_parameters(given, s.wheel) if known else None)
        c_err.append(e.c / soil["c"] - 1)
        phi_err.append(math.degrees(e.phi - soil["phi"]))
        z.append((e.c - soil["c"]) / e.stderr["c"])
    return np.array(c_err), np.array(phi_err), np.array(z)


@pytest.mark.slow
def test_lete_sand_c_is_limited_by_input_noise_not_by_the_fit():
    # docs/terramechanics.md: on LETE sand (sinkage 1-4 mm) c scatters with sd ~13 % of the
    # truth and phi ~0.8 deg over 36 seeds (the 15 % is not met on every seed); here
    # 6 seeds: mean within 3 sd/sqrt(6), every seed within 3 sd (c) and 3.7 sd (phi: seed 22
    # is +2.45 deg), and the reported stderr covers the scatter.
    c_err, phi_err, z = _lete_errors(range(20, 26))
    assert abs(c_err.mean()) < 0.16
    assert np.abs(c_err).max() < 0.40
    assert np.abs(phi_err).max() < 3.0
    assert 0.4 < np.sqrt(np.mean(z ** 2)) < 2.0
    # A known shear modulus k removes the phi-k trade-off (correlation 0.95): phi sd ~0.2 deg,
    # c unchanged.
    _, phi_k, _ = _lete_errors(range(20, 26), known=("k",))
    assert np.abs(phi_k).max() < 0.75
    # With exact load, sinkage and slip channels the same fit pins c within a few percent: the
    # model and optimiser are not what limits c, the noisy channels are.
    exact = {ch: 0.0 for ch in ("normal_load", "sinkage", "wheel_omega", "carriage_speed")}
    c_exact, _, _ = _lete_errors(range(20, 23), noise=exact)
    assert np.abs(c_exact).max() < 0.12      # stderr 2-4 % there: 3 sd
