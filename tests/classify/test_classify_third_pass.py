"""Issue 14, third pass: one terrain per run (``--smooth run``), speed correction (within-terrain
regression of the features on log track speed), class weights, the ``logistic`` and
``ensemble`` methods and their model files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from terrainctl.classify.ensemble import EnsembleClassifier
from terrainctl.classify.estimators import (
    LogisticClassifier,
    SVMClassifier,
    within_class_slopes,
)
from terrainctl.classify.modelfile import load_model_doc, save_model_doc
from terrainctl.classify.pipeline import (
    TrainedModel,
    TrainOptions,
    collect_features,
    fit_model,
)
from terrainctl.classify.smoothing import parse_smooth, smooth, whole_run_probabilities
from terrainctl.cli.main import app
from terrainctl.errors import ModelFileError
from terrainctl.log import Channel
from terrainctl.simulate.vibration import simulate_vibration
from terrainctl.vibration.features import PSDSpec


# ----------------------------------------------------------------------------- one terrain per run
def test_parse_smooth_accepts_probabilities_and_run_only():
    assert parse_smooth(None) is None and parse_smooth("run") == "run" and parse_smooth(" RUN ") == "run"
    assert parse_smooth("0.9") == 0.9 and parse_smooth(0.98) == 0.98
    for bad in ("1.5", "0", "1", "often", True):
        with pytest.raises((TypeError, ValueError)):
            parse_smooth(bad)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 30), st.integers(2, 6), st.integers(0, 10_000))
def test_whole_run_posterior_is_the_floored_product_of_all_segments(n, k, seed):
    rng = np.random.default_rng(seed)
    prob = rng.dirichlet(np.ones(k), size=n)
    post = whole_run_probabilities(prob)
    assert post.shape == prob.shape and np.allclose(post.sum(axis=1), 1.0)
    assert np.allclose(post, post[0])  # one label for the whole run
    logmean = np.log(np.maximum(prob, 1e-3)).mean(axis=0)
    want = np.exp(logmean) / np.exp(logmean).sum()
    assert np.allclose(post[0], want)
    # the label is the sticky HMM's in the limit P -> 1 (the full product), unless two classes tie
    hmm = smooth(prob, 1 - 1e-12)[0]
    if np.sort(logmean)[-1] - np.sort(logmean)[-2] > 1e-6:
        assert np.argmax(post[0]) == np.argmax(hmm)


def test_run_smoothing_labels_a_noisy_single_terrain_run_right():
    rng = np.random.default_rng(3)
    prob = np.full((40, 3), 0.2)
    truth = 1
    prob[:, truth] = 0.45                       # weakly right on average...
    wrong = rng.choice(40, 16, replace=False)   # ...and 40 % of segments lean elsewhere
    prob[wrong] = [0.6, 0.3, 0.1]
    prob /= prob.sum(axis=1, keepdims=True)
    assert np.mean(np.argmax(prob, 1) == truth) <= 0.6
    assert np.all(np.argmax(smooth(prob, "run"), 1) == truth)


# ----------------------------------------------------------------------------- speed correction
@settings(max_examples=40, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.integers(0, 10_000))
def test_within_class_slopes_recover_the_shared_slope_despite_confounding(b, gap, seed):
    """Class means differ and each class is driven at its own speeds (confounded), yet the
    pooled within-class slope is the shared one; a plain regression is not."""
    rng = np.random.default_rng(seed)
    n = 200
    y = np.repeat(np.array(["a", "b"]), n)
    v = np.concatenate([rng.uniform(-1.0, -0.5, n), rng.uniform(0.5, 1.0, n)])
    X = (b * v + np.where(y == "a", 0.0, gap) + rng.normal(0, 0.1, 2 * n))[:, None]
    got = within_class_slopes(X, v[:, None], y)[0, 0]
    # standard error of a pooled slope: sigma / sqrt(sum of within-class centred v^2)
    vc = np.concatenate([v[:n] - v[:n].mean(), v[n:] - v[n:].mean()])
    se = 0.1 / np.sqrt(vc @ vc)
    assert abs(got - b) < 5 * se


def _speed_problem(rng, speeds, n=60):
    """Two terrains whose feature level rises by 2 per decade of speed; terrain b sits 0.6
    above a. Rows: (feature, noise feature, log10 speed)."""
    rows, labels = [], []
    for lab, level in (("a", 0.0), ("b", 0.6)):
        for u in speeds:
            lv = np.log10(u)
            f = level + 2.0 * lv + rng.normal(0, 0.1, n)
            rows.append(np.column_stack([f, rng.normal(0, 1, n), np.full(n, lv)]))
            labels += [lab] * n
    return np.vstack(rows), np.array(labels)


def test_speed_correction_lets_the_svm_classify_at_a_speed_it_never_saw():
    rng = np.random.default_rng(5)
    X, y = _speed_problem(rng, (0.2, 0.3))
    Xt, yt = _speed_problem(rng, (0.8,))
    plain = SVMClassifier(C=10).fit(X[:, :2], y)
    corrected = SVMClassifier(C=10, covariates=1).fit(X, y)
    acc_plain = np.mean(np.array(plain.predict(Xt[:, :2])) == yt)
    acc_corr = np.mean(np.array(corrected.predict(Xt)) == yt)
    # at 0.8 m/s both terrains lie above everything trained: uncorrected, all look like b
    assert acc_plain < 0.7 and acc_corr > 0.95
    assert corrected.slopes_.shape == (1, 2) and abs(corrected.slopes_[0, 0] - 2.0) < 0.3


def test_class_weight_raises_the_minority_recall():
    rng = np.random.default_rng(8)
    X = np.vstack([rng.normal(0, 1, (400, 2)), rng.normal(1.2, 1, (30, 2))])
    y = np.array(["many"] * 400 + ["few"] * 30)
    Xt = rng.normal(1.2, 1, (400, 2))
    for est in (LogisticClassifier, SVMClassifier):
        plain = np.mean(np.array(est(C=1.0).fit(X, y).predict(Xt)) == "few")
        weighted = np.mean(np.array(est(C=1.0, class_weight="balanced").fit(X, y).predict(Xt)) == "few")
        assert weighted > plain + 0.2, (est.__name__, plain, weighted)


# ----------------------------------------------------------------------------- methods and model files
def _with_wheels(log):
    o = log["odom_speed"]
    for name in ("wheel_speed_l", "wheel_speed_r"):
        log.channels[name] = Channel(name, "m/s", o.t.copy(), o.v.copy())
    return log


@pytest.fixture(scope="module")
def wheel_runs():
    runs = []
    for k, terrain in enumerate(("gravel", "mars1", "sand")):
        for r, speed in enumerate((0.15, 0.4)):
            log, _ = simulate_vibration([terrain], speed=speed, duration=20.0, seed=900 + 10 * k + r)
            log.run = f"{terrain}-{r}"
            runs.append(_with_wheels(log))
    return runs


@pytest.mark.parametrize("method", ["svm", "logistic", "ensemble"])
def test_model_files_round_trip_with_speed_correction_and_weights(tmp_path, wheel_runs, method):
    opts = TrainOptions(method=method, label_from="sidecar", segment_s=2.0, class_weight="balanced",
                        speed_correction=method != "logistic", smooth="run")
    feats, _ = collect_features(wheel_runs, opts)
    model = fit_model(feats, opts)
    path = tmp_path / "m.json"
    save_model_doc(path, model.to_doc())
    back = TrainedModel.from_doc(load_model_doc(path))
    assert back.tunables["smooth"] == "run" and back.tunables["class_weight"] == "balanced"
    for f in feats:
        a, sa = model.predict_features(f)
        b, sb = back.predict_features(f)
        assert a == b and np.allclose(sa, sb)
        assert len(set(a)) == 1  # one terrain per run
    # the on-line path reads the same columns (wheel speeds last) and gives the same label
    spec = PSDSpec.from_dict(model.features)
    log = wheel_runs[1]
    data = log.aligned(spec.columns(), rate_hz=100.0)[spec.columns()].to_numpy().T[:, :200]
    first = back.segment_features(log, "sidecar").X[:1]
    assert back.classify_window(data, 100.0) == [("both", back.estimator.predict(first)[0])]


def test_a_tampered_ensemble_or_slope_matrix_is_refused(tmp_path, wheel_runs):
    opts = TrainOptions(method="ensemble", label_from="sidecar", segment_s=2.0, speed_correction=True)
    feats, _ = collect_features(wheel_runs, opts)
    doc = fit_model(feats, opts).to_doc()
    path = tmp_path / "m.json"
    for edit in (lambda d: d["params"]["svm"]["covariate_slopes"][0].pop(),
                 lambda d: d["params"].update(covariates=0),
                 lambda d: d["params"]["logistic"]["mu"].pop()):
        bad = json.loads(json.dumps(doc))
        edit(bad)
        save_model_doc(path, bad)  # a fresh checksum: only the schema can refuse it
        with pytest.raises(ModelFileError):
            TrainedModel.from_doc(load_model_doc(path))


def test_ensemble_probabilities_are_the_normalised_geometric_mean():
    rng = np.random.default_rng(2)
    X = np.vstack([rng.normal(0, 1, (80, 3)), rng.normal(1.5, 1, (80, 3))])
    y = np.array(["a"] * 80 + ["b"] * 80)
    ens = EnsembleClassifier(svm_c=10, logistic_c=0.1).fit(X, y)
    ps, pl = ens.svm_.probabilities(X), ens.logistic_.probabilities(X)
    g = np.sqrt(np.maximum(ps, 1e-3) * np.maximum(pl, 1e-3))
    assert np.allclose(ens.probabilities(X), g / g.sum(axis=1, keepdims=True))


def test_cli_trains_and_classifies_with_the_new_options(tmp_path):
    runner = CliRunner()
    paths = []
    for k, terrain in enumerate(("gravel", "sand")):
        for r in range(2):
            p = tmp_path / f"{terrain}-{r}.csv"
            res = runner.invoke(app, ["simulate", "vibration", "--terrain", terrain, "--speed", "0.3",
                                      "--duration", "20", "--seed", str(40 + k * 3 + r), "-o", str(p)])
            assert res.exit_code == 0, res.stderr
            paths.append(str(p))
    model = tmp_path / "m.json"
    res = runner.invoke(app, ["train", "--method", "ensemble", *paths, "--label-from", "sidecar", "--segment", "2",
                              "--class-weight", "balanced", "--smooth", "run", "-o", str(model), "--json"])
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["tunables"]["smooth"] == "run"
    res = runner.invoke(app, ["classify", paths[0], "--model", str(model), "--smooth", "0.9", "--json"])
    assert res.exit_code == 0, res.stderr
    assert {s["label"] for s in json.loads(res.stdout)["segments"]} <= {"gravel", "sand"}
    for bad in (["--smooth", "always"], ["--class-weight", "heavy"], ["--method", "vibration", "--speed-correction"]):
        args = ["train", "--method", "logistic", *paths, "--label-from", "sidecar", "-o", str(tmp_path / "x.json"), *bad]
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and "Traceback" not in res.stderr, (bad, res.stderr)
