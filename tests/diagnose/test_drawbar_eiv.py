"""The drawbar form's errors-in-variables fit (diagnose/drawbar_eiv.py): noise estimates from
second differences, the residual scale, and the false alarm it removes on the independent
triangular-stress wheel (independent_drawbar.py)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from terrainctl.diagnose import diagnose
from terrainctl.diagnose import drawbar_eiv as eiv
from terrainctl.diagnose.adapters import DrawbarAdapter

from .independent_drawbar import draw_case, simulate_case


def _frame(rng: np.random.Generator, sd: dict[str, float], n_runs: int = 6, n: int = 300) -> pd.DataFrame:
    """Smooth slip sweeps with steps, the load jittering 1 % (a true response of DP, T and z,
    not noise), and white sensor noise of the given sd on every channel."""
    parts = []
    for k in range(n_runs):
        u = np.linspace(0, 1, n)
        slip = 0.05 + 0.5 * np.floor(u * 6).clip(0, 5) / 5 if k % 2 else 0.05 + 0.5 * u
        W = 40.0 * (k + 1) * (1 + 0.01 * rng.standard_normal(n))
        T = 0.02 * W * (1 - np.exp(-slip / 0.1))
        z = 1e-4 * W ** 0.8
        DP = T / 0.1 - W * np.arccos(1 - z / 0.1) / 2
        parts.append(pd.DataFrame({"run": f"r{k}", "W": W + sd["W"] * rng.standard_normal(n),
                                   "T": T + sd["T"] * rng.standard_normal(n),
                                   "z": z + sd["z"] * rng.standard_normal(n),
                                   "DP": DP + sd["DP"] * rng.standard_normal(n)}))
    return pd.concat(parts, ignore_index=True)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.5, 2.0), st.floats(0.5, 2.0))
@example(268435457, 0.5, 1.0)
def test_noise_sd_from_second_differences(seed, f_t, f_z):
    sd = {"W": 0.4, "T": 0.02 * f_t, "z": 1e-4 * f_z, "DP": 0.3}
    frame = _frame(np.random.default_rng(seed), sd)
    got = eiv.noise_sds(frame, pd.factorize(frame["run"])[0])
    # MAD of ~1800 second differences: relative sd ~ 1.65/sqrt(1800) = 4 % (0.8 is 5 sigma
    # below). Upwards the estimate is biased: the W slope that removes the wheel's response to
    # the load's true jitter is fitted on the noisy W (attenuated by up to a half on the lightest
    # load, where jitter and W noise are equal), and the response it leaves is counted as noise:
    # up to +22 % measured at the smallest torque noise (0.01 N m, response rms ~0.05 N m) over
    # the first draws, +38 % on seed 268435457 (a fresh CI run); seeds 0-199 at that noise give
    # 1.12-1.41 for T (z 0.90-1.09, DP 0.92-1.16)
    for c in ("T", "z", "DP"):
        assert 0.8 < got[c] / sd[c] < (1.5 if c == "T" else 1.35), (c, got[c], sd[c])
    # W keeps its true jitter (1 % of 40-240 N, rms ~1.4 N) on top of the 0.4 N sensor noise
    assert sd["W"] < got["W"] < 3.0


def test_scale_is_one_at_the_reference_and_falls_as_k1_carries_more_noise():
    frame = _frame(np.random.default_rng(3), {"W": 0.4, "T": 0.02, "z": 1e-4, "DP": 0.3})
    frame["theta1"] = np.arccos(1 - frame["z"] / 0.1)

    class Wheel:
        radius = 0.1
    ctx = {"wheel": Wheel, "noise_sd": eiv.noise_sds(frame, pd.factorize(frame["run"])[0]),
           "k_ref": eiv.reference_constants(frame, 0.1)}
    np.testing.assert_allclose(eiv.scale(ctx["k_ref"], frame, ctx), 1.0)
    bigger = {**ctx["k_ref"], "K1": ctx["k_ref"]["K1"] * 1.5}
    smaller = {**ctx["k_ref"], "K1": ctx["k_ref"]["K1"] * 0.5}
    assert np.all(eiv.scale(bigger, frame, ctx) < 1) and np.all(eiv.scale(smaller, frame, ctx) > 1)
    # no input noise: least squares unchanged
    quiet = {**ctx, "noise_sd": {"DP": 0.3, "T": 0.0, "z": 0.0, "W": 0.0}}
    np.testing.assert_allclose(eiv.scale(bigger, frame, quiet), 1.0)


def test_orthogonal_distance_removes_the_torque_noise_false_alarm(monkeypatch):
    # Replicate 0 of the benchmark family (seed 0): a null on which the least-squares form named
    # slip-sinkage (W i theta1 standing in for part of the noisy torque; gain +4.9 %) and lost
    # it when the torque noise was switched off (issue 11).
    rng = np.random.default_rng([0, 0])
    case = draw_case(rng)
    log, _ = simulate_case(case, seed=int(rng.integers(2**31)))
    res = diagnose([log], "drawbar", max_steps=1)
    assert res.verdict == "no-missing-effect", res.message
    assert any("orthogonal distance" in n for n in res.data["notes"])
    k = res.baseline["params"]
    assert abs(k["K1"] - 1) < 0.06 and abs(k["K2"] - 1) < 0.27 and abs(k["K3"]) < 0.05
    monkeypatch.setattr(DrawbarAdapter, "errors_in_variables", False)
    ols = diagnose([log], "drawbar", max_steps=1)
    assert ols.verdict == "missing-effect" and ols.effect == "slip-sinkage", ols.message


def test_planted_grouser_named_with_its_sign():
    rng = np.random.default_rng([0, 1])
    case = draw_case(rng)
    log, truth = simulate_case(case, seed=int(rng.integers(2**31)), effect="grouser",
                               effect_size=0.10)
    res = diagnose([log], "drawbar", max_steps=1)
    assert res.verdict == "missing-effect" and res.effect == "grouser", res.message
    # the registry's decay slip is 0.1, the simulator's i_g 0.05-0.15: the amplitude comes back
    # with the planted sign and within a factor of 2 (the two exponentials differ)
    a = res.candidates[0].params["a"]
    assert a > 0 and 0.5 < a / truth["value"] < 2.0, (a, truth["value"])
    assert math.isfinite(res.baseline["heldout_rmse"])


def _declared_case(k: int = 0):
    from .independent_drawbar import declare_noise
    rng = np.random.default_rng([0, k])
    case = draw_case(rng)
    log, _ = simulate_case(case, seed=int(rng.integers(2**31)))
    return case, log, declare_noise


def test_declared_noise_sds_replace_the_estimate():
    case, log, declare_noise = _declared_case()
    estimated = DrawbarAdapter().dataset([log]).problem.context["noise_sd"]
    ds = DrawbarAdapter().dataset([declare_noise(log, case)])
    sd = ds.problem.context["noise_sd"]
    # the datasheet's figures, exactly, in SI, keyed as the fit keys them
    assert sd == pytest.approx({"DP": 0.3 * case.noise, "T": 0.02 * case.noise,
                                "z": 1e-4 * case.noise, "W": 0.4 * case.noise})
    assert sd != pytest.approx(estimated)
    assert any("noise sd declared by the logs" in n for n in ds.notes)


def test_a_partial_declaration_is_not_mixed_with_estimates():
    _, log, _ = _declared_case()
    estimated = DrawbarAdapter().dataset([log]).problem.context["noise_sd"]
    log.meta.setdefault("metadata", {})["sensors"] = {"noise_sd": {"wheel_torque": 0.02}}
    ds = DrawbarAdapter().dataset([log])
    assert ds.problem.context["noise_sd"] == pytest.approx(estimated)
    assert any("declared for T only: not used" in n for n in ds.notes)


def test_a_bad_declaration_in_a_logs_metadata_is_a_one_line_input_error():
    from terrainctl.errors import InputError
    _, log, _ = _declared_case()
    log.meta["metadata"] = {"sensors": {"noise_sd": {"sinkage": "-0.1 mm"}}}
    with pytest.raises(InputError, match="noise_sd of sinkage") as exc:
        DrawbarAdapter().dataset([log])
    assert "\n" not in str(exc.value)


def test_declared_noise_removes_a_coloured_null_alarm():
    # Replicate 18 of the benchmark family (rho 0.85): the second-difference ratio s_T/s_DP is
    # off and rate-shear passes every gate (p 5e-4, +5.2 %); with the case's nominal sds
    # declared, as a datasheet gives them, the tilt goes (benchmarks/drawbar_null_probe.py 18
    # --variants base,declared)
    case, log, declare_noise = _declared_case(18)
    assert diagnose([log], "drawbar", max_steps=1).verdict == "missing-effect"
    res = diagnose([declare_noise(log, case)], "drawbar", max_steps=1)
    assert res.verdict == "no-missing-effect", res.message
