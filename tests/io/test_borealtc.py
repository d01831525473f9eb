"""The real BorealTC runs ingest as two-file runs with the built-in borealtc-husky profile."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.io import load_log, load_runs


def test_one_run_two_files(borealtc_dir):
    imu, pro = borealtc_dir / "ASPHALT" / "imu_02.csv", borealtc_dir / "ASPHALT" / "pro_02.csv"
    if not (imu.is_file() and pro.is_file()):
        pytest.skip("ASPHALT run 02 not present")
    log = load_log([imu, pro], profile="borealtc-husky")
    assert log.run == "ASPHALT/02"
    assert log["gyro_z"].rate_hz == pytest.approx(100.0, rel=0.05)
    assert 4.0 < log["motor_current_l"].rate_hz < 9.0
    assert 7.0 < float(np.median(log["accel_z"].v)) < 12.0     # gravity, m/s^2
    assert log.meta["geometry"]["track_width"] == pytest.approx(1.1)
    r = CliRunner().invoke(app, ["info", str(imu), str(pro), "--profile", "borealtc-husky", "--json"])
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["channels"]["wheel_speed_r"]["unit"] == "m/s"
    assert not any("deg/s" in w for w in s["warnings"])


@pytest.mark.slow
def test_every_run_ingests(borealtc_dir):
    paths = sorted(borealtc_dir.glob("*/*.csv"))
    runs = load_runs(paths, profile="borealtc-husky")
    assert len(runs) >= 30
    two_file = [r for r in runs if len(r.paths) == 2]
    assert len(two_file) >= 30
    for r in two_file:
        assert r.has("gyro_z", "accel_z", "motor_current_l", "motor_current_r",
                     "wheel_speed_l", "wheel_speed_r"), r.label
