"""Known answers from an independent implementation (issue 11 item 3): the test simulator in
independent_wheel.py has its own quadrature, load balance and bulldozing; the estimator must
recover what it planted. Rates over many replicates: benchmarks/diagnose_rates.py, figures in
docs/diagnose.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrainctl.diagnose import diagnose
from terrainctl.terramechanics.estimate import estimate_wong_reece
from terrainctl.terramechanics.samples import testbed_samples
from terrainctl.terramechanics.soils import Wheel
from terrainctl.terramechanics.wong_reece import solve_entry_angle, wheel_forces

from .independent_wheel import (
    DESIGNS,
    draw_case,
    entry_angle,
    forces,
    simulate_case,
    with_design,
)


@pytest.mark.parametrize("seed", range(6))
def test_two_implementations_agree_on_the_forces(seed):
    case = draw_case(np.random.default_rng([7, seed]))
    th = np.linspace(0.08, 0.45, 9)
    i = np.linspace(0.02, 0.7, 9)
    mine = forces(case, th, i)
    soil = {"n": case.n, "K": case.K, "c": case.c, "phi": case.phi, "k": case.k}
    theirs = wheel_forces(th, i, soil, Wheel(case.radius, case.width), case.c1, case.c2)
    for a, b in zip(mine, theirs):
        # Simpson on 121 points vs 24-node Gauss-Legendre: 1e-3 of the largest force (n 0.3 has
        # an infinite stress slope at the entry angle, the hardest case for both)
        np.testing.assert_allclose(a, b, atol=1e-3 * np.abs(b).max(), rtol=0)
    W = np.array([case.loads[0], case.loads[-1]])
    th_mine = entry_angle(case, W, np.array([0.1, 0.5]))
    th_theirs = solve_entry_angle(W, np.array([0.1, 0.5]), soil, Wheel(case.radius, case.width),
                                  case.c1, case.c2)
    np.testing.assert_allclose(th_mine, th_theirs, rtol=2e-3)


def test_campaign_designs_vary_what_they_say():
    case = draw_case(np.random.default_rng([0, 2]))
    assert with_design(case, "issue") == case          # the default campaign is the draw itself
    for design in DESIGNS:
        c = with_design(case, design)
        log, _ = simulate_case(c, seed=4, duration=5.0)
        V, run = log["carriage_speed"].v.astype(float), log["run"].v
        per_run = np.array([np.median(V[run == lab]) for lab in dict.fromkeys(run)])
        if "speeds" in design:
            # a decade of speeds, not in load order (the slip velocity varies apart from load)
            assert per_run.max() / per_run.min() > 8.0
            assert abs(np.corrcoef(per_run, case.loads)[0, 1]) < 0.5
        else:
            assert per_run.max() / per_run.min() < 1.1
        W = log["normal_load"].v.astype(float)
        spread = np.std(W[run == "run08"]) / np.mean(W[run == "run08"])
        assert (spread > 0.15) == ("swing" in design)


def test_fit_recovers_an_independent_null():
    case = draw_case(np.random.default_rng([0, 3]))
    log, _ = simulate_case(case, seed=3, duration=10.0)
    s = testbed_samples(log)
    wr = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp, groups=s.run)
    assert abs(wr.c - case.c) < 0.15 * case.c + 100.0
    assert abs(wr.phi - case.phi) < math.radians(1.0)
    assert abs(wr.params["n"] - case.n) < 0.1


@pytest.mark.slow
def test_diagnose_independent_null_and_hidden_bulldozing():
    case = draw_case(np.random.default_rng([0, 1]))
    null, _ = simulate_case(case, seed=11, duration=10.0)
    assert diagnose([null], "soil", max_steps=1).verdict == "no-missing-effect"
    # Hidden bulldozing (20 % of the RMS drawbar pull) added with --with: its scale comes back
    # inside its 95 % interval and phi moves to the truth. (Screening does not name it on this
    # log: with all seven soil parameters free the base absorbs most of it; the measured
    # recovery rates over the family are in docs/diagnose.md.)
    planted, truth = simulate_case(case, seed=12, duration=10.0, effect_size=0.2)
    res = diagnose([planted], "soil", with_=["bulldozing"], max_steps=1)
    sh = {x["name"]: x for x in res.shifts}
    lo, hi = sh["bulldozing.scale"]["after_ci"]
    assert lo < truth["bulldozing_scale"] < hi
    assert abs(sh["phi"]["after"] - case.phi) < 0.5 * abs(sh["phi"]["before"] - case.phi)
    assert abs(sh["c"]["after"] - case.c) < abs(sh["c"]["before"] - case.c)


def test_selftest_report_judges_each_rate_against_its_target():
    from terrainctl.diagnose.selftest import SelftestReport, wilson
    lo, hi = wilson(19, 20)
    assert 0.76 < lo < 0.77 and 0.99 < hi <= 1.0          # Wilson 95 % interval of 19/20: 76.4-99.1 %
    ok = SelftestReport("soil", 20, ["no-missing-effect"] * 20, {"bulldozing": ["bulldozing"] * 19 + [None]}, 1.0)
    assert ok.passed and "selftest passed" in ok.text()
    bad = SelftestReport("soil", 20, ["no-missing-effect"] * 18 + ["missing-effect"] * 2,
                         {"bulldozing": ["bulldozing"] * 20}, 1.0)
    assert not bad.passed and "FAIL" in bad.text()
    assert [c["passed"] for c in bad.checks()] == [False, True]


def test_selftest_family_draws_cover_the_family():
    from terrainctl.diagnose.selftest import family_testbed
    draws = [family_testbed(np.random.default_rng(s)) for s in range(40)]
    n = [d["soil"].n for d in draws]
    c = [d["soil"].c for d in draws]
    assert min(n) < 0.5 and max(n) > 1.4 and min(c) < 500 and max(c) > 5000
    assert any(d["noise_correlation_s"] == 0.0 for d in draws) and any(d["noise_correlation_s"] > 0 for d in draws)
    assert len({(d["wheel_radius"], d["wheel_width"]) for d in draws}) == 4


@pytest.mark.parametrize("plant", ["bulldozing", "grouser", "rate-shear"])
def test_selftest_sizes_each_soil_effect_to_ten_percent_of_its_output(plant):
    from terrainctl.diagnose.selftest import SOIL_SIZING, _sized_params, family_testbed
    from terrainctl.simulate.testbed import simulate_testbed
    kw = family_testbed(np.random.default_rng([4, 11]))
    p = _sized_params(plant, kw, 9, 10.0, {})
    channel, _ = SOIL_SIZING[plant]
    a, _ = simulate_testbed(seed=9, duration=10.0, **kw)
    b, _ = simulate_testbed(seed=9, duration=10.0, effects=[(plant, p)], **kw)
    change = np.sqrt(np.mean((b[channel].v - a[channel].v) ** 2)) / np.sqrt(np.mean(a[channel].v ** 2))
    # the secant stops within 0.1 % of the target; 1 % leaves room for its last step
    assert abs(change / 0.10 - 1.0) < 0.01
