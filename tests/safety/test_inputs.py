"""Issue 13 items 7, 8 (content), 9, 11, 12: damaged input reported, odd content not a bug,
model and calibration files validated in full, JSON errors on stdout, .ci/run says what it does."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest

from terrainctl.classify.modelfile import load_model_doc
from terrainctl.errors import ModelFileError

from .conftest import ROOT, SAMPLES, run


def _warnings(res) -> list[str]:
    return [ln for ln in res.stderr.splitlines() if ln.startswith("terrainctl: warning:")]


# -- item 7: damaged CSV -------------------------------------------------------------------------
DAMAGED = {
    "nonfinite.csv": ("t,gyro_z\n0,1\n0.1,inf\n0.2,-inf\n0.3,1e309\n0.4,2\n", "3 non-finite"),
    "huge.csv": ("t,gyro_z\n0,1\n0.1,-1e308\n0.2,2\n", "1 non-finite or out-of-range"),
    "short.csv": ("t,gyro_z,motor_current_l\n0,1,2\n0.1,2\n0.2,3,4\n", "1 row(s) with fewer cells"),
    "cut.csv": ("t,gyro_z\n0,1\n0.1,1.", "no newline"),
}


@pytest.mark.parametrize("name", sorted(DAMAGED))
def test_damaged_csv_is_warned_and_refused_with_strict(tmp_path, name):
    text, words = DAMAGED[name]
    p = tmp_path / name
    p.write_text(text)
    res = run("info", p, "--json")
    assert res.exit_code == 0, res.stderr
    assert any(words in w for w in _warnings(res)), res.stderr
    assert any(words in w for w in json.loads(res.stdout)["warnings"])
    res = run("info", p, "--strict", "--json")
    assert res.exit_code == 3 and words in res.stderr and "--strict" in res.stderr
    assert json.loads(res.stdout)["kind"] == "input"


def test_truncated_real_log_is_warned(robot_csv):
    """Cut a shipped log inside its last number (1.3 -> 1.): the reader says so."""
    data = robot_csv.read_bytes()
    cut = data.rstrip(b"\n")
    robot_csv.write_bytes(cut[: len(cut) - 3])
    res = run("export", robot_csv, "-o", robot_csv.with_name("out.csv"))
    assert res.exit_code == 0
    assert any("no newline" in w for w in _warnings(res))


def test_clean_csv_has_no_damage_warnings(robot_csv):
    res = run("info", robot_csv)
    assert res.exit_code == 0 and _warnings(res) == []


# -- item 8: content that used to be an internal error --------------------------------------------
def _json_mcap(path: Path, stamp_sec: int) -> Path:
    from mcap.writer import Writer
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(name="sensor_msgs/msg/Imu", encoding="jsonschema", data=b"{}")
        cid = w.register_channel(topic="/imu/data", message_encoding="json", schema_id=sid)
        for i in range(40):
            msg = {"header": {"stamp": {"sec": stamp_sec if i == 3 else i, "nanosec": 0}},
                   "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.1 * i},
                   "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.8}}
            w.add_message(cid, log_time=i * 10**9, publish_time=i * 10**9,
                          data=json.dumps(msg).encode())
        w.finish()
    return path


def test_odd_content_is_never_exit_1(tmp_path, robot_csv):
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf")
    wide = tmp_path / "wide.csv"
    wide.write_text("t," + "x" * (128 << 10) + "\n0,1\n0.1,2\n")
    stamp = _json_mcap(tmp_path / "stamp.mcap", 10**19)
    for args in (["info", bom], ["info", wide], ["info", stamp], ["export", stamp, "-o", tmp_path / "s.csv"]):
        res = run(*args)
        assert res.exit_code in (0, 2, 3, 4, 5), (args, res.stderr)
        assert "internal error" not in res.stderr and "Traceback" not in res.stderr
    import pandas as pd
    df = pd.read_csv(robot_csv)
    for c in ("motor_current_l", "motor_current_r"):
        df[c] = df[c].where(df[c].isna(), -1e308)
    df.to_csv(robot_csv, index=False)
    res = run("fit", robot_csv, "--model", "mcr")
    assert res.exit_code == 4, res.stderr           # no usable motor current left
    assert "RuntimeWarning" not in res.stderr and "overflow" not in res.stderr


# -- item 9: model and calibration files -----------------------------------------------------------
@pytest.fixture
def models(fuzz_bases) -> dict[str, Path]:
    return {k[len("model-"):]: v for k, v in fuzz_bases.items() if k.startswith("model-")}


def _resealed(doc: dict, tmp: Path, name: str = "m.json") -> Path:
    """The edited document with its checksum recomputed, as anyone can."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    canon = json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
    p = tmp / name
    p.write_text(json.dumps({**body, "sha256": hashlib.sha256(canon).hexdigest()}))
    return p


