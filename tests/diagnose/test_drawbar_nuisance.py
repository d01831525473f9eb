"""The drawbar fit's noise-ratio robustness gate (diagnose/nuisance.py, drawbar_eiv
ratio_uncertainty): the band comes from the log, an effect must pass at both of its ends, a
ratio-tilt null alarm goes and a planted effect stays."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from terrainctl.diagnose import diagnose
from terrainctl.diagnose import drawbar_eiv as eiv
from terrainctl.diagnose.adapters import DrawbarAdapter

from .independent_drawbar import declare_noise, draw_case, simulate_case
from .test_drawbar_eiv import _frame


def test_between_run_spread_predicts_the_ratio_estimates_own_error():
    # The sampling half of the band is 2 se, se from the per-run ratios' spread over
    # sqrt(runs). Over 40 white-noise logs (6 runs x 300 samples), that se must match the sd
    # of the whole-log log-ratio estimate across logs: the sd of 40 draws is known to +-11 %
    # (1/sqrt(2 x 40)), the median se to a few %; 0.65-1.5 is over 3 sigma either way.
    sd = {"W": 0.4, "T": 0.02, "z": 1e-4, "DP": 0.3}
    whole, se = [], []
    for seed in range(40):
        frame = _frame(np.random.default_rng([5, seed]), sd)
        codes = pd.factorize(frame["run"])[0]
        got = eiv.noise_sds(frame, codes)
        whole.append(np.log(got["T"] / got["DP"]))
        se.append(eiv.ratio_uncertainty(frame, codes, declared=True) / 2.0)
    ratio = float(np.std(whole, ddof=1) / np.median(se))
    assert 0.65 < ratio < 1.5, ratio


def _log(k: int, effect: str | None = None):
    rng = np.random.default_rng([0, k])
    case = draw_case(rng)
    log, _ = simulate_case(case, seed=int(rng.integers(2**31)), effect=effect,
                           effect_size=0.10 if effect else 0.0)
    return case, log


def test_band_scales_only_the_torque_noise_and_a_declaration_drops_the_bias_band():
    case, log = _log(2)
    est = DrawbarAdapter().dataset([log])
    ad = DrawbarAdapter().bound(est)
    d = est.problem.context["ratio_delta"]
    assert eiv.RATIO_BIAS_BAND <= d < 0.3
    sd = est.problem.context["noise_sd"]
    (lo_label, lo), (hi_label, hi) = ad.nuisance_contexts()
    assert lo["noise_sd"]["T"] == pytest.approx(sd["T"] * np.exp(-d))
    assert hi["noise_sd"]["T"] == pytest.approx(sd["T"] * np.exp(d))
    assert all(lo["noise_sd"][c] == sd[c] for c in ("DP", "z", "W"))
    assert "x" in lo_label and "x" in hi_label
    dec = DrawbarAdapter().dataset([declare_noise(log, case)]).problem.context["ratio_delta"]
    # the same sampling half, no estimator bias: d^2 = dec^2 + band^2 (same per-run spread)
    assert d == pytest.approx(np.hypot(dec, eiv.RATIO_BIAS_BAND), rel=1e-9)


@pytest.mark.parametrize("k, end", [(50, "x1.17"), (113, "x1.19"), (115, "x0.86"), (158, "x1.15")])
def test_ratio_tilt_null_alarm_goes_at_the_band_end(monkeypatch, k, end):
    # Nulls of the benchmark family (seed 0; rho 0.7-0.9) on which slip-sinkage passes every
    # gate at the estimated ratio (+9 to +31 %, 6-7 of 8 folds) and whose score test falls to
    # p_adj 0.35-1 at one end of the band: a stand-in for the ratio's tilt, not an effect
    # (benchmarks/diagnose_rates_drawbar.py, docs/diagnose.md)
    _, log = _log(k)
    res = diagnose([log], "drawbar", max_steps=1)
    assert res.verdict == "no-missing-effect", res.message
    ss = next(c for c in res.candidates if c.name == "slip-sinkage")
    assert f"not at the torque noise sd {end}" in ss.reason and len(ss.nuisance) == 2
    monkeypatch.setattr(DrawbarAdapter, "nuisance_contexts", lambda self: [])
    plain = diagnose([log], "drawbar", max_steps=1)
    assert plain.verdict == "missing-effect" and plain.effect == "slip-sinkage", plain.message


@pytest.mark.parametrize("k, effect", [(0, "dynamics"), (4, "temperature-torque")])
def test_planted_effect_passes_at_both_ends(k, effect):
    _, log = _log(k, effect)
    res = diagnose([log], "drawbar", max_steps=1)
    assert res.verdict == "missing-effect" and res.effect == effect, res.message
    c = res.candidates[0]
    assert len(c.nuisance) == 2 and all(v["passes_gates"] for v in c.nuisance)
    # the JSON `diagnose --json` prints carries the same figures
    import json

    from terrainctl.commands.base import json_text
    row = json.loads(json_text(res))["candidates"][0]
    assert [v["variant"] for v in row["nuisance"]] == [v["variant"] for v in c.nuisance]
    assert row["nuisance"][0]["p_adj"] == pytest.approx(c.nuisance[0]["p_adj"])
