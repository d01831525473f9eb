"""Logs for report tests, written by the tests (robot with gyro + motor currents; testbed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from terrainctl.io import write_log
from terrainctl.log import Log


def robot_log(path: Path, seed: int = 0, duration_s: float = 6.0, gap: bool = False) -> Path:
    rng = np.random.default_rng(seed)
    log = Log(channels={}, format="csv", paths=[])
    t = np.arange(int(duration_s * 100)) / 100.0
    log.add("gyro_z", t, 0.5 * np.sin(2 * t) + 0.01 * rng.standard_normal(t.size))
    log.add("cmd_yaw_rate", t, 0.5 * np.sin(2 * t))
    tc = t[::10]
    if gap:
        tc = tc[(tc < 2.0) | (tc > 3.0)]
    for side in "lr":
        log.add(f"motor_current_{side}", tc,
                2.0 + np.abs(np.sin(2 * tc)) + 0.05 * rng.standard_normal(tc.size))
    write_log(log, path, "csv")
    return path


def plain_log(path: Path) -> Path:
    """Only an accelerometer: no analysis section applies."""
    log = Log(channels={}, format="csv", paths=[])
    t = np.arange(300) / 100.0
    log.add("accel_z", t, 9.81 + 0.1 * np.sin(30 * t))
    write_log(log, path, "csv")
    return path


@pytest.fixture
def robot_csv(tmp_path: Path) -> Path:
    return robot_log(tmp_path / "robot.csv", gap=True)


@pytest.fixture
def plain_csv(tmp_path: Path) -> Path:
    return plain_log(tmp_path / "plain.csv")


@pytest.fixture
def make_robot_log():
    return robot_log
