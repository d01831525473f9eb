"""One soil model (issue 11 item 2): diagnose's soil baseline is the estimator of
`fit --model soil --method wong-reece`, with the same free parameters, weighting and --known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from terrainctl.diagnose.adapters import SoilAdapter
from terrainctl.diagnose.api import diagnose
from terrainctl.simulate.testbed import simulate_testbed
from terrainctl.terramechanics.estimate import estimate_wong_reece, known_parameters
from terrainctl.terramechanics.samples import testbed_samples


@pytest.fixture(scope="module")
def sandy_loam():
    log, truth = simulate_testbed("sandy_loam", seed=5, duration=8.0)
    return log, truth


def _fit(log, known=None):
    s = testbed_samples(log)
    fixed = known_parameters(known, s.wheel) if known else None
    return estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp, groups=s.run, fixed=fixed)


@pytest.mark.parametrize("known", [None, {"n": 0.7}])
def test_fit_and_diagnose_baseline_agree(sandy_loam, known):
    log, _ = sandy_loam
    wr = _fit(log, known)
    res = diagnose([log], "soil", max_steps=1, known=known)
    p = res.baseline["params"]
    assert abs(p["c"] - wr.c) < 0.005 * wr.c + 5.0                 # Pa
    assert abs(p["phi"] - wr.phi) < math.radians(0.02)
    for name in ("k", "K", "c1", "c2") + (() if known else ("n",)):
        assert p[name] == pytest.approx(wr.params[name], rel=0.01, abs=1e-3), name
    if known:
        assert "n" not in p and any("held fixed as known" in n for n in res.data["notes"])


def test_dataset_leaves_the_adapter_unchanged(sandy_loam):
    log, _ = sandy_loam
    ad = SoilAdapter()
    before = dict(ad.__dict__)
    ds = ad.dataset([log])
    assert ad.__dict__ == before and ds.problem is not None
    bound = ad.bound(ds)
    assert [q.name for q in bound.params] == ["c", "phi", "k", "n", "K", "c1", "c2"]
    assert bound.outputs == ("z", "T", "DP") and bound is not ad


def test_no_module_level_contact_cache():
    import terrainctl.diagnose.adapters as adapters
    assert not hasattr(adapters, "_CONTACT")


def test_null_across_soils_no_alarm():
    # The false alarms came from n held at dry sand's 1.1: soils with n 0.7 and 0.5.
    for soil, seed in (("sandy_loam", 3), ("clayey_soil", 4)):
        log, _ = simulate_testbed(soil, seed=seed, duration=8.0, loads=(20, 35, 50, 65, 80, 95))
        res = diagnose([log], "soil", max_steps=1)
        assert res.verdict == "no-missing-effect", (soil, res.message)
        assert np.isfinite(res.baseline["heldout_rmse"])


def test_progress_reports_every_stage(sandy_loam):
    log, _ = sandy_loam
    lines: list[str] = []
    diagnose([log], "soil", max_steps=1, progress=lines.append)
    assert lines[0].startswith("baseline fit on")
    assert lines[1] == "screening 1 of 6: bulldozing" and lines[6].startswith("screening 6 of 6")
    assert lines[-1] == "black-box residual check"
