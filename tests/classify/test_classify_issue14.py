"""Issue 14: leave-speed-out beside leave-one-run-out, nested --tune --cv for every method (two
runs too), runs a method cannot use are skipped with a reason, TIC on turning-in-place runs,
speed-aware feature options, the method registry and scikit-learn-style get_params."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.classify import methods, pipeline
from terrainctl.classify.crossval import cross_validate, speed_groups
from terrainctl.classify.estimators import PNN, PairwiseVoting, SVMClassifier
from terrainctl.classify.pipeline import (TrainOptions, TuningCache, collect_features, cv_units, nested_cv,
                                          tune_vibration, tuning_cache)
from terrainctl.cli.main import app
from terrainctl.log import Channel
from terrainctl.simulate.vibration import simulate_vibration
from terrainctl.vibration.features import PSDSpec, run_speed, tic_segments, TICSpec

TERRAINS = ("gravel", "mars1", "sand")


def _with_wheels(log, left: float | None = None, right: float | None = None):
    """Add wheel speeds (m/s): the odometry speed on both sides unless given."""
    o = log["odom_speed"]
    for name, val in (("wheel_speed_l", left), ("wheel_speed_r", right)):
        v = o.v.copy() if val is None else np.full(o.n, float(val))
        log.channels[name] = Channel(name, "m/s", o.t.copy(), v)
    return log


@pytest.fixture(scope="module")
def speed_runs():
    """Two runs per terrain, one at 0.15 m/s and one at 0.4 m/s, with wheel speeds."""
    runs = []
    for k, terrain in enumerate(TERRAINS):
        for r, speed in enumerate((0.15, 0.4)):
            log, _ = simulate_vibration([terrain], speed=speed, duration=30.0, seed=700 + 10 * k + r)
            log.run = f"{terrain}-{r}"
            runs.append(_with_wheels(log))
    return runs


def test_speed_groups_split_the_moving_runs_at_their_median(speed_runs):
    feats = collect_features(speed_runs, TrainOptions(method="svm", label_from="sidecar", segment_s=2.0))[0]
    groups = speed_groups(feats)
    assert sorted(groups["slower"]) == [f"{t}-0" for t in TERRAINS]
    assert sorted(groups["faster"]) == [f"{t}-1" for t in TERRAINS]
    assert groups["in place"] == []


def test_cross_validate_reports_both_protocols_and_the_spread(speed_runs):
    opts = TrainOptions(method="svm", label_from="sidecar", segment_s=2.0)
    feats = collect_features(speed_runs, opts)[0]
    res = cross_validate(feats, opts)
    loro, lso, same = res.pop("_evaluations")
    assert res["evaluation"] == "leave-one-run-out" and res["accuracy"] == loro.accuracy
    assert set(res["per_class"]) == set(TERRAINS) and 0 <= res["balanced_accuracy"] <= 1
    sp = res["run_spread"]
    assert sp["n_runs"] == 6 and sp["min"] <= sp["mean"] <= 1 and len(sp["per_run"]) == 6
    assert np.mean(list(sp["per_run"].values())) == pytest.approx(res["run_balanced_accuracy"])
    ls = res["leave_speed_out"]
    assert [f["held_out"] for f in ls["folds"]] == ["slower", "faster"]
    assert ls["n_segments"] == same.n and ls["not_scorable"] == {}
    assert "leave-speed-out" in res["expected_on_new_runs"]
    json.dumps({k: v for k, v in res.items()})  # plain data


def test_nested_vibration_search_never_sees_the_held_out_run(speed_runs, monkeypatch):
    opts = TrainOptions(method="vibration", label_from="sidecar", segment_s=1.0)
    cache = tuning_cache(speed_runs, opts)
    grid = {"band_hz": [(1.0, 50.0)], "spacing_hz": [1.0, 2.0], "p": [5], "threshold": [1.0]}
    seen = []

    def tuner(inner, o):
        seen.append(set(inner.runs()))
        return tune_vibration(inner.by_key[None], o, grid)

    ev, choices = nested_cv(cache, opts, tuner)
    runs = set(cache.runs())
    assert len(choices) == len(seen) == 6
    for c, s in zip(choices, seen):
        assert s == runs - {c["run"]} and c["spacing_hz"] in (1.0, 2.0)
    assert ev.n == sum(int(f.labelled().sum()) for f in cache.by_key[None])


def test_nested_cv_on_two_runs_that_each_cross_several_terrains():
    runs = []
    for r in range(2):
        log, _ = simulate_vibration(list(TERRAINS), speed=0.25, duration=45.0, seed=900 + r)
        log.run = f"mixed-{r}"
        runs.append(log)
    opts = TrainOptions(method="svm", label_from="sidecar", segment_s=2.0)
    grid = {"segment_s": (2.0,), "svm_c": (1.0, 10.0), "smooth": (None,)}
    cache = TuningCache(pipeline.svm_features_by_segment(runs, opts, grid), [])
    units = cv_units(cache.by_key[2.0][:1])
    assert len(units) >= 3 and all(len({y for y in u.y if y}) <= 1 for u in units)
    ev, choices = nested_cv(cache, opts, lambda inner, o: pipeline.tune_svm(inner.by_key, o, grid))
    assert [c["run"] for c in choices] == ["mixed-0", "mixed-1"]
    assert ev.accuracy >= 0.8


def test_turning_in_place_uses_the_track_speed():
    log, _ = simulate_vibration(["gravel"], speed=0.3, duration=20.0, seed=5)
    for name in ("odom_speed", "cmd_speed"):
        del log.channels[name]
    log.meta.pop("truth", None)
    t = log["accel_z"].t
    for name, v in (("wheel_speed_l", -0.3), ("wheel_speed_r", 0.3)):
        log.channels[name] = Channel(name, "m/s", t.copy(), np.full(t.size, v))
    assert run_speed(log) == pytest.approx(0.3)
    seg = tic_segments(log, TICSpec())
    assert seg.n >= 5 and np.allclose(seg.speed, 0.3)


def test_train_and_classify_skip_what_they_cannot_use(tmp_path, speed_runs):
    runner = CliRunner()
    paths = []
    for k, terrain in enumerate(TERRAINS):
        for r in range(2):
            p = tmp_path / f"{terrain}-{r}.csv"
            res = runner.invoke(app, ["simulate", "vibration", "--terrain", terrain, "--speed", "0.3",
                                      "--duration", "20", "--seed", str(k * 3 + r), "-o", str(p)])
            assert res.exit_code == 0, res.stderr
            paths.append(str(p))
    short = tmp_path / "short.csv"
    assert runner.invoke(app, ["simulate", "vibration", "--terrain", "sand", "--speed", "0.3", "--duration", "2",
                               "--seed", "9", "-o", str(short)]).exit_code == 0
    res = runner.invoke(app, ["train", "--method", "svm", *paths, str(short), "--label-from", "sidecar",
                              "--segment", "5", "-o", str(tmp_path / "m.json"), "--json"])
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert [s["run"] for s in out["skipped"]] == [short.name.removesuffix(".csv")] or \
        out["skipped"][0]["run"].endswith("short.csv")
    res = runner.invoke(app, ["classify", paths[0], str(short), "--model", str(tmp_path / "m.json")])
    assert res.exit_code == 0, res.stderr
    assert "skipped" in res.stderr and "short" in res.stderr
    res = runner.invoke(app, ["classify", str(short), "--model", str(tmp_path / "m.json")])
    assert res.exit_code == 5 and "Traceback" not in res.stderr


def test_motion_and_spatial_features_match_classify_window(speed_runs):
    for spec in (PSDSpec(segment_s=2.0, motion_features=True), PSDSpec(segment_s=2.0, frequency="spatial")):
        opts = TrainOptions(method="svm", label_from="sidecar", segment_s=2.0, frequency=spec.frequency,
                            motion_features=spec.motion_features)
        model, feats, _ = pipeline.train(speed_runs, opts)
        assert PSDSpec.from_dict(model.features) == spec
        log = speed_runs[1]
        f = model.segment_features(log, "sidecar")
        df = log.aligned(spec.columns(), rate_hz=100.0)
        window = df[spec.columns()].to_numpy().T[:, :200]
        assert model.classify_window(window, 100.0) == [("both", model.estimator.predict(f.X[:1])[0])]
    # a ground texture of 10 cycles/m meets the wheels at 2 Hz at 0.2 m/s and 5 Hz at 0.5 m/s:
    # mapped with the track speed, both peak at 10 cycles/m
    from terrainctl.vibration.features import spatial_logpsd, welch_psd
    spec = PSDSpec(segment_s=8.0, frequency="spatial", spatial_band=(2.0, 40.0), spatial_points=60)
    grid = np.geomspace(2.0, 40.0, 60)
    t = np.arange(800) / 100.0
    for u in (0.2, 0.5):
        f, p = welch_psd(np.sin(2 * np.pi * 10.0 * u * t)[None, None], 100.0, 400)
        row = spatial_logpsd(f, p, np.array([u]), spec)[0]
        assert grid[np.argmax(row)] == pytest.approx(10.0, rel=0.06)


def test_registry_and_get_params():
    assert set(methods.METHODS) == {"vibration", "tic", "mcr", "svm", "logistic", "ensemble"}
    assert pipeline.METHODS == tuple(methods.METHODS)
    for name, meth in methods.METHODS.items():
        assert meth.name == name and meth.estimators and meth.tune_help
    assert SVMClassifier(C=3.0).get_params() == {"C": 3.0, "gamma": "scale", "class_weight": None, "covariates": 0}
    assert PNN().get_params() == {"sigma": None}
    assert PairwiseVoting(threshold=2.0).get_params()["threshold"] == 2.0
    from terrainctl.vibration import features
    assert not hasattr(features, "_RESPONSES")
