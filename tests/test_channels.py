"""The canonical channel table and unit conversion."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, strategies as st

from terrainctl.channels import CHANNELS, conversion, to_canonical
from terrainctl.errors import ProfileError

SI = {"m/s", "rad/s", "m/s^2", "A", "V", "N", "N*m", "m", "degC", ""}


def test_every_channel_is_si():
    for spec in CHANNELS.values():
        assert spec.unit in SI, spec


@pytest.mark.parametrize("unit,target,value,expected", [
    ("deg/s", "rad/s", 180.0, math.pi),
    ("mA", "A", 1500.0, 1.5),
    ("mm", "m", 25.0, 0.025),
    ("K", "degC", 273.15, 0.0),
    ("degF", "degC", 212.0, 100.0),
    ("g", "m/s^2", 1.0, 9.80665),
    ("rpm", "rad/s", 60.0, 2 * math.pi),
])
def test_conversions(unit, target, value, expected):
    f, o = conversion(unit, target)
    assert value * f + o == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_incompatible_units_rejected():
    with pytest.raises(ProfileError):
        to_canonical("gyro_z", "m/s")


@given(st.floats(-1e6, 1e6, allow_nan=False), st.sampled_from(["K", "degF", "degC"]))
def test_temperature_round_trip(v, unit):
    f, o = conversion(unit, "degC")
    g, p = conversion("degC", unit)
    assert (v * f + o) * g + p == pytest.approx(v, rel=1e-9, abs=1e-9)


def test_docs_channel_table_is_complete():
    from pathlib import Path
    doc = (Path(__file__).resolve().parents[1] / "docs" / "channels.md").read_text()
    for name, spec in CHANNELS.items():
        assert f"| `{name}` | {spec.unit or '-'} |" in doc, f"docs/channels.md lacks {name}"