def _edit(doc: dict, path: str, value) -> dict:
    out = json.loads(json.dumps(doc))
    node = out
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return out


EDITS = [  # (model, field path, new value, words in the error)
    ("vibration", "version", 1.0, "version"),
    ("vibration", "version", True, "version"),
    ("vibration", "method", "svm", "method svm"),
    ("svm", "method", "vibration", "method vibration"),
    ("tic", "method", "mcr", "method mcr"),
    ("vibration", "params.mean", [0.0, 1.0], "U must be"),
    ("vibration", "params.p", "1", "params.p"),
    ("vibration", "params.threshold", None, "params.threshold"),
    ("svm", "params.support_vectors.0", [1.0], "rows differ"),
    ("svm", "params.n_support", [1, 1], "n_support"),
    ("svm", "params.gamma", -1.0, "params.gamma"),
    ("tic", "params.train_y.0", 7, "train_y"),
    ("tic", "params.sigma", 0, "params.sigma"),
    ("tic", "features.vehicle_model.G1.num", "1,2", "G1.num"),
    ("mcr-logistic", "params.coef.0", [], "rows differ"),
    ("mcr-rules", "params.curve_index.0", 999, "curve_index"),
    ("vibration", "labels", ["gravel", 3], "labels"),
    ("vibration", "labels", ["a", "b"], "labels and the estimator's classes differ"),
    ("vibration", "features.band_hz", [50.0, 1.0], "band_hz"),
    ("vibration", "features.channels", [], "channels"),
    ("vibration", "tunables.smooth", 1.5, "smooth"),
]


@pytest.mark.parametrize("model,path,value,words", EDITS)
def test_resealed_edits_are_refused_with_exit_3(models, tmp_path, model, path, value, words):
    doc = json.loads(models[model].read_text())
    p = _resealed(_edit(doc, path, value), tmp_path)
    with pytest.raises(ModelFileError, match=None) as err:
        load_model_doc(p)
    assert words in str(err.value), str(err.value)
    log = SAMPLES / "vibration_split.csv"
    res = run("classify", log, "--model", p, "--json")
    assert res.exit_code == 3, res.stderr
    assert json.loads(res.stdout)["kind"] == "input"


def test_untouched_models_still_load(models):
    for p in models.values():
        assert load_model_doc(p)["schema"] == "terrainctl.classifier"


def test_deep_large_and_special_model_files(models, tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 2000 + "]" * 2000)
    doc = json.loads(models["vibration"].read_text())
    nested = _resealed(_edit(doc, "provenance.x", json.loads("[" * 40 + "]" * 40)), tmp_path, "n.json")
    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate((64 << 20) + 1)
    nan = tmp_path / "nan.json"
    nan.write_text(models["vibration"].read_text().replace('"threshold": ', '"threshold": NaN, "x": ', 1))
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for p, words in ((deep, "nested"), (nested, "nested"), (big, "MiB"), (nan, "NaN"),
                     (fifo, "FIFO"), (Path("/dev/zero"), "device")):
        res = run("classify", SAMPLES / "vibration_split.csv", "--model", p)
        assert res.exit_code == 3, (p, res.stderr)
        assert words in res.stderr, res.stderr
    with pytest.raises(ModelFileError, match="regular file"):
        load_model_doc(fifo)


def test_calibration_schema(tmp_path):
    from terrainctl.terramechanics.drawbar import _checksum, load_calibration
    body = {"format": "terrainctl-drawbar-calibration", "version": 1, "model": "drawbar",
            "form": "DP/W = k1 T/(r W) - k2 theta1/2 + k3", "k1": 0.9, "k2": 0.8, "k3": 0.003,
            "n_samples": 100, "wheel_radius": 0.1, "wheel_width": 0.1, "residual_sd": 0.01,
            "sources": ["run01"], "stderr": {"k1": 0.01, "k2": 0.01, "k3": 0.001}}
    p = tmp_path / "cal.json"

    def write(b):
        p.write_text(json.dumps({**b, "sha256": _checksum(b)}))
        return p
    assert load_calibration(write(body)).k1 == 0.9
    for key, value in (("version", 1.0), ("version", True), ("k1", "0.9"), ("n_samples", 1.5),
                       ("wheel_radius", -0.1), ("sources", "run01"), ("stderr", {"k1": -1.0})):
        with pytest.raises(ModelFileError, match="invalid calibration|version"):
            load_calibration(write({**body, key: value}))


