"""Profile parser: built-ins load, bad profiles raise ProfileError (exit 3), property tests."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.channels import CHANNELS
from terrainctl.errors import ProfileError
from terrainctl.io import load_log
from terrainctl.io.fieldpath import validate_mappings
from terrainctl.io.profiles import (builtin_profile_names, load_profile, parse_profile,
                                    profile_from_dict)


def test_builtins_parse_and_their_field_paths_are_valid():
    names = builtin_profile_names()
    assert {"generic-ros", "canonical-csv", "borealtc-husky"} <= set(names)
    for n in names:
        p = load_profile(n)
        validate_mappings(p.maps)
        for m in p.maps:
            assert m.channel in CHANNELS or m.channel in p.extra_channels


def test_generic_ros_reads_back_every_canonical_channel():
    p = load_profile("generic-ros")
    assert {m.channel for m in p.maps} == set(CHANNELS)


@pytest.mark.parametrize("text,needle", [
    ("name = ", "TOML"),
    ("description = 'x'", "name"),
    ('name = "x"\n[[map]]\nsource = "a"\n', "channel"),
    ('name = "x"\n[[map]]\nsource = "a"\nchannel = "warp_speed"\n', "unknown channel"),
    ('name = "x"\n[[map]]\nchannel = "gyro_z"\n', "source"),
    ('name = "x"\n[[map]]\nsource = "a"\nchannel = "gyro_z"\nunit = "furlong"\n', "unknown unit"),
    ('name = "x"\n[[map]]\nsource = "a"\nchannel = "gyro_z"\nunit = "m/s"\n', "cannot convert"),
    ('name = "x"\n[[map]]\nsource = "a"\nchannel = "gyro_z"\nscale = "big"\n', "numbers"),
    ('name = "x"\nkind = "bag"\n', "kind"),
    ('name = "x"\n[geometry]\nwheel_radius = "r"\n', "geometry"),
])
def test_bad_profiles(text, needle):
    with pytest.raises(ProfileError, match=needle):
        parse_profile(text, origin="p.toml")


def test_unit_conversion_and_scale(tmp_path):
    csv = tmp_path / "u.csv"
    csv.write_text("time,rate,cur\n0,90,1500\n0.1,-45,250\n")
    prof = tmp_path / "u.toml"
    prof.write_text('name = "u"\nkind = "csv"\n[[map]]\nsource = "rate"\nchannel = "gyro_z"\n'
                    'unit = "deg/s"\nscale = -1\n[[map]]\nsource = "cur"\nchannel = "motor_current_l"\n'
                    'unit = "mA"\n')
    log = load_log([csv], profile=str(prof))
    np.testing.assert_allclose(log["gyro_z"].v, [-math.pi / 2, math.pi / 4])
    np.testing.assert_allclose(log["motor_current_l"].v, [1.5, 0.25])


scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False),
                    st.text(max_size=12), st.sampled_from(["gyro_z", "deg/s", "/imu.angular_velocity.z",
                                                           "mA", "ros", "csv"]))
tables = st.dictionaries(st.sampled_from(["name", "kind", "description", "map", "channel",
                                          "geometry", "sensors", "other"]),
                         st.one_of(scalars,
                                   st.lists(st.dictionaries(st.sampled_from(
                                       ["source", "channel", "unit", "scale", "offset", "type",
                                        "field", "name"]), scalars, max_size=6), max_size=3),
                                   st.dictionaries(st.text(max_size=5), scalars, max_size=3)),
                         max_size=6)


@settings(max_examples=400, deadline=None)
@given(tables)
def test_profile_from_arbitrary_tables_is_a_profile_or_profile_error(data):
    try:
        p = profile_from_dict(data, "h.toml")
    except ProfileError as exc:
        assert "\n" not in str(exc)
        return
    assert p.name == data["name"]
    for m in p.maps:
        assert m.channel in CHANNELS or m.channel in p.extra_channels
        try:
            validate_mappings([m])
        except ProfileError:
            pass


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=120))
def test_profile_text_never_crashes(text):
    try:
        parse_profile(text)
    except ProfileError:
        pass


def _pairing_log(tmp_path, sensors_toml: str, meta: dict | None = None):
    import json
    csv = tmp_path / "p.csv"
    csv.write_text("time,rate,cur\n0,0.1,1.5\n0.1,0.2,2.5\n")
    prof = tmp_path / "p.toml"
    prof.write_text('name = "p"\nkind = "csv"\n' + sensors_toml + '[[map]]\nsource = "rate"\n'
                    'channel = "gyro_z"\n[[map]]\nsource = "cur"\nchannel = "motor_current_l"\n')
    if meta is not None:
        (tmp_path / "p.csv.meta.json").write_text(json.dumps(meta))
    return load_log([csv], profile=str(prof))


def test_sensors_table_sets_the_current_pairing(tmp_path):
    from terrainctl.log import Pairing
    from terrainctl.mcr.samples import pairing_of
    log = _pairing_log(tmp_path, '[sensors]\ncurrent_window = 0.05\ncurrent_delay = 0.02\n')
    assert pairing_of(log) == Pairing(0.05, 0.02)
    # without it: the period mean, no delay
    assert pairing_of(_pairing_log(tmp_path, "")) == Pairing("period", 0.0)
    # the metadata file knows this log's sensors: its keys win, the profile's others stay; a
    # free-form placement key there is kept, not refused
    log = _pairing_log(tmp_path, '[sensors]\ncurrent_window = 0.05\ncurrent_delay = 0.02\n',
                       {"sensors": {"current_window": "instant", "imu": "base_link"}})
    assert pairing_of(log) == Pairing("instant", 0.02)
    assert log.meta["metadata"]["sensors"]["imu"] == "base_link"


@pytest.mark.parametrize("sensors, needle", [
    ('current_window = "centre"', "current_window"), ("current_window = -0.1", "current_window"),
    ("current_window = true", "current_window"), ('current_delay = "late"', "current_delay"),
    ("current_delay = 30.0", "current_delay"), ("current_lag = 0.1", "unknown .sensors. key")])
def test_bad_sensors_tables(sensors, needle):
    with pytest.raises(ProfileError, match=needle):
        parse_profile(f'name = "x"\n[sensors]\n{sensors}\n')


def test_bad_pairing_in_a_metadata_file_is_an_input_error(tmp_path):
    from terrainctl.errors import InputError
    with pytest.raises(InputError, match="current_window"):
        _pairing_log(tmp_path, "", {"sensors": {"current_window": "sometimes"}})


def test_noise_sd_declared_in_a_profile_and_a_metadata_file(tmp_path):
    prof = parse_profile('name = "x"\n[sensors]\nnoise_sd = { drawbar_pull = 0.3, '
                         'wheel_torque = "20 mN*m", sinkage = "0.1 mm", normal_load = 0.4 }\n')
    assert prof.sensors["noise_sd"] == pytest.approx(
        {"drawbar_pull": 0.3, "wheel_torque": 0.02, "sinkage": 1e-4, "normal_load": 0.4})
    log = _pairing_log(tmp_path, "", {"sensors": {"noise_sd": {"sinkage": "0.2 mm"}}})
    assert log.meta["metadata"]["sensors"]["noise_sd"] == pytest.approx({"sinkage": 2e-4})


@pytest.mark.parametrize("value, needle", [
    ("0.3", "table"), ("{ gyro_z = 0.1 }", "only drawbar_pull"), ("{ sinkage = -1e-4 }", ">= 0"),
    ('{ sinkage = "0.1 N" }', "VALUE UNIT"), ('{ sinkage = "lots" }', "VALUE UNIT"),
    ("{ sinkage = nan }", "finite"), ("{ sinkage = true }", "finite")])
def test_bad_noise_sd(value, needle):
    with pytest.raises(ProfileError, match=needle) as exc:
        parse_profile(f'name = "x"\n[sensors]\nnoise_sd = {value}\n')
    assert "\n" not in str(exc.value)


def test_bad_noise_sd_in_a_metadata_file_is_an_input_error(tmp_path):
    from terrainctl.errors import InputError
    with pytest.raises(InputError, match="noise_sd"):
        _pairing_log(tmp_path, "", {"sensors": {"noise_sd": {"wheel_torque": "-3 N*m"}}})
