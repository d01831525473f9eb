"""`svm --tune`: the leave-one-run-out search over segment length, C and smoothing, its nested
evaluation (no outer held-out run ever reaches the search), and the balanced / run-balanced
scores reported beside accuracy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.classify import tuning
from terrainctl.classify.evaluate import evaluate
from terrainctl.classify.pipeline import (SVM_GRID, TrainOptions, leave_one_run_out, nested_leave_one_run_out,
                                          svm_features_by_segment, train, tune_svm)
from terrainctl.cli.main import app
from terrainctl.simulate.vibration import simulate_vibration

TERRAINS = ("gravel", "mars1", "sand")


def test_balanced_and_run_balanced_accuracy():
    # Run r1: four "a" segments, all right; run r2: one "a" wrong, one "b" right.
    actual = ["a", "a", "a", "a", "a", "b"]
    pred = ["a", "a", "a", "a", "b", "b"]
    runs = ["r1"] * 4 + ["r2"] * 2
    ev = evaluate(actual, pred, runs=runs)
    assert ev.accuracy == pytest.approx(5 / 6)
    assert ev.balanced_accuracy == pytest.approx((4 / 5 + 1.0) / 2)
    assert ev.run_balanced_accuracy == pytest.approx((1.0 + 0.5) / 2)
    assert evaluate(actual, pred).run_balanced_accuracy is None
    with pytest.raises(ValueError):
        evaluate(actual, pred, runs=runs[:-1])


@pytest.fixture(scope="module")
def small_runs():
    """Three runs of 30 s per terrain at speeds spread over 0.1-0.4 m/s (fixed seeds)."""
    rng = np.random.default_rng(400)
    runs = []
    for k, terrain in enumerate(TERRAINS):
        for r in range(3):
            log, _ = simulate_vibration([terrain], speed=float(rng.uniform(0.1, 0.4)), duration=30.0,
                                        seed=400 + 10 * k + r)
            log.run = f"{terrain}-{r}"
            runs.append(log)
    return runs


def test_nested_with_a_single_candidate_is_plain_leave_one_run_out(small_runs):
    grid = {"segment_s": (2.0,), "svm_c": (10.0,), "smooth": (None,)}
    opts = TrainOptions(method="svm", label_from="sidecar", segment_s=2.0)
    by_segment = svm_features_by_segment(small_runs, opts, grid)
    nested, choices = nested_leave_one_run_out(by_segment, opts, grid)
    plain, _, _ = leave_one_run_out(by_segment[2.0], opts)
    assert nested.matrix == plain.matrix
    assert nested.run_balanced_accuracy == pytest.approx(plain.run_balanced_accuracy)
    assert [c["run"] for c in choices] == [f.run for f in by_segment[2.0]]


def test_nested_search_never_sees_the_held_out_run(small_runs, monkeypatch):
    grid = {"segment_s": (2.0, 3.0), "svm_c": (1.0, 10.0), "smooth": (None, 0.9)}
    opts = TrainOptions(method="svm", label_from="sidecar")
    by_segment = svm_features_by_segment(small_runs, opts, grid)
    seen: list[set[str]] = []
    real = tuning.tune_svm

    def spy(inner, o, g=None):
        seen.append({f.run for feats in inner.values() for f in feats})
        return real(inner, o, g)

    monkeypatch.setattr(tuning, "tune_svm", spy)
    ev, choices = nested_leave_one_run_out(by_segment, opts, grid)
    all_runs = {f.run for f in by_segment[2.0]}
    assert len(seen) == len(all_runs) == len(choices)
    for c, runs in zip(choices, seen):
        assert c["run"] not in runs and runs == all_runs - {c["run"]}
        assert c["segment_s"] in grid["segment_s"] and c["C"] in grid["svm_c"] and c["smooth"] in grid["smooth"]
    # Simulated gravel / mars1 / sand: the SVM is ~96 % right on 1-s segments (docs/classify.md).
    assert ev.accuracy >= 0.9


def test_tune_svm_reports_the_best_candidate(small_runs):
    opts = TrainOptions(method="svm", label_from="sidecar", tune=True)
    model, feats, extra = train(small_runs, opts)
    best = extra["search"]["best"]
    n_cand = len(SVM_GRID["segment_s"]) * len(SVM_GRID["svm_c"]) * len(SVM_GRID["smooth"])
    assert extra["search"]["n_candidates"] == n_cand
    assert model.features["segment_s"] == best["segment_s"]
    assert model.tunables["C"] == best["C"] and model.tunables["smooth"] == best["smooth"]
    assert all(f.start_s[1] - f.start_s[0] == pytest.approx(best["segment_s"]) for f in feats)
    direct, search = tune_svm(svm_features_by_segment(small_runs, opts), opts)
    assert search["best"] == best and direct.svm_c == best["C"]


def test_cli_svm_tune_cv_is_nested(tmp_path):
    runner = CliRunner()

    def run(*args: str):
        res = runner.invoke(app, list(args))
        assert "Traceback" not in (res.stderr or ""), res.stderr
        return res

    logs = []
    for k, terrain in enumerate(TERRAINS):
        for r in range(2):
            logs.append(str(tmp_path / f"{terrain}-{r}.csv"))
            assert run("simulate", "vibration", "--terrain", terrain, "--speed", "0.25", "--duration", "30",
                       "--seed", str(10 * k + r), "-o", logs[-1]).exit_code == 0
    res = run("train", "--method", "svm", *logs, "--label-from", "sidecar", "--tune", "--cv", "--json",
              "-o", str(tmp_path / "s.json"))
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["evaluation"] == "nested leave-one-run-out"
    assert len(out["fold_choices"]) == len(logs)
    assert out["tunables"]["C"] in SVM_GRID["svm_c"] and out["tunables"]["smooth"] in SVM_GRID["smooth"]
    assert 0.0 <= out["run_balanced_accuracy"] <= 1.0 and out["balanced_accuracy"] >= 0.85
    res = run("train", "--method", "svm", *logs, "--label-from", "sidecar", "--cv", "--json",
              "-o", str(tmp_path / "p.json"))
    assert json.loads(res.stdout)["evaluation"] == "leave-one-run-out"
