"""Small CSV logs written by the tests themselves (a rotating robot with two motor currents)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from terrainctl.io import write_log
from terrainctl.log import Log


def write_small_log(path: Path, seed: int = 0, duration_s: float = 4.0,
                    parts: tuple[str, ...] = ("imu", "pro")) -> Path:
    """``parts`` picks the IMU (gyro) and/or proprioceptive (current) columns, so a test can
    write a run split over two files with complementary columns, as BorealTC's are."""
    rng = np.random.default_rng(seed)
    log = Log(channels={}, format="csv", paths=[])
    t = np.arange(int(duration_s * 100)) / 100.0
    gyro = 0.5 * np.sin(t) + 0.01 * rng.standard_normal(t.size)
    if "imu" in parts:
        log.add("gyro_z", t, gyro)
    tc = t[::10]
    if "pro" in parts:
        log.add("motor_current_l", tc,
                2.0 + np.abs(np.sin(tc)) + 0.05 * rng.standard_normal(tc.size))
        log.add("motor_current_r", tc,
                2.0 + np.abs(np.sin(tc)) + 0.05 * rng.standard_normal(tc.size))
    write_log(log, path, "csv")
    return path


@pytest.fixture
def small_logs(tmp_path: Path) -> list[Path]:
    d = tmp_path / "logs"
    d.mkdir()
    return [write_small_log(d / f"log{i:02d}.csv", seed=i) for i in range(4)]


@pytest.fixture
def make_log():
    return write_small_log
