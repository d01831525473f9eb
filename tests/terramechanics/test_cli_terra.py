"""CLI: `simulate testbed`, `fit --model soil|drawbar` JSON contract, calibration files."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app

runner = CliRunner()


def invoke(*args):
    res = runner.invoke(app, [str(a) for a in args])
    assert "Traceback" not in (res.stderr or "") + (res.stdout or "")
    return res


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("tb")
    a, b = d / "cal.csv", d / "val.csv"
    for path, seed in ((a, 1), (b, 2)):
        res = invoke("simulate", "testbed", "--soil", "sandy_loam", "--load", 30, "--load", 80,
                     "--load", 120, "--duration", 20, "--seed", seed, "-o", path)
        assert res.exit_code == 0, res.stderr
    return d, a, b


def test_simulate_writes_log_and_sidecar(logs):
    d, a, _ = logs
    truth = json.loads((d / "cal.csv.truth.json").read_text())
    assert truth["soil_name"] == "sandy_loam"
    assert [r["load_n"] for r in truth["runs"]] == [30.0, 80.0, 120.0]
    assert a.read_text().splitlines()[0].startswith("t,")


def test_fit_soil_wong_reece_json_contract(logs, tmp_path):
    _, a, _ = logs
    res = invoke("fit", a, "--model", "soil", "--json", "--plot", tmp_path)
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("model", "method", "c_kpa", "phi_deg", "ci", "n_samples", "condition_number"):
        assert key in out
    assert out["model"] == "soil" and out["method"] == "wong-reece" and out["estimator"] == "wong-reece"
    assert len(out["ci"]["c_kpa"]) == 2 and len(out["ci"]["phi_deg"]) == 2
    assert out["ci"]["c_kpa"][0] < out["c_kpa"] < out["ci"]["c_kpa"][1]
    assert abs(out["c_kpa"] / 1.7 - 1) < 0.3 and abs(out["phi_deg"] - 29.0) < 2.5
    assert out["samples"]["n_kept"] == out["n_samples"]
    assert (tmp_path / "soil_convergence.png").stat().st_size > 1000


def test_fit_soil_linearized_json(logs):
    _, a, _ = logs
    res = invoke("fit", a, "--model", "soil", "--method", "linearized", "--window", 30, "--json")
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["method"] == "linearized" and out["estimator"] == "linearized"
    assert out["linearized"]["running"]["window"] == 30
    assert out["condition_number"] > 1


def test_fit_soil_from_motor_current_map(logs):
    _, a, _ = logs
    res = invoke("fit", a, "--model", "soil", "--method", "linearized", "--torque-constant", 1.2,
                 "--current-offset", 0.3, "--json")
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["torque_source"] == "motor_current"


def test_fit_soil_known_pressure_sinkage_options(logs):
    _, a, _ = logs
    res = invoke("fit", a, "--model", "soil", "--pressure-sinkage", "sandy_loam", "--known", "k=0.025", "--json")
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["known"] == {"n": 0.7, "k_c": 5.3, "k_phi": 1515.0, "k": 0.025}
    params = out["params"]
    assert params["n"] == {"value": 0.7, "unit": "-", "fitted": False, "stderr": None}
    assert params["K"]["value"] == pytest.approx(5.3e3 / 0.1 + 1515.0e3, rel=1e-12)
    assert not params["k"]["fitted"] and params["c1"]["fitted"]
    assert set(out["correlations"]) == {"c", "phi", "c1", "c2"}
    assert abs(out["c_kpa"] / 1.7 - 1) < 0.3 and abs(out["phi_deg"] - 29.0) < 2.5
    for bad in (("--known", "n=0.7,k_c=5"), ("--known", "n=soft"), ("--known", "c=1.7"),
                ("--pressure-sinkage", "moon_dust")):
        res = invoke("fit", a, "--model", "soil", *bad)
        assert res.exit_code == 2 and res.stderr.count("\n") == 1, (bad, res.stderr)
    res = invoke("fit", a, "--model", "soil", "--method", "linearized", "--known", "k=0.02")
    assert res.exit_code == 2


def test_drawbar_calibrate_then_apply_and_tamper(logs, tmp_path):
    _, a, b = logs
    cal = tmp_path / "drawbar.json"
    res = invoke("fit", a, "--model", "drawbar", "--calibrate", cal, "--json")
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("model", "k1", "k2", "k3", "dp_over_w_error", "error_percent"):
        assert key in out
    assert set(out["dp_over_w_error"]) >= {"mean", "sd"}
    assert cal.is_file()
    res = invoke("fit", b, "--model", "drawbar", "--calibration", cal, "--json", "--plot", tmp_path)
    assert res.exit_code == 0, res.stderr
    applied = json.loads(res.stdout)
    assert applied["k1"] == out["k1"]
    assert abs(applied["dp_over_w_error"]["mean"]) < 0.01 and applied["dp_over_w_error"]["sd"] < 0.03
    assert (tmp_path / "drawbar_vs_slip.png").is_file()
    doc = json.loads(cal.read_text())
    doc["k3"] += 0.5
    cal.write_text(json.dumps(doc))
    res = invoke("fit", b, "--model", "drawbar", "--calibration", cal, "--json")
    assert res.exit_code == 3
    assert "checksum" in res.stderr
    # --json: the error as a JSON object on stdout as well (issue 13 item 11)
    assert json.loads(res.stdout)["exit_code"] == 3


def test_missing_channel_and_geometry_errors(tmp_path):
    p = tmp_path / "partial.csv"
    p.write_text("t,normal_load,sinkage,wheel_omega\n0,10,0.01,1\n0.1,10,0.01,1\n")
    res = invoke("fit", p, "--model", "soil", "--wheel-radius", 0.1, "--wheel-width", 0.1)
    assert res.exit_code == 4
    res = invoke("fit", p, "--model", "soil")
    assert res.exit_code == 4           # missing channels are named before geometry is asked for
    full = tmp_path / "full.csv"
    full.write_text("t,normal_load,sinkage,wheel_omega,carriage_speed,wheel_torque\n"
                    "0,10,0.01,1,0.08,0.5\n0.1,10,0.01,1,0.08,0.5\n")
    res = invoke("fit", full, "--model", "soil")
    assert res.exit_code == 2 and "wheel geometry" in res.stderr   # no geometry anywhere
    res = invoke("simulate", "testbed", "--rate", 100, "-o", tmp_path / "x.csv")
    assert res.exit_code == 2
