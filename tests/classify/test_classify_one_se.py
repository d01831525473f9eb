"""Issue 14b: the ensemble's search chooses the segment length by the one-standard-error rule on
held-out log-probabilities of the true terrain (tuning.one_se_choice), not by accuracy after
smoothing, which with one terrain per run is all-or-nothing per run."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.classify import tuning
from terrainctl.classify.pipeline import TrainOptions, fit_model
from terrainctl.classify.tuning import LOG_FLOOR, one_se_choice, true_log_probabilities
from terrainctl.log import Channel
from terrainctl.simulate.vibration import simulate_vibration


def _cand(value, tag, per_run, classes=None):
    """A scored candidate whose held-out runs have the given mean log-probabilities (each run
    two segments, one at mean - 0.1 and one at mean + 0.1)."""
    runs, logp, truth = [], [], []
    for k, m in enumerate(per_run):
        runs += [f"r{k}", f"r{k}"]
        logp += [m - 0.1, m + 0.1]
        truth += [classes[k] if classes else "a"] * 2
    return (value, tag, {"tag": tag}, (truth, runs, logp))


def test_the_shortest_setting_within_one_se_is_kept():
    rng = np.random.default_rng(1)
    base = rng.normal(-0.5, 0.2, 30)
    se = base.std(ddof=1) / np.sqrt(base.size)
    long_best = _cand(5.0, "long", base)
    short_close = _cand(2.0, "short", base - 0.5 * se)   # within one SE of the best
    chosen, rule = one_se_choice([short_close, long_best])
    assert chosen[1] == "short" and rule["se"] == pytest.approx(se)
    short_far = _cand(2.0, "short", base - 1.5 * se)      # more than one SE below
    chosen, _ = one_se_choice([short_far, long_best])
    assert chosen[1] == "long"


def test_within_the_kept_setting_the_class_balanced_score_decides():
    # per-run means equal, but "b" holds the minority terrain better: balanced mean decides
    classes = ["maj"] * 9 + ["min"]
    a = _cand(2.0, "a", [-0.2] * 9 + [-2.0], classes)
    b = _cand(2.0, "b", [-0.3] * 9 + [-1.1], classes)
    assert np.mean([-0.2] * 9 + [-2.0]) == pytest.approx(np.mean([-0.3] * 9 + [-1.1]))
    chosen, rule = one_se_choice([a, b])
    assert chosen[1] == "b" and rule["chosen_balanced_log_probability"] == pytest.approx((-0.3 - 1.1) / 2)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-6.0, 0.0), min_size=2, max_size=12), st.floats(0.0, 3.0), st.integers(0, 999))
def test_the_choice_is_never_worse_than_one_se_below_the_best(per_run, shift, seed):
    rng = np.random.default_rng(seed)
    cands = [_cand(float(v), f"c{v}", np.array(per_run) - shift * rng.random()) for v in range(4)]
    chosen, rule = one_se_choice(cands)
    assert rule["chosen_mean_log_probability"] >= rule["best_mean_log_probability"] - rule["se"] - 1e-12
    # and no earlier (simpler) setting was within one SE
    earlier = [c for c in cands if c[0] < chosen[0]]
    for c in earlier:
        assert np.mean(c[3][2]) < rule["best_mean_log_probability"] - rule["se"]


def _run(terrain, speed, seed):
    """A simulated straight run whose wheels turn at the odometry speed (for the speed covariate)."""
    log, _ = simulate_vibration([terrain], speed=speed, duration=20.0, seed=seed)
    log.run, o = f"{terrain}-{seed}", log["odom_speed"]
    log.channels.update({n: Channel(n, "m/s", o.t.copy(), o.v.copy()) for n in ("wheel_speed_l", "wheel_speed_r")})
    return log


@pytest.fixture(scope="module")
def runs():
    return [_run(t, s, 700 + 10 * k + r) for k, t in enumerate(("gravel", "sand"))
            for r, s in enumerate((0.15, 0.3, 0.45))]


def test_true_log_probabilities_follow_the_model_and_are_floored(runs):
    opts = TrainOptions(method="ensemble", label_from="sidecar", segment_s=2.0, class_weight="balanced")
    from terrainctl.classify.pipeline import collect_features
    feats, _ = collect_features(runs, opts)
    model = fit_model(feats[1:], opts)
    lp = true_log_probabilities(model, feats[0])
    prob = model.probabilities(feats[0])
    col = model.labels.index(feats[0].y[0])
    assert np.allclose(lp, np.log(np.maximum(prob[:, col], LOG_FLOOR)))
    assert min(lp) >= np.log(LOG_FLOOR) and max(lp) <= 0.0
    model.tunables["smooth"] = "run"  # one terrain per run: every segment the same probability
    assert np.ptp(true_log_probabilities(model, feats[0])) < 1e-12


def test_the_ensemble_search_uses_the_one_se_rule(runs):
    assert tuning.GRIDS["ensemble"]["objective"] == tuning.ONE_SE
    opts = TrainOptions(method="ensemble", label_from="sidecar", class_weight="balanced", tune=True)
    grid = {"segment_s": (2.0, 4.0), "smooth": (None, "run"), "objective": tuning.ONE_SE}
    cache = tuning.tuning_cache(runs, opts, grid)
    tuned, search = tuning.tune(cache, opts, grid)
    assert search["objective"] == tuning.ONE_SE_TEXT and search["n_candidates"] == 4
    assert tuned.segment_s in (2.0, 4.0) and tuned.smooth in (None, "run")
    rule = search["one_se"]
    assert rule["chosen_mean_log_probability"] >= rule["best_mean_log_probability"] - rule["se"]
