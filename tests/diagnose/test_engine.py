"""Generic machinery on a synthetic line model: screening gates, selection, verdicts, plugins."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose import diagnose
from terrainctl.diagnose.effects import Effect, Registry, load_effects_file
from terrainctl.errors import InputError, UsageError

from .helpers import LineAdapter, line_effects, synthetic_frame


def _registry() -> Registry:
    reg = Registry()
    for e in line_effects():
        reg.register(e)
    return reg


def _run(frame, **kw):
    ad = LineAdapter(frame)
    return diagnose([], "soil", adapter=ad, registry=_registry(), dataset=ad.dataset(), **kw)


def test_planted_quadratic_is_named_and_recovered():
    res = _run(synthetic_frame(0, quad=0.6))
    assert res.verdict == "missing-effect"
    assert res.effect == "quadratic"
    c = next(c for c in res.candidates if c.name == "quadratic")
    # curvature left after the line absorbs what it can: (0.6 * 0.075)^2 against 0.1^2 noise
    assert c.accepted and c.heldout_gain > 0.1 and c.folds_improved >= 7
    # se(q) ~ 0.1 / sqrt(n_eff var(x^2 | 1, x)) ~ 0.1 with n_eff ~ 180: 3 se
    assert abs(c.params["q"] - 0.6) < 0.3
    assert res.candidates[0].name == "quadratic"
    d = res.to_dict()
    for key in ("model", "verdict", "effect", "candidates", "baseline", "with", "after",
                "residual_structure"):
        assert key in d
    assert set(d["candidates"][0]) >= {"name", "heldout_gain", "p_adj", "delta_bic",
                                       "folds_improved", "accepted", "params"}
    assert set(d["baseline"]) >= {"fit_percent", "heldout_rmse", "params"}
    assert set(d["residual_structure"]) >= {"r2_cv", "variables"}


def test_with_lowers_heldout_rmse_and_moves_parameters():
    frame = synthetic_frame(1, quad=2.0)
    res = _run(frame, with_=["quadratic"])
    assert res.after is not None
    # residual curvature 2.0 * 0.075 = 0.15 against 0.1 noise: RMSE 0.18 -> 0.1
    assert res.after["heldout_rmse"] < 0.75 * res.baseline["heldout_rmse"]
    # b absorbed the curvature without the term (x^2 ~ x - 1/6: b ~ 5); with it b returns to 3
    assert abs(res.baseline["params"]["b"] - 3.0) > 1.0
    assert abs(res.after["params"]["b"] - 3.0) < 0.4
    lo, hi = res.after["param_ci"]["quadratic.q"]
    assert lo < 2.0 < hi
    assert res.verdict == "no-missing-effect"
    assert "quadratic" not in [c.name for c in res.candidates]


def test_no_effect_no_alarm_over_seeds():
    alarms = sum(_run(synthetic_frame(100 + s)).verdict != "no-missing-effect" for s in range(10))
    assert alarms <= 1


def test_missing_channel_is_not_testable():
    res = _run(synthetic_frame(2))
    c = next(c for c in res.candidates if c.name == "needs-missing")
    assert c.test_kind == "not-testable" and "voltage" in c.reason and not c.accepted


def test_run_level_effect_uses_cluster_test():
    res = _run(synthetic_frame(3, temp_effect=0.05))
    c = next(c for c in res.candidates if c.name == "temperature")
    assert c.test_kind == "cluster-by-run"
    assert res.effect == "temperature"


def test_single_run_uses_blocks():
    frame = synthetic_frame(4, quad=0.8, runs=1, n=1000)
    res = _run(frame)
    assert res.data["folds"] == "blocks"
    assert res.effect == "quadratic"


def test_effect_validation_and_duplicates():
    reg = _registry()
    with pytest.raises(InputError):
        reg.register(line_effects()[0])
    with pytest.raises(InputError):
        Effect("bad", "soil", "", "", {"a": (2.0, 0.0, 1.0, "-")}, lambda p, d, b: 0).validate()
    with pytest.raises(InputError):
        Effect("bad", "nomodel", "", "", {"a": (0.0, 0.0, 1.0, "-")}, lambda p, d, b: 0).validate()
    with pytest.raises(UsageError):
        reg.get("soil", "nope")


def test_effects_file_loading(tmp_path):
    f = tmp_path / "mine.py"
    f.write_text(
        "from terrainctl.diagnose import Effect\n"
        "EFFECTS = [Effect('cubic', 'soil', 'cubic term', 'y += c x^3', {'c': (0.0, -9.0, 9.0, '-')},\n"
        "                  lambda p, d, b: p['c'] * d['x'].to_numpy() ** 3, variables=('x',))]\n")
    reg = Registry()
    loaded = load_effects_file(f, reg)
    assert [e.name for e in loaded] == ["cubic"] and loaded[0].source == str(f)
    bad = tmp_path / "bad.py"
    bad.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(InputError, match="boom"):
        load_effects_file(bad, Registry())
    empty = tmp_path / "empty.py"
    empty.write_text("x = 1\n")
    with pytest.raises(InputError, match="EFFECTS"):
        load_effects_file(empty, Registry())
