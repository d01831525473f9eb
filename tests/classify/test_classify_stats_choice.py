"""`svm --tune` with --stats-channels and the SVM_STATS_CHOICE grid also scores the log-PSDs
alone (the default grid keeps the statistics): the statistics columns are dropped exactly (same features as extracting without them), the choice reaches the model file's
feature definition, is printed, and the nested evaluation uses it per fold."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.classify.pipeline import (
    TrainedModel,
    TrainOptions,
    collect_features,
    fit_model,
    nested_cv,
    tuned_features,
    tuning_cache,
)
from terrainctl.classify.tuning import (
    SVM_GRID,
    SVM_STATS_CHOICE,
    tune_svm,
    without_stats,
)
from terrainctl.cli.main import app
from terrainctl.simulate.vibration import simulate_vibration

TERRAINS = ("gravel", "mars1", "sand")
# A per-run level that says nothing about the terrain: each level is shared by runs of two
# different terrains, so it can only mislead a classifier that uses it.
LEVELS = {"gravel-0": 2.0, "gravel-1": 6.0, "mars1-0": 6.0, "mars1-1": 10.0, "sand-0": 10.0, "sand-1": 2.0}


@pytest.fixture(scope="module")
def runs():
    out = []
    rng = np.random.default_rng(31)
    for k, terrain in enumerate(TERRAINS):
        for r in range(2):
            log, _ = simulate_vibration([terrain], speed=0.25, duration=24.0, seed=310 + 10 * k + r)
            log.run = f"{terrain}-{r}"
            t = log["accel_z"].t
            log.add("motor_current_l", t, LEVELS[log.run] + 0.1 * rng.standard_normal(t.size), "A")
            out.append(log)
    return out


def test_without_stats_equals_extracting_without_them(runs):
    with_stats = TrainOptions(method="svm", label_from="sidecar", segment_s=2.0, stats_channels=("motor_current_l",))
    plain = TrainOptions(method="svm", label_from="sidecar", segment_s=2.0)
    a = collect_features(runs, with_stats)[0]
    b = collect_features(runs, plain)[0]
    for fa, fb in zip(a, b):
        assert fa.X.shape[1] == fb.X.shape[1] + 2
        stripped = without_stats(fa, with_stats)
        np.testing.assert_array_equal(stripped.X, fb.X)
        assert stripped.raw[2].shape[1] == 0 and stripped.y == fb.y


def test_search_covers_both_and_the_model_matches_the_choice(runs):
    opts = TrainOptions(method="svm", label_from="sidecar", stats_channels=("motor_current_l",), tune=True)
    grid = {"segment_s": (2.0,), "svm_c": (10.0,), "smooth": (None,), "stats": (True, False)}
    cache = tuning_cache(runs, opts, grid)
    tuned, search = tune_svm(cache.by_key, opts, grid)
    assert search["n_candidates"] == 2
    assert search["best"]["stats_channels"] == (",".join(tuned.stats_channels) or "none")
    full = cache.by_key[2.0][0].X.shape[1]
    # Forcing each variant: the features handed to the fit have the chosen width.
    for keep, width in ((True, full), (False, full - 2)):
        t2, _ = tune_svm(cache.by_key, opts, dict(grid, stats=(keep,)))
        assert tuple(t2.stats_channels) == (("motor_current_l",) if keep else ())
        assert tuned_features(cache, t2)[0].X.shape[1] == width


def test_dropped_statistics_reach_the_model_file_and_classify(runs):
    opts = TrainOptions(method="svm", label_from="sidecar", stats_channels=("motor_current_l",), tune=True)
    grid = {"segment_s": (2.0,), "svm_c": (10.0,), "smooth": (None,), "stats": (False,)}
    cache = tuning_cache(runs, opts, grid)
    tuned, search = tune_svm(cache.by_key, opts, grid)
    feats = tuned_features(cache, tuned)
    model = fit_model(feats, tuned)
    assert search["best"]["stats_channels"] == "none"
    assert model.features["stats_channels"] == []
    again = TrainedModel.from_doc(json.loads(json.dumps(model.to_doc())))
    res = again.classify(runs[0], label_from="sidecar")
    assert len(res.labels) == feats[0].n
    ev, choices = nested_cv(cache, opts, lambda inner, o: tune_svm(inner.by_key, o, grid))
    assert len(choices) == len(runs) and all(c["stats_channels"] == "none" for c in choices)
    assert ev.n == sum(int(f.labelled().sum()) for f in feats)


def test_misleading_level_is_dropped_by_the_search(runs):
    """The level pairs runs of different terrains, so leave-one-run-out with it scores worse
    than the spectra alone on these runs; the search must prefer dropping it."""
    opts = TrainOptions(method="svm", label_from="sidecar", stats_channels=("motor_current_l",), tune=True)
    grid = {"segment_s": (2.0,), "svm_c": (10.0,), "smooth": (None,), "stats": (True, False)}
    cache = tuning_cache(runs, opts, grid)
    tuned, search = tune_svm(cache.by_key, opts, grid)
    with_acc = tune_svm(cache.by_key, opts, dict(grid, stats=(True,)))[1]["best"]["accuracy"]
    without_acc = tune_svm(cache.by_key, opts, dict(grid, stats=(False,)))[1]["best"]["accuracy"]
    assert search["best"]["accuracy"] == max(with_acc, without_acc)
    # Held out, a run's level points at a terrain it is not (measured: 83 % with it, 97 % without).
    assert without_acc > with_acc and tuned.stats_channels == ()
    assert search["best"]["stats_channels"] == "none"


def test_default_grid_keeps_the_statistics_and_says_so(tmp_path, runs):
    from terrainctl.io import write_log
    paths = []
    for log in runs:
        paths.append(str(tmp_path / f"{log.run}.csv"))
        write_log(log, paths[-1], "csv")
    res = CliRunner().invoke(app, ["train", "--method", "svm", *paths, "--label-from", "terrain", "--tune",
                                   "--stats-channels", "motor_current_l", "-o", str(tmp_path / "m.json")])
    assert res.exit_code == 0, res.stderr
    assert "--tune chose" in res.stderr and "stats_channels motor_current_l" in res.stderr
    doc = json.loads((tmp_path / "m.json").read_text())
    assert doc["features"]["stats_channels"] == ["motor_current_l"]
    assert SVM_GRID["stats"] == (True,) and SVM_STATS_CHOICE["stats"] == (True, False)
