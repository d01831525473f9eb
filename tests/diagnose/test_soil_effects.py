"""Each built-in soil effect planted at the simulator's default (realistic) size is named first,
lowers the held-out error, and its parameter comes back near the truth (slow: ~20 s each)."""

from __future__ import annotations

import pytest

from terrainctl.diagnose import diagnose
from terrainctl.simulate.testbed import simulate_testbed

def _slip_shape(p: dict) -> float:
    """How much more the wheel sinks at slip 0.7 than at 0.1: z(0.7)/z(0.1) of the slip-sinkage
    law z = z0 (1 + S i)/(1 - b i). With n free (issue 11) the static sinkage z0 trades off with
    a common factor of the law, and S with b; this ratio is what the data identify."""
    f = lambda i: (1 + p["S"] * i) / (1 - p["b"] * i)  # noqa: E731
    return f(0.7) / f(0.1)


CASES = [
    # name, simulator params, check(params) against the truth
    # slip-sinkage truth: Lyasko S = 1, b = 0.5, ratio 2.26
    ("slip-sinkage", {}, lambda p: abs(_slip_shape(p) / _slip_shape({"S": 1.0, "b": 0.5}) - 1) < 0.1),
    ("grouser", {}, lambda p: abs(p["height"] - 0.01) < 0.002),
    ("rate-shear", {"beta": 0.08}, lambda p: abs(p["beta"] - 0.08) < 0.04),
    ("dynamics", {"inertia": 0.1}, lambda p: abs(p["inertia"] - 0.1) < 0.04),
    ("temperature-torque", {"alpha": -0.002}, lambda p: abs(p["alpha"] + 0.002) < 0.0008),
]


# The winding heats over the test: with 30 s runs the last four runs are 10-25 K above ambient.
DURATION = {"temperature-torque": 30.0}


@pytest.mark.slow
@pytest.mark.parametrize("name,params,check", CASES, ids=[c[0] for c in CASES])
def test_planted_soil_effect(name, params, check):
    log, _truth = simulate_testbed(seed=31, effects=[(name, params)], duration=DURATION.get(name, 15.0))
    kw = {}
    if name == "temperature-torque":
        # the torque the model sees comes from motor current through a nominal K_t
        kw = dict(torque_constant=1.2, current_offset=0.3)
    res = diagnose([log], "soil", max_steps=1, **kw)
    assert res.effect == name, res.message
    assert res.candidates[0].name == name and res.candidates[0].accepted
    before = res.selection.base.cv.sse.sum()
    after = res.selection.final.cv.sse.sum()
    assert after < 0.99 * before
    assert check(res.candidates[0].params), res.candidates[0].params
