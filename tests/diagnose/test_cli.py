"""CLI: `terrainctl diagnose` JSON contract, human verdict line, errors; `terrainctl effects`."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.io import write_log
from terrainctl.simulate.testbed import simulate_testbed

runner = CliRunner()


@pytest.fixture(scope="module")
def bulldozing_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("diag")
    log, truth = simulate_testbed(seed=21, effects=[("bulldozing", {})], duration=12.0,
                                  loads=(20, 40, 60, 80, 100, 120))
    path = d / "bd.csv"
    write_log(log, path, "csv", truth=truth)
    return path


def test_diagnose_json_contract(bulldozing_csv, tmp_path):
    r = runner.invoke(app, ["diagnose", str(bulldozing_csv), "--model", "soil", "--json",
                            "--max-steps", "1", "--plot", str(tmp_path / "fig")])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert set(d) >= {"model", "verdict", "effect", "candidates", "baseline", "with", "after",
                      "residual_structure"}
    assert d["model"] == "soil" and d["verdict"] == "missing-effect" and d["effect"] == "bulldozing"
    assert d["with"] == [] and d["after"] is None
    for c in d["candidates"]:
        assert set(c) >= {"name", "heldout_gain", "p_adj", "delta_bic", "folds_improved",
                          "accepted", "params"}
    assert set(d["baseline"]) >= {"fit_percent", "heldout_rmse", "params"}
    assert set(d["residual_structure"]) >= {"r2_cv", "variables"}
    pngs = list((tmp_path / "fig").glob("*.png"))
    assert pngs and all(p.stat().st_size < 150_000 for p in pngs)
    assert "Traceback" not in r.stderr


def test_diagnose_human_with(bulldozing_csv):
    r = runner.invoke(app, ["diagnose", str(bulldozing_csv), "--model", "soil",
                            "--with", "bulldozing", "--max-steps", "1"])
    assert r.exit_code == 0, r.output
    assert "with bulldozing: held-out DP RMSE" in r.stdout
    assert "parameter shifts" in r.stdout


def test_diagnose_errors(bulldozing_csv, tmp_path):
    r = runner.invoke(app, ["diagnose", str(bulldozing_csv), "--model", "nope"])
    assert r.exit_code == 2
    r = runner.invoke(app, ["diagnose", str(bulldozing_csv), "--with", "no-such-effect"])
    assert r.exit_code == 2 and "no effect" in r.stderr
    r = runner.invoke(app, ["diagnose", str(tmp_path / "missing.csv")])
    assert r.exit_code == 3
    bad = tmp_path / "bad.py"
    bad.write_text("EFFECTS = [1]\n")
    r = runner.invoke(app, ["effects", "--effects-file", str(bad)])
    assert r.exit_code == 3
    assert "Traceback" not in r.stderr


def test_effects_listing():
    r = runner.invoke(app, ["effects", "--model", "soil"])
    assert r.exit_code == 0
    for name in ("bulldozing", "slip-sinkage", "grouser", "temperature-torque", "rate-shear",
                 "dynamics"):
        assert name in r.stdout
    r = runner.invoke(app, ["effects", "--json"])
    d = json.loads(r.stdout)
    names = {(m, e["name"]) for e in d["effects"] for m in e["model"]}
    assert {("mcr", "speed-dependence"), ("mcr", "viscous"), ("mcr", "temperature-torque"),
            ("drawbar", "bulldozing")} <= names
