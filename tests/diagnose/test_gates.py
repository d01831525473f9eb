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
