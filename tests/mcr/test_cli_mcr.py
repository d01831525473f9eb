"""`terrainctl fit --model mcr`: JSON contract, features, plots, exit codes; BorealTC regression."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.io import load_runs, write_log
from terrainctl.log import Log
from terrainctl.mcr import analyze_mcr
from terrainctl.simulate.robot import simulate_robot

FIT_KEYS = {"i_max", "k", "stderr", "rmse", "fit_percent"}


@pytest.fixture(scope="module")
def sim_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("mcr")
    out = {}
    for terrain, speeds in (("sand", [0.1]), ("gravel", [0.1, 0.3])):
        log, truth = simulate_robot("vfr", terrain=terrain, speed=speeds, seed=21)
        p = d / f"{terrain}.csv"
        write_log(log, p, "csv", truth=truth)
        out[terrain] = (p, truth)
    return out


def _check_group(g):
    assert FIT_KEYS <= set(g["fits"]["exponential"])
    assert len(g["fits"]["cubic"]["coef"]) == 4 and "rmse" in g["fits"]["cubic"]
    assert isinstance(g["noise_std"], float)
    for p in g["slip"]:
        assert set(p) >= {"frequency_hz", "omega_diff", "direction"}


def test_json_contract(sim_logs, tmp_path):
    p, truth = sim_logs["gravel"]
    res = CliRunner().invoke(app, ["fit", str(p), "--model", "mcr", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["model"] == "mcr"
    assert isinstance(doc["segments"], int) and doc["segments"] >= 50
    _check_group(doc)
    assert doc["fits"]["exponential"]["stderr"]["i_max"] > 0
    assert len(doc["by_speed"]) == 2
    for g, t in zip(doc["by_speed"], truth["by_speed"]):
        _check_group(g)
        assert g["speed"] == pytest.approx(t["speed"])
        assert g["fits"]["exponential"]["i_max"] == pytest.approx(t["i_max"], rel=0.05)
    assert "Traceback" not in res.output


def test_features_and_plots(sim_logs, tmp_path):
    paths = [str(sim_logs[t][0]) for t in ("sand", "gravel")]
    feat = tmp_path / "f.parquet"
    res = CliRunner().invoke(app, ["fit", *paths, "--model", "mcr", "--features", str(feat),
                                   "--plot", str(tmp_path / "plots")])
    assert res.exit_code == 0, res.output
    seg = pd.read_parquet(feat)
    logs = pd.read_parquet(tmp_path / "f.logs.parquet")
    assert set(seg["terrain"]) == {"sand", "gravel"}
    assert {"start_s", "end_s", "frequency_hz", "peak_rate", "speed", "omega_diff",
            "mean_current", "direction"} <= set(seg.columns)
    assert len(logs) == 2 and {"i_max", "noise_std", "sand_signature"} <= set(logs.columns)
    assert logs.set_index("terrain").loc["sand", "sand_signature"] == 1.0
    pngs = sorted(x.name for x in (tmp_path / "plots").glob("*.png"))
    assert {"mcr_curves.png", "mcr_noise.png", "mcr_slip.png"} <= set(pngs)
    assert sum(n.startswith("mcr_segments_") for n in pngs) == 2
    csv = tmp_path / "f.csv"
    res = CliRunner().invoke(app, ["fit", paths[0], "--model", "mcr", "--features", str(csv), "--side", "l"])
    assert res.exit_code == 0, res.output
    assert len(pd.read_csv(csv)) >= 25


def test_not_enough_turning_exit_5(tmp_path):
    t = np.arange(0, 20, 0.01)
    lg = Log({}, "x", [])
    lg.add("gyro_z", t, np.zeros(t.size))
    lg.add("motor_current_l", t, np.ones(t.size))
    lg.add("motor_current_r", t, np.ones(t.size))
    p = tmp_path / "straight.csv"
    write_log(lg, p, "csv")
    res = CliRunner().invoke(app, ["fit", str(p), "--model", "mcr", "--json"])
    assert res.exit_code == 5
    assert "not enough turning" in res.stderr and "segment" in res.stderr
    assert "Traceback" not in res.output
    res = CliRunner().invoke(app, ["fit", str(p), "--model", "mcr", "--side", "x"])
    assert res.exit_code == 2


def test_borealtc_sandy_loam_curve(borealtc_dir):
    runs = load_runs(sorted((borealtc_dir / "SANDY_LOAM").glob("*_0[2468].csv")) +
                     sorted((borealtc_dir / "SANDY_LOAM").glob("*_10.csv")))
    r = analyze_mcr(runs)
    e = r.fits.exponential
    # turning in place on sandy loam draws ~10-12 A above a ~1-3 A straight-driving current,
    # saturating within a few deg/s (field-log regression values, +-30 %)
    assert 7.0 < e.i_max < 15.0
    assert 0.02 < e.k < 0.2
    assert e.stderr["i_max"] < 0.1 * e.i_max
    assert r.fits.n > 500
    assert r.noise_std > 0.5


@pytest.mark.slow
def test_borealtc_all_turning_terrains(borealtc_dir):
    for terrain in ("ICE", "SANDY_LOAM"):
        runs = load_runs(sorted((borealtc_dir / terrain).glob("*.csv")))
        r = analyze_mcr(runs)
        assert r.fits.exponential is not None and r.fits.n > 300
        assert any("fell back" in n for n in r.notes) or r.segments > 0


def test_fit_from_mcap_and_single_side(tmp_path):
    runner = CliRunner()
    out = tmp_path / "h.mcap"
    res = runner.invoke(app, ["simulate", "vfr", "--robot", "husky", "--terrain", "sand",
                              "--duration", "60", "--format", "mcap", "-o", str(out), "--seed", "4"])
    assert res.exit_code == 0, res.output
    truth = json.loads((tmp_path / "h.mcap.truth.json").read_text())
    res = runner.invoke(app, ["fit", str(out), "--model", "mcr", "--json", "--side", "r"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["side"] == "r"
    # one side: the outer/inner asymmetry (8 % on the Husky) does not cancel, so allow for it
    assert doc["fits"]["exponential"]["i_max"] == pytest.approx(truth["mcr"]["i_max"], rel=0.15)
    assert doc["slip_features"]["sand_signature"] == 1.0


def test_parse_speeds():
    from terrainctl.cli.simulate_robot import parse_speeds
    from terrainctl.errors import UsageError
    assert parse_speeds(["0.1,0.2", "0.4"]) == [0.1, 0.2, 0.4]
    assert parse_speeds(None) is None
    with pytest.raises(UsageError):
        parse_speeds(["fast"])
