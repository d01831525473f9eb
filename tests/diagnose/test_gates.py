"""The gates as plain data: the rule, the per-model values and what the JSON records."""

from __future__ import annotations

import json
import math

from hypothesis import given
from hypothesis import strategies as st

from terrainctl.diagnose.gates import DEFAULT_GATES, Gates


@given(p=st.floats(0, 1), gain=st.floats(-1, 1), active=st.integers(0, 12),
       improved=st.integers(0, 12), dbic=st.floats(-500, 500))
def test_failures_empty_exactly_when_every_gate_passes(p, gain, active, improved, dbic):
    g = DEFAULT_GATES
    improved = min(improved, active)
    share = g.fold_share_big if gain > g.big_gain else g.fold_share
    need = max(g.min_active_folds, math.ceil(share * active))
    passes = (p < g.alpha and gain > g.min_gain and active >= g.min_active_folds
              and improved >= need and dbic < g.bic)
    fails = g.failures(p, gain, active, improved, dbic)
    assert (not fails) == passes
    assert len(fails) <= 4


@given(gain=st.floats(-1, 1), active=st.integers(0, 12))
def test_a_lower_fold_share_never_asks_for_more_folds(gain, active):
    loose = Gates(fold_share=0.6)
    assert loose.folds_needed(gain, active) <= DEFAULT_GATES.folds_needed(gain, active)
    assert DEFAULT_GATES.folds_needed(gain, active) >= DEFAULT_GATES.min_active_folds


def test_reasons_name_the_threshold_that_failed():
    g = Gates(alpha=0.01)
    fails = g.failures(0.02, 0.01, 8, 4, 5.0)
    assert fails == ["score test p_adj 0.02 >= 0.01", "held-out gain 1.0 % <= 2.5 %",
                     "better in 4 of 8 folds where it acts (need 6)", "delta BIC 5.0 >= -10"]
    assert g.failures(0.001, 0.2, 8, 4, -50.0) == []       # half the folds above BIG_GAIN


def test_the_gates_are_plain_data():
    d = Gates(alpha=0.01, fold_share=0.6).as_dict()
    assert json.loads(json.dumps(d)) == d
    assert Gates(**d) == Gates(alpha=0.01, fold_share=0.6)


def test_an_adapters_own_gates_decide_and_are_recorded():
    """The same planted curvature passes the default gates and fails a model whose gates ask
    for a larger held-out gain than it has; the JSON records the gates each verdict used."""
    from dataclasses import replace

    from terrainctl.diagnose import diagnose

    from .helpers import LineAdapter, synthetic_frame
    from .test_engine import _registry

    frame = synthetic_frame(0, quad=0.6)
    ad = LineAdapter(frame)
    res = diagnose([], "soil", adapter=ad, registry=_registry(), dataset=ad.dataset())
    gain = next(c for c in res.candidates if c.name == "quadratic").heldout_gain
    assert res.effect == "quadratic" and res.to_dict()["data"]["gates"] == DEFAULT_GATES.as_dict()
    strict = LineAdapter(frame)
    strict.gates = replace(DEFAULT_GATES, min_gain=gain + 0.01)   # an instance's own gates
    res2 = diagnose([], "soil", adapter=strict, registry=_registry(), dataset=strict.dataset())
    c2 = next(c for c in res2.candidates if c.name == "quadratic")
    assert res2.verdict != "missing-effect" and not c2.passes
    assert f"<= {100 * (gain + 0.01):.1f} %" in c2.reason
    assert res2.to_dict()["data"]["gates"]["min_gain"] == gain + 0.01
