"""Grouping of input paths into runs."""

from __future__ import annotations

from terrainctl.io import group_runs, load_runs


def _write(path, header, rows):
    path.write_text(header + "\n" + "\n".join(rows) + "\n")


def test_complementary_files_with_one_run_number_are_one_run(tmp_path):
    _write(tmp_path / "imu_03.csv", "time,wx,wy,wz,ax,ay,az",
           [f"{i * 0.01},0,0,0.1,0,0,9.8" for i in range(50)])
    _write(tmp_path / "pro_03.csv", "time,curL,curR,velL,velR",
           [f"{i * 0.15},1,1,0.2,0.2" for i in range(4)])
    _write(tmp_path / "imu_04.csv", "time,wx,wy,wz,ax,ay,az",
           [f"{i * 0.01},0,0,0.1,0,0,9.8" for i in range(50)])
    groups = group_runs(sorted(tmp_path.glob("*.csv")))
    assert [[p.name for p in g] for g in groups] == [["imu_03.csv", "pro_03.csv"], ["imu_04.csv"]]
    runs = load_runs(sorted(tmp_path.glob("*.csv")))
    assert len(runs) == 2
    assert runs[0].has("gyro_z", "motor_current_l") and not runs[1].has("motor_current_l")
    assert runs[0]["gyro_z"].n == 50 and runs[0]["motor_current_l"].n == 4


def test_same_columns_same_number_are_separate_runs(tmp_path):
    for name in ("sand_1.csv", "gravel_1.csv"):
        _write(tmp_path / name, "t,accel_z", [f"{i * 0.01},9.8" for i in range(20)])
    groups = group_runs([tmp_path / "sand_1.csv", tmp_path / "gravel_1.csv"])
    assert [[p.name for p in g] for g in groups] == [["sand_1.csv"], ["gravel_1.csv"]]
