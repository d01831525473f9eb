"""MCR-feature classifiers on the skid-steer simulator (VFR manoeuvres on four terrains)."""

from __future__ import annotations

import pytest

pytest.importorskip("terrainctl.mcr.features")

from terrainctl.classify.mcr import MCRRules  # noqa: E402
from terrainctl.classify.pipeline import TrainOptions, _stack, features_for, fit_model, leave_one_run_out  # noqa: E402
from terrainctl.simulate.robot import simulate_robot  # noqa: E402

TERRAINS = ("pavement", "grass", "gravel", "sand")


@pytest.fixture(scope="module")
def vfr_feats():
    runs = []
    for k, terrain in enumerate(TERRAINS):
        for r in range(3):
            log, _ = simulate_robot("vfr", terrain=terrain, seed=10 * k + r, duration=100)
            log.run = f"{terrain}-{r}"
            runs.append(log)
    opts = TrainOptions(method="mcr", label_from="terrain", mcr_window_s=20.0, mcr_classifier="rules")
    return opts, features_for(runs, opts)


def test_rules_follow_the_papers_logic(vfr_feats):
    opts, feats = vfr_feats
    model = fit_model(feats, opts)
    est = model.estimator
    assert isinstance(est, MCRRules)
    rules = {r["kind"]: r["label"] for r in est.rules_}
    # sand is told by its slip (w_diff < 0 at low command frequency), gravel by its noise;
    # pavement and grass by their curves.
    assert rules == {"slip": "sand", "noise": "gravel"}
    assert sorted(est.curve_classes_) == ["grass", "pavement"]
    X, y = _stack(feats)
    assert sum(p == t for p, t in zip(est.predict(X), y)) / len(y) > 0.9


@pytest.mark.parametrize("classifier", ["rules", "logistic"])
def test_mcr_leave_one_run_out(vfr_feats, classifier):
    opts, feats = vfr_feats
    opts = TrainOptions(**{**opts.__dict__, "mcr_classifier": classifier})
    ev, _, _ = leave_one_run_out(feats, opts)
    assert ev.accuracy >= 0.85, ev.table()


def test_mcr_rules_round_trip(vfr_feats):
    opts, feats = vfr_feats
    model = fit_model(feats, opts)
    clone = MCRRules.from_params(model.estimator.to_params())
    X, _ = _stack(feats)
    assert clone.predict(X) == model.estimator.predict(X)


def test_mcr_tune_keeps_the_window_and_nested_cv_runs(vfr_feats):
    """Issue 14: --tune for mcr searches the smoothing at the window given; nested CV works."""
    from terrainctl.classify.tuning import GRIDS, TuningCache, nested_cv, tune
    opts, feats = vfr_feats
    cache = TuningCache({20.0: feats}, [])
    tuned, search = tune(cache, opts)
    assert tuned.mcr_window_s == 20.0 and search["n_candidates"] == len(GRIDS["mcr"]["smooth"])
    ev, choices = nested_cv(cache, opts)
    assert len(choices) == len(feats) and all(c["mcr_window_s"] == 20.0 for c in choices)
    assert 0.0 <= ev.accuracy <= 1.0 and ev.n == sum(int(f.labelled().sum()) for f in feats)
