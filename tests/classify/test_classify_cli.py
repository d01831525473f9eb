"""`terrainctl simulate vibration`, `terrainctl train` and `terrainctl classify` end to end, and
the model-file guarantees (versioned, checksummed, no pickle)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.classify.modelfile import load_model_doc
from terrainctl.classify.pipeline import TrainedModel
from terrainctl.cli.main import app
from terrainctl.errors import ModelFileError
from terrainctl.io import load_log

runner = CliRunner()


def run(*args: str):
    res = runner.invoke(app, list(args))
    assert "Traceback" not in (res.stderr or ""), res.stderr
    return res


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("vib")
    for k, terrain in enumerate(("gravel", "mars1", "sand")):
        for r in range(3):
            res = run("simulate", "vibration", "--terrain", terrain, "--speed", "0.25", "--duration", "40",
                      "--seed", str(10 * k + r), "-o", str(d / f"{terrain}-{r}.csv"))
            assert res.exit_code == 0, res.stderr
    res = run("simulate", "vibration", "--left", "sand,gravel", "--right", "mars1", "--speed", "0.25",
              "--duration", "40", "--seed", "99", "-o", str(d / "mixed.csv"))
    assert res.exit_code == 0, res.stderr
    return d


def _train_logs(d: Path) -> list[str]:
    return sorted(str(p) for p in d.glob("*-?.csv"))


def test_simulate_vibration_writes_log_and_truth(sim_dir):
    log = load_log([sim_dir / "mixed.csv"])
    for ch in ("vertical_velocity", "pitch_rate", "roll_rate", "accel_z", "gyro_x", "gyro_y",
               "cmd_speed", "odom_speed", "terrain", "terrain_l", "terrain_r"):
        assert log.has(ch), ch
    truth = log.meta["truth"]
    assert truth["scenario"] == "vibration"
    assert [(iv["left"], iv["right"]) for iv in truth["terrain_intervals"]] == [("sand", "mars1"), ("gravel", "mars1")]
    assert log["vertical_velocity"].rate_hz == pytest.approx(100.0, rel=1e-6)


def test_simulate_same_seed_same_bytes(tmp_path):
    for name in ("a.csv", "b.csv"):
        assert run("simulate", "vibration", "-t", "grass", "--duration", "5", "--seed", "3",
                   "--effect", "noise:level=2", "-o", str(tmp_path / name)).exit_code == 0
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_simulate_bad_inputs_exit_codes(tmp_path):
    assert run("simulate", "vibration", "-t", "lava", "-o", str(tmp_path / "x.csv")).exit_code == 2
    assert run("simulate", "vibration", "-t", "sand", "--effect", "bulldozing", "-o", str(tmp_path / "x.csv")).exit_code == 2
    (tmp_path / "bad.json").write_text("{}")
    assert run("simulate", "vibration", "-t", "sand", "--vehicle-model", str(tmp_path / "bad.json"),
               "-o", str(tmp_path / "x.csv")).exit_code == 3


def test_noise_effect_scales_sensor_noise(tmp_path):
    from terrainctl.simulate.vibration import simulate_vibration
    quiet, _ = simulate_vibration(["asphalt"], duration=20, seed=1, noise_level=0.0)
    loud, _ = simulate_vibration(["asphalt"], duration=20, seed=1, noise_level=10.0)
    extra = np.std(loud["roll_rate"].v - quiet["roll_rate"].v)
    assert extra == pytest.approx(10 * 2e-3, rel=0.05)


@pytest.mark.parametrize("method", ["vibration", "svm", "tic"])
def test_train_cv_and_classify_json(sim_dir, tmp_path, method):
    model = tmp_path / f"{method}.json"
    res = run("train", "--method", method, *_train_logs(sim_dir), "--label-from", "sidecar",
              "-o", str(model), "--cv", "--json")
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("accuracy", "unknown_rate", "confusion", "per_class"):
        assert key in out
    assert out["confusion"]["labels"] == ["gravel", "mars1", "sand"]
    assert out["confusion"]["columns"][-1] == "unknown"
    assert np.sum(out["confusion"]["matrix"]) == out["n_segments"]
    assert out["accuracy"] > 0.7

    res = run("classify", str(sim_dir / "mixed.csv"), "--model", str(model), "--json", "--label-from", "terrain")
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert set(doc) >= {"segments", "summary"}
    seg = doc["segments"][0]
    assert set(seg) >= {"start_s", "end_s", "label", "side", "scores"}
    assert seg["end_s"] > seg["start_s"]
    assert sum(doc["summary"].values()) == pytest.approx(1.0)
    if method == "tic":
        sides = {s["side"] for s in doc["segments"]}
        assert sides == {"left", "right"}
        right = [s["label"] for s in doc["segments"] if s["side"] == "right"]
        assert np.mean([lab == "mars1" for lab in right]) > 0.6  # the right side stays on mars1


def test_label_from_dirname(tmp_path):
    for terrain in ("gravel", "sand"):
        for r in range(2):
            (tmp_path / terrain.upper()).mkdir(exist_ok=True)
            assert run("simulate", "vibration", "-t", terrain, "--duration", "20", "--seed", str(r),
                       "-o", str(tmp_path / terrain.upper() / f"run{r}.csv")).exit_code == 0
    logs = sorted(str(p) for p in tmp_path.glob("*/run?.csv"))
    res = run("train", "--method", "svm", *logs, "--label-from", "dirname", "-o", str(tmp_path / "m.json"), "--json", "--cv")
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["labels"] == ["GRAVEL", "SAND"] and out["accuracy"] > 0.9


def test_model_file_round_trip_and_tamper(sim_dir, tmp_path):
    model = tmp_path / "vib.json"
    assert run("train", "--method", "vibration", *_train_logs(sim_dir), "-o", str(model)).exit_code == 0
    doc = load_model_doc(model)
    assert doc["schema"] == "terrainctl.classifier" and doc["version"] == 1
    assert doc["tunables"]["threshold"] == 1.0 and doc["features"]["channels"] == ["accel_z"]
    m = TrainedModel.from_doc(doc)
    log = load_log([sim_dir / "sand-0.csv"])
    a = m.classify(log).labels
    b = TrainedModel.from_doc(load_model_doc(model)).classify(log).labels
    assert a == b

    text = model.read_text()
    body = json.loads(text)
    body["params"]["threshold"] = 0.1           # an edit that would change answers
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(body))
    with pytest.raises(ModelFileError, match="checksum"):
        load_model_doc(tampered)
    res = run("classify", str(sim_dir / "sand-0.csv"), "--model", str(tampered))
    assert res.exit_code == 3 and "checksum" in res.stderr

    body = json.loads(text)
    body["version"] = 99
    (tmp_path / "future.json").write_text(json.dumps(body))
    assert run("classify", str(sim_dir / "sand-0.csv"), "--model", str(tmp_path / "future.json")).exit_code == 3
    (tmp_path / "pickle.pkl").write_bytes(b"\x80\x04\x95\x00")
    assert run("classify", str(sim_dir / "sand-0.csv"), "--model", str(tmp_path / "pickle.pkl")).exit_code == 3
    (tmp_path / "other.json").write_text(json.dumps({"schema": "something.else", "version": 1}))
    assert run("classify", str(sim_dir / "sand-0.csv"), "--model", str(tmp_path / "other.json")).exit_code == 3


def test_svm_model_stores_plain_support_vectors(sim_dir, tmp_path):
    model = tmp_path / "svm.json"
    assert run("train", "--method", "svm", *_train_logs(sim_dir), "-o", str(model)).exit_code == 0
    params = load_model_doc(model)["params"]
    assert {"support_vectors", "dual_coef", "intercept", "gamma", "n_support"} <= set(params)
    assert len(params["support_vectors"]) == sum(params["n_support"])


def test_train_usage_errors(sim_dir, tmp_path):
    logs = _train_logs(sim_dir)
    assert run("train", "--method", "magic", *logs, "-o", str(tmp_path / "m.json")).exit_code == 2
    assert run("train", "--method", "svm", *logs, "--label-from", "nowhere", "-o", str(tmp_path / "m.json")).exit_code == 2
    assert run("train", "--method", "svm", *logs, "--smooth", "1.5", "-o", str(tmp_path / "m.json")).exit_code == 2
    one = [str(sim_dir / "sand-0.csv")]
    assert run("train", "--method", "svm", *one, "-o", str(tmp_path / "m.json")).exit_code == 5


def test_train_tune_reports_search(sim_dir, tmp_path):
    logs = _train_logs(sim_dir)
    res = run("train", "--method", "vibration", *logs, "--tune", "--json", "-o", str(tmp_path / "t.json"))
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    best = out["search"]["best"]
    assert out["search"]["n_candidates"] > 50
    assert out["tunables"]["threshold"] == best["threshold"] and out["tunables"]["p"] == best["p"]
    assert load_model_doc(tmp_path / "t.json")["features"]["band_hz"] == best["band_hz"]
    # Issue 14: every method has a search now (tic: travel per segment and smoothing).
    res = run("train", "--method", "tic", *logs, "--tune", "--json", "-o", str(tmp_path / "x.json"))
    assert res.exit_code == 0, res.stderr
    tic = json.loads(res.stdout)
    assert tic["search"]["best"]["segment_m"] in (0.5, 1.0, 2.0) and tic["search"]["n_candidates"] >= 5
