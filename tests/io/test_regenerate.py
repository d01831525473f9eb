"""sample_logs/regenerate.sh writes the shipped sample logs byte for byte, on any install.

Binary writers store float64 values exactly; a simulated value that differs in its last bits
between two installs (another numpy, libm or BLAS) used to change the bytes of the sqlite bag.
`simulate` rounds every numeric value to 10 significant digits (what the CSV writer prints)
before writing, which absorbs such noise.
"""

from __future__ import annotations

import filecmp
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.io.ros_write import rounded_log, ten_digits, write_ros
from terrainctl.log import Channel, Log

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"


_MAGNITUDE = st.floats(min_value=1e-12, max_value=1e30)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(_MAGNITUDE, _MAGNITUDE.map(lambda x: -x), st.just(0.0)),
                min_size=1, max_size=50))
def test_ten_digits_equals_printf(values):
    v = np.array(values, dtype=np.float64)
    got = ten_digits(v)
    want = np.array([float(f"{x:.10g}") for x in v])
    assert np.array_equal(got, want), (v[got != want], got[got != want], want[got != want])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=50))
def test_ten_digits_is_close_everywhere(values):
    v = np.array(values, dtype=np.float64)
    got = ten_digits(v)
    assert np.array_equal(np.isnan(got), np.isnan(v))
    fin = np.isfinite(v)
    assert np.all(np.abs(got[fin] - v[fin]) <= 5e-10 * np.abs(v[fin]) + 1e-300)


def _log(v: np.ndarray) -> Log:
    t = np.arange(v.size) * 0.01
    return Log(channels={"motor_current_l": Channel("motor_current_l", "A", t, v),
                         "wheel_omega_l": Channel("wheel_omega_l", "rad/s", t, v * 2.0),
                         "slip": Channel("slip", "", t, v / 10.0)},
               format="csv", paths=["ulp-test"])


@pytest.mark.parametrize("fmt", ["ros2", "mcap", "bag"])
def test_last_bit_noise_writes_the_same_bytes(tmp_path, fmt):
    rng = np.random.default_rng(0)
    v = rng.normal(3.0, 1.0, 400)
    noisy = np.nextafter(v, np.where(rng.random(v.size) < 0.5, np.inf, -np.inf))
    assert np.any(noisy != v)
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    name = "x" if fmt == "ros2" else "x." + {"mcap": "mcap", "bag": "bag"}[fmt]
    write_ros(rounded_log(_log(v)), a / name, fmt)
    write_ros(rounded_log(_log(noisy)), b / name, fmt)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


@pytest.mark.slow
def test_regenerate_script_reproduces_every_sample_log(tmp_path):
    work = tmp_path / "sample_logs"
    work.mkdir()
    shutil.copy(SAMPLES / "regenerate.sh", work / "regenerate.sh")
    exe = shutil.which("terrainctl", path=str(Path(sys.executable).parent)) or "terrainctl"
    env = dict(os.environ, TERRAINCTL=exe, PYTHONPATH=str(ROOT))
    subprocess.run(["bash", str(work / "regenerate.sh")], check=True, env=env,
                   capture_output=True, timeout=600)
    shipped = sorted(p.relative_to(SAMPLES) for p in SAMPLES.rglob("*")
                     if p.is_file() and p.name not in ("regenerate.sh", "README.md"))
    made = sorted(p.relative_to(work) for p in work.rglob("*")
                  if p.is_file() and p.name != "regenerate.sh")
    assert made == shipped
    differ = [str(f) for f in shipped if not filecmp.cmp(SAMPLES / f, work / f, shallow=False)]
    assert not differ, f"regenerate.sh output differs from the shipped files: {differ}"
