"""Classifier behaviour on simulated vibration data with known terrains (fixed seeds)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.svm import SVC

from terrainctl.classify.estimators import PNN, UNKNOWN, PairwiseVoting, SVMClassifier
from terrainctl.classify.evaluate import evaluate
from terrainctl.classify.pipeline import (TrainOptions, _stack, features_for, fit_model, leave_one_run_out,
                                         tune_vibration)
from terrainctl.classify.smoothing import smooth_probabilities
from terrainctl.simulate.vibration import simulate_vibration
from terrainctl.vibration.features import TICSpec, tic_segments, virtual_input_features
from terrainctl.vibration.model import pioneer3at

TABLE3_TERRAINS = ("gravel", "mars1", "sand")
TIC_TERRAINS = ("sand", "grass", "gravel", "asphalt")


# --------------------------------------------------------------------- evaluation arithmetic
def test_table3_confidences_reproduce_the_chapter():
    rows = {"gravel": (302, 2, 0, 8), "mars1": (5, 208, 3, 61), "sand": (0, 51, 139, 86)}
    actual, pred = [], []
    for a, counts in rows.items():
        for lab, c in zip(("gravel", "mars1", "sand", UNKNOWN), counts):
            actual += [a] * c
            pred += [lab] * c
    ev = evaluate(actual, pred)
    assert ev.matrix == [list(v) for v in rows.values()]
    assert ev.accuracy == pytest.approx(649 / 865)
    conf = {k: v["confidence_equal_priors"] for k, v in ev.per_class.items()}
    assert conf["gravel"] == pytest.approx(0.982, abs=0.001)   # ">98 %"
    assert conf["mars1"] == pytest.approx(0.797, abs=0.001)    # "~80 %"
    assert conf["sand"] == pytest.approx(0.979, abs=0.001)     # ">97 %"
    assert ev.unknown_rate == pytest.approx(155 / 865)
    # unknowns count as misses in the recall, so balanced accuracy is the mean of the diagonal rates
    assert ev.balanced_accuracy == pytest.approx((302 / 312 + 208 / 277 + 139 / 276) / 3)


# --------------------------------------------------------------------- voting rules
def _voter(classes):
    m = PairwiseVoting()
    m.classes_ = list(classes)
    return m


@pytest.mark.parametrize("votes,expected", [
    ([[2, 0, 0], [0, 1, 0], [0, 1, 0]], "a"),          # two positive votes, nothing against
    ([[1, 0, 1], [0, 1, 1], [1, 0, 0]], UNKNOWN),      # a: as many unknown as positive votes
    ([[1, 0, 1], [0, 1, 0], [0, 1, 1]], UNKNOWN),      # same for a; nobody else qualifies
    ([[1, 1, 0], [1, 1, 0], [1, 1, 0]], UNKNOWN),      # cyclic: ties and negative votes
    ([[0, 0, 2], [1, 0, 1], [0, 1, 1]], UNKNOWN),      # b: 1 positive vs 1 unknown (rule c)
    ([[1, 1, 1], [0, 2, 1], [1, 1, 1], [2, 0, 1]], "d"),  # 4 classes: d has only +/unknown and wins
    ([[2, 1, 0], [0, 2, 1], [1, 1, 1], [2, 0, 1]], UNKNOWN),  # d clean but tied with a at 2
])
def test_voting_rules_exactly_as_the_chapter(votes, expected):
    classes = "abcd"[: len(votes)]
    v = np.array([votes])
    assert _voter(classes).decide(v) == [expected]


def test_pairwise_discriminant_is_fisher_direction():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(80, 6)) @ np.diag([3, 2, 1, 1, 0.5, 0.5])
    B = A[:60] + np.array([1.0, -0.5, 0.3, 0, 0, 0.2])
    X, y = np.vstack([A, B]), ["a"] * 80 + ["b"] * 60
    m = PairwiseVoting(p=6).fit(X, y)
    W = m.project(X)
    wa, wb = W[:80].mean(0), W[80:].mean(0)
    Sw = np.cov(W[:80].T, bias=True) + np.cov(W[80:].T, bias=True)
    fisher = np.linalg.solve(Sw, wa - wb)
    d = m.pairs_[0]["d"]
    np.testing.assert_allclose(d / np.linalg.norm(d), fisher / np.linalg.norm(fisher), atol=1e-8)


# --------------------------------------------------------------------- Table 3 reproduction
@pytest.fixture(scope="module")
def table3_split(table3_data):
    opts = TrainOptions(method="vibration", label_from="terrain", segment_s=1.0, channels=("accel_z",))
    feats = features_for(table3_data, opts)
    train = [f for f in feats if int(f.run.split("-")[1]) < 6]
    test = [f for f in feats if int(f.run.split("-")[1]) >= 6]  # 25 % of the data, whole runs
    return opts, train, test


def test_vibration_classifier_table3_quality(table3_split):
    opts, train, test = table3_split
    # Tunables (band, spacing, p, threshold) chosen by leave-one-run-out on the training runs.
    tuned, search = tune_vibration(train, opts)
    assert search["best"]["min_confidence"] >= 0.98
    model = fit_model(train, tuned)
    Xte, yte = _stack(test)
    pred = model.estimator.predict(Xte)
    ev = evaluate(yte, pred, list(TABLE3_TERRAINS))
    print("\n" + ev.table())
    assert ev.n >= 300
    assert ev.accuracy >= 649 / 865                       # Table 3: 75.0 % correct
    need = {"gravel": 0.98, "mars1": 0.80, "sand": 0.98}  # Table 3's confidences
    for lab, c in need.items():
        assert ev.per_class[lab]["confidence_equal_priors"] >= c, (lab, ev.per_class[lab])
    # The two alike terrains are the ones that need "unknown"; gravel hardly ever does.
    assert ev.per_class["gravel"]["unknown"] < 0.05
    assert ev.per_class["sand"]["unknown"] + ev.per_class["mars1"]["unknown"] > 0.05

    # Same features, scikit-learn LDA and SVM: they always answer, so they make more errors;
    # the voting classifier is the more trustworthy when it does answer.
    Xtr, ytr = _stack(train)
    lda = LinearDiscriminantAnalysis().fit(Xtr, ytr).predict(Xte)
    svm = SVC(C=10.0).fit((Xtr - Xtr.mean(0)) / Xtr.std(0), ytr).predict((Xte - Xtr.mean(0)) / Xtr.std(0))
    acc_lda, acc_svm = np.mean(lda == yte), np.mean(svm == yte)
    returned = np.array(pred) != UNKNOWN
    precision_vote = np.mean(np.array(pred)[returned] == yte[returned])
    print(f"LDA {acc_lda:.3f}  SVM {acc_svm:.3f}  voting: correct {ev.accuracy:.3f}, "
          f"precision {precision_vote:.3f}, unknown {ev.unknown_rate:.3f}")
    assert acc_lda > 0.75 and acc_svm > 0.75
    assert precision_vote > max(acc_lda, acc_svm)


def test_leave_one_run_out_on_simulated_runs(table3_split):
    opts, train, _ = table3_split
    ev, actual, predicted = leave_one_run_out(train, opts)
    assert ev.n == len(actual) == sum(int(f.labelled().sum()) for f in train)
    assert ev.accuracy > 0.75


# --------------------------------------------------------------------- TIC
def _tic_data(speed, seed, distance, left=None, right=None):
    spec, model = TICSpec(), pioneer3at()
    X, y = [], []
    for i, t in enumerate(TIC_TERRAINS):
        lt = left[i] if left else t
        rt = right[i] if right else t
        log, _ = simulate_vibration(left=[lt], right=[rt], speed=speed, duration=distance / speed, seed=seed + i)
        L, R = virtual_input_features(tic_segments(log, spec), spec, model)
        X += [L, R]
        y += [lt] * len(L) + [rt] * len(R)
    return np.vstack(X), np.array(y)


@pytest.fixture(scope="module")
def tic_models():
    return {v: PNN().fit(*_tic_data(v, 10, 60.0)) for v in (0.1, 0.3, 0.7, 1.0)}


def _weighted(model, X, y):
    return evaluate(y, model.predict(X), list(TIC_TERRAINS)).weighted_accuracy


def test_tic_same_speed_weighted_accuracy(tic_models):
    X, y = _tic_data(0.3, 500, 30.0)
    assert _weighted(tic_models[0.3], X, y) >= 0.9589  # the paper's 95.89 %


@pytest.mark.parametrize("train_v,test_v", [(1.0, 0.1), (0.3, 0.1), (0.1, 0.3), (0.1, 0.7), (0.3, 1.0)])
def test_tic_across_speeds(tic_models, train_v, test_v):
    """Speed ratios r = test/train from 1/10 to 7: weighted accuracy >= 85 %."""
    X, y = _tic_data(test_v, 700, 30.0)
    assert _weighted(tic_models[train_v], X, y) >= 0.85


def test_tic_mixed_terrain_close_to_single(tic_models):
    single = _weighted(tic_models[0.3], *_tic_data(0.3, 900, 30.0))
    left = ["sand", "grass", "gravel", "asphalt"]
    right = ["asphalt", "gravel", "sand", "grass"]
    mixed = _weighted(tic_models[0.3], *_tic_data(0.3, 900, 30.0, left=left, right=right))
    assert mixed >= single - 0.03


def test_output_spectrum_classifier_is_speed_dependent(tic_models):
    """Control: the same PNN on the log-PSD of the raw outputs (no inversion, no spatial
    mapping) loses accuracy across speeds, which is what TIC removes."""
    from terrainctl.vibration.features import cut_segments, logpsd_features, PSDSpec
    spec = PSDSpec(channels=("vertical_velocity", "roll_rate"), segment_s=2.0, band_hz=(0.5, 45.0), spacing_hz=1.0)

    def data(v, seed):
        X, y = [], []
        for i, t in enumerate(TIC_TERRAINS):
            log, _ = simulate_vibration([t], speed=v, duration=60.0 / v if v < 0.5 else 60.0, seed=seed + i)
            f = logpsd_features(cut_segments(log, spec.channels, spec.segment_s), spec)
            X.append(f)
            y += [t] * len(f)
        return np.vstack(X), np.array(y)
    m = PNN().fit(*data(0.3, 10))
    X, y = data(1.0, 700)
    acc_out = np.mean(np.array(m.predict(X)) == y)
    Xt, yt = _tic_data(1.0, 700, 30.0)
    assert _weighted(tic_models[0.3], Xt, yt) > acc_out + 0.1


# --------------------------------------------------------------------- SVM stored as plain data
def test_svm_plain_data_matches_sklearn():
    rng = np.random.default_rng(1)
    X = np.vstack([rng.normal(m, 1.0, size=(60, 5)) for m in (0, 1.5, 3)])
    y = np.repeat(["a", "b", "c"], 60)
    m = SVMClassifier(C=3.0).fit(X, y)
    clone = SVMClassifier.from_params(m.to_params())
    Z = (X - X.mean(0)) / X.std(0)
    ref = SVC(C=3.0, gamma="scale", decision_function_shape="ovo").fit(Z, y)
    Xq = rng.normal(1.5, 2.0, size=(200, 5))
    Zq = (Xq - X.mean(0)) / X.std(0)
    np.testing.assert_allclose(clone.decision(Xq), ref.decision_function(Zq), atol=1e-8)
    assert clone.predict(Xq) == list(ref.predict(Zq))
    # binary problems use scikit-learn's flipped sign convention internally
    two = SVMClassifier(C=3.0).fit(X[:120], y[:120])
    ref2 = SVC(C=3.0).fit((X[:120] - X[:120].mean(0)) / X[:120].std(0), y[:120])
    assert SVMClassifier.from_params(two.to_params()).predict(Xq) == \
        list(ref2.predict((Xq - X[:120].mean(0)) / X[:120].std(0)))


# --------------------------------------------------------------------- temporal smoothing
def test_smoothing_fixes_isolated_errors_and_keeps_changes():
    rng = np.random.default_rng(2)
    truth = np.array([0] * 40 + [1] * 40)
    prob = np.full((80, 2), 0.3)
    prob[np.arange(80), truth] = 0.7
    flip = rng.random(80) < 0.2          # 20 % of segments confidently wrong
    prob[flip] = prob[flip][:, ::-1]
    raw = np.mean(np.argmax(prob, 1) == truth)
    post = smooth_probabilities(prob, 0.95)
    smoothed = np.mean(np.argmax(post, 1) == truth)
    assert raw < 0.85 and smoothed >= 0.95
    assert np.argmax(post[5]) == 0 and np.argmax(post[75]) == 1


def test_smoothing_option_changes_results_on_a_terrain_change():
    log, _ = simulate_vibration(["mars1", "sand"], speed=0.25, duration=120, seed=3)
    train = [simulate_vibration([t], speed=0.25, duration=120, seed=20 + i)[0] for i, t in enumerate(("mars1", "sand"))]
    opts = TrainOptions(method="svm", label_from="terrain")
    model = fit_model(features_for(train, opts), opts)
    feats = model.segment_features(log, "terrain")
    plain, _ = model.predict_features(feats)
    model.tunables["smooth"] = 0.95
    smooth, _ = model.predict_features(feats)
    acc = lambda p: np.mean([a == b for a, b in zip(p, feats.y) if b])  # noqa: E731
    assert acc(smooth) >= acc(plain)


def test_tic_tolerates_moderate_model_error(tic_models):
    """The paper: 0-15 % random error in G costs little. Logs simulated with every coefficient
    of G perturbed by up to 15 %, classified with the nominal model."""
    spec, model = TICSpec(), pioneer3at()
    X, y = [], []
    for i, t in enumerate(TIC_TERRAINS):
        log, _ = simulate_vibration([t], speed=0.3, duration=100, seed=300 + i, model_error=0.15)
        L, R = virtual_input_features(tic_segments(log, spec), spec, model)
        X += [L, R]
        y += [t] * (len(L) + len(R))
    assert evaluate(y, tic_models[0.3].predict(np.vstack(X))).weighted_accuracy >= 0.9
