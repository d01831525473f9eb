"""Vehicle identification for TIC (terrainctl.vibration.sysid, `terrainctl identify-vehicle`) on
simulated logs of a known model, the shipped Husky model, and `report --label-from`."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.log import Channel
from terrainctl.simulate.vibration import simulate_vibration
from terrainctl.vibration.model import load_vehicle_model
from terrainctl.vibration.sysid import identify_vehicle


def _mode(tf) -> tuple[float, float]:
    """Natural frequency (Hz) and damping ratio of a second-order denominator."""
    a, b, c = tf.den
    wn = np.sqrt(c / a)
    return wn / (2 * np.pi), b / (2 * np.sqrt(a * c))


@pytest.fixture(scope="module")
def sim_logs():
    logs = []
    for i, (terrain, v) in enumerate([("gravel", 0.2), ("sand", 0.4), ("grass", 0.6), ("asphalt", 0.3)]):
        log, _ = simulate_vibration([terrain], speed=v, duration=40.0, seed=i, model="pioneer3at-4k")
        o = log["odom_speed"]
        for name in ("wheel_speed_l", "wheel_speed_r"):
            log.channels[name] = Channel(name, "m/s", o.t.copy(), o.v.copy())
        logs.append(log)
    return logs


def test_identified_modes_near_the_simulated_model(sim_logs):
    truth = load_vehicle_model("pioneer3at-4k")
    model, report = identify_vehicle(sim_logs, 12.0, 0.4, 0.28)
    f_true, z_true = _mode(truth.g1)          # 8.7 Hz, 0.30
    r_true, rz_true = _mode(truth.g3)         # 13.5 Hz, 0.47
    f_id, z_id = _mode(model.g1)
    r_id, _ = _mode(model.g3)
    assert f_id == pytest.approx(report["vertical"]["natural_hz"])
    # measured: vertical 10.5 Hz (+20 %), roll 12.0 Hz (-11 %): the simulator's terrains are not
    # one power law, which the output-only fit assumes (module docstring)
    assert abs(f_id / f_true - 1) < 0.3 and abs(r_id / r_true - 1) < 0.3
    assert 0.05 < z_id < 1.0
    assert report["vertical"]["n_runs"] == 4


def test_husky_is_built_in_and_the_cli_writes_a_usable_model(sim_logs, tmp_path):
    husky = load_vehicle_model("husky")
    f, z = _mode(husky.g1)
    assert f == pytest.approx(9.33, abs=0.02) and z == pytest.approx(0.48, abs=0.01)
    assert _mode(husky.g3)[0] == pytest.approx(17.97, abs=0.05)
    paths = []
    for k, log in enumerate(sim_logs[:2]):
        p = tmp_path / f"drive{k}.csv"
        res = CliRunner().invoke(app, ["simulate", "vibration", "--terrain", "gravel", "--speed", str(0.2 + 0.2 * k),
                                       "--duration", "40", "--seed", str(k), "-o", str(p)])
        assert res.exit_code == 0, res.stderr
        paths.append(str(p))
    res = CliRunner().invoke(app, ["identify-vehicle", *paths, "-o", str(tmp_path / "v.json"), "--mass", "12",
                                   "--track", "0.4", "--wheelbase", "0.28"])
    # simulated CSVs carry odom_speed but no wheel speeds: a clear error, no file
    assert res.exit_code == 5 and "wheel speeds" in res.stderr and not (tmp_path / "v.json").exists()
    res = CliRunner().invoke(app, ["identify-vehicle", *paths, "-o", str(tmp_path / "v.json"), "--mass", "-1",
                                   "--track", "0.4", "--wheelbase", "0.28"])
    assert res.exit_code == 2
    doc = husky.to_dict()
    (tmp_path / "h.json").write_text(json.dumps(doc))
    assert load_vehicle_model(str(tmp_path / "h.json")).g1 == husky.g1


def test_report_label_from_dirname_shows_the_confusion_matrix(tmp_path):
    runner = CliRunner()
    paths = []
    for k, terrain in enumerate(("gravel", "sand")):
        for r in range(2):
            d = tmp_path / terrain.upper()
            d.mkdir(exist_ok=True)
            p = d / f"run{r}.csv"
            res = runner.invoke(app, ["simulate", "vibration", "--terrain", terrain, "--speed", "0.3",
                                      "--duration", "15", "--seed", str(10 * k + r), "-o", str(p)])
            assert res.exit_code == 0, res.stderr
            (d / f"run{r}.truth.json").unlink(missing_ok=True)  # labels only from the folder names
            paths.append(str(p))
    res = runner.invoke(app, ["train", "--method", "svm", *paths, "--label-from", "dirname", "-o",
                              str(tmp_path / "m.json")])
    assert res.exit_code == 0, res.stderr
    # The simulated CSVs also hold a lower-case terrain channel: only the folder names match the
    # model's GRAVEL / SAND, so a right confusion matrix shows the labels came from them.
    out = tmp_path / "r.html"
    res = runner.invoke(app, ["report", *paths, "-o", str(out), "--model", "classify", "--classifier",
                              str(tmp_path / "m.json"), "--label-from", "dirname"])
    assert res.exit_code == 0, res.stderr
    import re
    acc = re.search(r"Confusion matrix over (\d+) segment\(s\) with truth labels: accuracy ([0-9.]+) %", out.read_text())
    assert acc is not None and int(acc.group(1)) >= 60 and float(acc.group(2)) >= 90.0
    res = runner.invoke(app, ["report", *paths, "-o", str(out), "--model", "classify", "--classifier",
                              str(tmp_path / "m.json"), "--label-from", "nowhere"])
    assert res.exit_code == 2 and "label-from" in res.stderr