def test_docs_say_the_checksum_is_not_a_signature():
    text = (ROOT / "docs" / "cli.md").read_text()
    assert "detects accidents" in text and "**not\ntampering**" in text


# -- item 11: --json errors on stdout ---------------------------------------------------------------
def test_json_mode_errors_are_json_on_stdout(tmp_path, robot_csv):
    cases = [(["info", tmp_path / "missing.csv", "--json"], 3, "input"),
             (["fit", robot_csv, "--model", "mcr", "--side", "x", "--json"], 2, "usage"),
             (["export", robot_csv, "-o", robot_csv], 2, None),
             (["fit", robot_csv, "--model", "mcr", "--features", robot_csv, "--json"], 2, "output"),
             (["batch", "info", tmp_path / "none*.csv", "--json"], 2, "usage")]
    for args, code, kind in cases:
        res = run(*args)
        assert res.exit_code == code, (args, res.stderr)
        assert len(res.stderr.strip().splitlines()) >= 1
        if kind is None:
            assert res.stdout == ""
            continue
        doc = json.loads(res.stdout)
        assert doc["exit_code"] == code and doc["kind"] == kind
        assert doc["error"] in res.stderr


# -- item 12: .ci/run says when it installs system packages -----------------------------------------
def test_ci_run_announces_the_chromium_install():
    script = (ROOT / ".ci" / "run").read_text()
    block = script[script.index("command -v chromium"):]
    block = block[: block.index("fi\n")]
    echo = block.index("echo ")
    assert echo < block.index("apt-get update") and "chromium" in block[echo:block.index("\n", echo)]
    readme = (ROOT / "README.md").read_text()
    assert "system-wide" in readme and "chromium" in readme


def test_json_mode_parser_errors_are_json_too(capsys, robot_csv):
    """Errors the option parser finds before a command runs (`--bogus`, a missing option)."""
    from terrainctl.cli.common import run_app
    from terrainctl.cli.main import app
    for args in (["info", str(robot_csv), "--json", "--bogus"], ["fit", str(robot_csv), "--json"]):
        with pytest.raises(SystemExit) as stop:
            run_app(app, args)
        assert stop.value.code == 2
        out, err = capsys.readouterr()
        doc = json.loads(out)
        assert doc["exit_code"] == 2 and doc["kind"] == "usage" and doc["error"] in err
    with pytest.raises(SystemExit) as stop:
        run_app(app, ["info", str(robot_csv), "--bogus"])
    assert stop.value.code == 2 and capsys.readouterr().out == ""


def _damaged_db3(tmp_path, sql: str, params: tuple) -> Path:
    import shutil
    import sqlite3

    from .fuzz import make_bases
    bag = tmp_path / "bag"
    shutil.copytree(make_bases(tmp_path / "bases")["ros2"], bag)
    db = next(bag.glob("*.db3"))
    con = sqlite3.connect(db)
    con.execute(sql, params)
    con.commit()
    con.close()
    return bag


@pytest.mark.parametrize("case", ["text-cell", "nested-type-renamed"])
def test_damaged_ros2_database_is_an_input_error_or_a_partial_read(tmp_path, case):
    """Fuzz findings after the reader split: a TEXT cell that is not UTF-8 (apsw raises
    UnicodeDecodeError) and a definition whose nested type nobody defines (rosbags raises
    KeyError on the first message) were internal errors."""
    import json as _json
    if case == "text-cell":
        bag = _damaged_db3(tmp_path, "UPDATE message_definitions SET encoded_message_definition "
                           "= CAST(? AS TEXT) WHERE id = 1", (b"std_msgs/Header header\n\xcd\xff",))
    else:
        bag = _damaged_db3(tmp_path, "UPDATE message_definitions SET encoded_message_definition "
                           "= replace(encoded_message_definition, 'MSG: geometry_msgs/Quaternion', "
                           "'MSG: geometry_msgs/Quaternioz') WHERE id = 1", ())
    r = run("info", bag, "--json")
    assert r.exit_code in (0, 3), r.stderr
    assert "internal error" not in r.stderr and "Traceback" not in r.stderr
    doc = _json.loads(r.stdout)
    assert doc.get("exit_code", 0) == r.exit_code
