"""The grouser on the independent simulator's ``speeds`` campaign (docs/diagnose.md, "Grouser
and the slip errors (stop 23)"): a planted grouser is named with its height, and a null whose
speed sensors carry strongly coloured noise (the errors in the slip that put a grouser-sized
height into null fits) is not called a grouser. Draws are those of
benchmarks/diagnose_rates.py --seed 61 --nulls 200 --effects 10 --design speeds."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose import diagnose

from .independent_wheel import draw_case, simulate_case, with_design

# Over the 200 nulls of that run the fitted grouser height had a 90th percentile of 2.9-4.0 mm
# in every band of noise colour: the height the errors in the measured slip alone produce.
# A planted grouser's height comes back within that above the truth (the same slip errors add
# to it) and within 1 mm below it (on white noise the held-out fit is otherwise unbiased).
NULL_HEIGHT_P90 = 0.004      # m
BELOW = 0.001                # m


def _replicate(k: int, planted: str | None):
    rng = np.random.default_rng([61, k])
    case = with_design(draw_case(rng), "speeds")
    log, truth = simulate_case(case, seed=int(rng.integers(2**31)), duration=10.0,
                               effect_size=0.10 if planted else 0.0,
                               effect=planted or "bulldozing")
    return case, log, truth


@pytest.mark.slow
def test_planted_grouser_is_named_with_its_height():
    case, log, truth = _replicate(224, "grouser")
    assert case.rho == 0.0 and truth["effect"] == "grouser"
    res = diagnose([log], "soil", max_steps=1)
    assert (res.verdict, res.effect) == ("missing-effect", "grouser")
    h = next(c for c in res.candidates if c.name == "grouser").params["height"]
    assert truth["magnitude"] - BELOW < h < truth["magnitude"] + NULL_HEIGHT_P90


@pytest.mark.slow
def test_null_with_coloured_speed_noise_is_not_a_grouser():
    case, log, truth = _replicate(148, None)
    assert case.rho > 0.85 and case.noise > 1.5 and truth["effect"] is None
    res = diagnose([log], "soil", max_steps=1)
    assert res.verdict == "no-missing-effect"
    g = next(c for c in res.candidates if c.name == "grouser")
    assert not g.passes
    assert g.params.get("height", 0.0) < NULL_HEIGHT_P90
