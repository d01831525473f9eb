"""CSV ingestion: multi-file runs, time-column conventions, bad input, property tests."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from terrainctl.errors import InputError, TerrainctlError
from terrainctl.io import group_runs, load_log, load_runs, write_log

from io_helpers import assert_same_channels, full_log


def _imu_pro(folder, run="03", n_imu=500, n_pro=33):
    t = np.arange(n_imu) / 100.0
    pd.DataFrame({"time": t, "wx": 0.01, "wy": -0.02, "wz": np.sin(t), "ax": 0.1, "ay": 0.0,
                  "az": 9.81}).to_csv(folder / f"imu_{run}.csv", index=False)
    tp = np.arange(n_pro) / 6.5
    pd.DataFrame({"time": tp, "curL": 2.0 + tp, "curR": 3.0, "velL": 0.5, "velR": 0.6}).to_csv(
        folder / f"pro_{run}.csv", index=False)
    return folder / f"imu_{run}.csv", folder / f"pro_{run}.csv"


def test_two_files_at_different_rates_are_one_run(tmp_path):
    imu, pro = _imu_pro(tmp_path)
    log = load_log([imu, pro])
    assert log.meta["profile"] == "borealtc-husky"   # chosen from the column names
    assert log["gyro_z"].n == 500 and log["motor_current_l"].n == 33
    assert log["gyro_z"].rate_hz == pytest.approx(100.0)
    assert log["motor_current_l"].rate_hz == pytest.approx(6.5)
    np.testing.assert_allclose(log["motor_current_l"].v, 2.0 + np.arange(33) / 6.5)
    assert group_runs([imu, pro, tmp_path / "x.bag"])[0] == [imu, pro]
    runs = load_runs([imu, pro])
    assert len(runs) == 1 and runs[0].has("gyro_z", "wheel_speed_r")


@pytest.mark.parametrize("col,scale", [("t", 1.0), ("time", 1.0), ("__time", 1.0), ("%time", 1e9)])
def test_time_column_conventions(tmp_path, col, scale):
    t = 1.5e9 + np.arange(10) * 0.01
    p = tmp_path / "c.csv"
    # %time (rostopic echo -p) is integer nanoseconds
    tv = (np.round(t * 1e9).astype(np.int64) if scale != 1.0 else t)
    pd.DataFrame({col: tv, "gyro_z": np.arange(10.0)}).to_csv(p, index=False, float_format="%.9f")
    log = load_log([p])
    np.testing.assert_allclose(log["gyro_z"].t, t, rtol=0, atol=1e-6)


def test_canonical_csv_roundtrip_via_cli(tmp_path):
    log = full_log(n=100)
    p = tmp_path / "log.csv"
    write_log(log, p, "csv")
    back = load_log([p])
    assert_same_channels(log, back, rtol=1e-9, atol_t=1e-9)
    r = CliRunner().invoke(__import__("terrainctl.cli.main", fromlist=["app"]).app,
                           ["info", str(p), "--json"])
    assert r.exit_code == 0
    s = json.loads(r.stdout)
    assert s["format"] == "csv" and s["channels"]["accel_z"]["n"] == 100
    assert s["warnings"] == []


def _run(args):
    from terrainctl.cli.main import app
    return CliRunner().invoke(app, args)


BAD = {
    "empty.csv": "",
    "header_only.csv": "t,gyro_z\n",
    "no_time.csv": "a,gyro_z\n1,2\n",
    "non_numeric.csv": "t,gyro_z\n0,1\n0.1,abc\n",
    "non_numeric_time.csv": "t,gyro_z\n0,1\nnoon,2\n",
    "backwards.csv": "t,gyro_z\n0,1\n0.2,2\n0.1,3\n",
    "duplicate.csv": "t,gyro_z\n0,1\n0.1,2\n0.1,3\n",
    "nan_time.csv": "t,gyro_z\n0,1\nnan,2\n0.2,3\n",
    "dup_columns.csv": "t,gyro_z,gyro_z\n0,1,1\n",
    "binary.csv": "\x00\x01\x02",
    "ragged.csv": "t,gyro_z\n0,1,5,6\n",
}


@pytest.mark.parametrize("name", sorted(BAD) + ["missing.csv", "folder"])
@pytest.mark.parametrize("cmd", ["info", "export"])
def test_bad_input_exit_3_one_line_no_output(tmp_path, name, cmd):
    p = tmp_path / name
    if name in BAD:
        p.write_text(BAD[name], encoding="latin-1")
    elif name == "folder":
        p.mkdir()
    out = tmp_path / "out.csv"
    args = ["info", str(p), "--json"] if cmd == "info" else ["export", str(p), "-o", str(out)]
    r = _run(args)
    assert r.exit_code == 3, (name, r.exit_code, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0], lines
    if cmd == "info":   # --json: the error as a JSON object on stdout too (issue 13 item 11)
        doc = json.loads(r.stdout)
        assert doc["exit_code"] == 3 and doc["kind"] == "input" and name in doc["error"]
    else:
        assert r.stdout == ""
    assert not out.exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == ([name] if name != "missing.csv" else [])


def test_nan_values_are_dropped_with_a_warning(tmp_path):
    p = tmp_path / "n.csv"
    p.write_text("time,gyro_z,accel_x\n0,1,1\n0.1,nan,2\n0.2,3,\n0.3,4,4\n")
    log = load_log([p])
    np.testing.assert_allclose(log["gyro_z"].v, [1, 3, 4])
    np.testing.assert_allclose(log["accel_x"].t, [0, 0.1, 0.3])
    assert any("gyro_z" in w and "dropped" in w for w in log.warnings)


def test_missing_channel_is_exit_4(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("t,gyro_z\n0,1\n0.1,2\n")
    r = _run(["export", str(p), "-c", "gyro_z,odom_speed", "-o", str(tmp_path / "o.parquet")])
    assert r.exit_code == 4 and "odom_speed" in r.stderr
    assert not (tmp_path / "o.parquet").exists()


def test_gyro_in_degrees_warning(tmp_path):
    t = np.arange(200) / 100.0
    p = tmp_path / "deg.csv"
    pd.DataFrame({"t": t, "gyro_z": 90.0 * np.sin(t * 3)}).to_csv(p, index=False)
    r = _run(["info", str(p), "--json"])
    assert r.exit_code == 0
    assert any("deg/s" in w for w in json.loads(r.stdout)["warnings"])
    prof = tmp_path / "deg.toml"
    prof.write_text('name = "deg"\nkind = "csv"\n[[map]]\nsource = "gyro_z"\nchannel = "gyro_z"\nunit = "deg/s"\n')
    r = _run(["info", str(p), "--profile", str(prof), "--json"])
    s = json.loads(r.stdout)
    assert not any("deg/s" in w for w in s["warnings"])
    assert s["channels"]["gyro_z"]["n"] == 200


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(1e-3, 10.0), min_size=1, max_size=30), st.data())
def test_csv_property_roundtrip(tmp_path, dts, data):
    t = np.cumsum(dts)
    vals = {c: np.array(data.draw(st.lists(finite, min_size=t.size, max_size=t.size)))
            for c in ("gyro_z", "motor_current_l")}
    p = tmp_path / "h.csv"
    with p.open("w") as f:
        f.write("t,gyro_z,motor_current_l\n")
        for i in range(t.size):
            f.write(f"{float(t[i])!r},{float(vals['gyro_z'][i])!r},{float(vals['motor_current_l'][i])!r}\n")
    if np.any(np.diff(t) <= 0):
        with pytest.raises(InputError):
            load_log([p])
        return
    log = load_log([p])
    for c, v in vals.items():
        np.testing.assert_array_equal(log[c].v, v)
        np.testing.assert_array_equal(log[c].t, t)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(alphabet=st.sampled_from(list("t,;\tgyro_z0123456789.-e\nnaNx \"")), max_size=80))
def test_csv_arbitrary_text_reads_or_raises_input_error(tmp_path, text):
    p = tmp_path / "r.csv"
    p.write_text(text)
    try:
        log = load_log([p])
    except TerrainctlError as exc:
        assert exc.exit_code in (3, 4, 5)
        assert "\n" not in str(exc)
        return
    for c in log.channels.values():
        assert np.all(np.diff(c.t) > 0)
