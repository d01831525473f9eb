"""Field-path parser and evaluation (Foxglove style), with hypothesis properties."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.errors import ProfileError
from terrainctl.io.fieldpath import (FieldMissing, Filter, Index, extract, normalize_type,
                                     parse_field_path, resolve, split_source)


def test_examples():
    fp = parse_field_path("angular_velocity.z")
    assert [s.name for s in fp.steps] == ["angular_velocity", "z"]
    assert parse_field_path("effort[name=left_wheel]").steps[0].selectors == (Filter("name", "left_wheel"),)
    assert parse_field_path('effort[name=="left wheel"]').steps[0].selectors == (Filter("name", "left wheel"),)
    assert parse_field_path("data[2]").steps[0].selectors == (Index(2),)
    assert parse_field_path("data[-1]").steps[0].selectors == (Index(-1),)
    assert split_source("/odom.twist.twist.angular.z") == ("/odom", "twist.twist.angular.z")
    assert split_source("/imu/data.angular_velocity.z") == ("/imu/data", "angular_velocity.z")


@pytest.mark.parametrize("bad", ["", ".", "a.", "a..b", "a[", "a[]", "a[x]", "a[name=]", "1abc",
                                 "a[name='x]", "a b", "a[0]x"])
def test_bad_paths_raise_profile_error(bad):
    with pytest.raises(ProfileError):
        parse_field_path(bad)


@pytest.mark.parametrize("bad", ["imu.x", "/imu", "/.x", "/a[0].b"])
def test_bad_sources(bad):
    with pytest.raises(ProfileError):
        split_source(bad)


def test_evaluation_on_dicts_and_sibling_name_filter():
    msg = {"name": ["arm", "left_wheel", "right_wheel"], "effort": [9.0, 1.5, -2.5],
           "markers": [{"id": 3, "pose": {"x": 7.0}}, {"id": 4, "pose": {"x": 8.0}}]}
    assert extract(msg, parse_field_path("effort[name=left_wheel]")) == 1.5
    assert extract(msg, parse_field_path("effort[-1]")) == -2.5
    assert extract(msg, parse_field_path("markers[id==4].pose.x")) == 8.0
    assert resolve(msg, parse_field_path("effort[name=right_wheel]"))[1] == ("effort", 2)
    for missing in ("effort[name=nope]", "effort[3]", "nothing", "markers[id=5].pose.x"):
        with pytest.raises(FieldMissing):
            extract(msg, parse_field_path(missing))


def test_type_names_ros1_and_ros2_compare_equal():
    assert normalize_type("sensor_msgs/msg/Imu") == normalize_type("sensor_msgs/Imu") == "sensor_msgs/Imu"


names = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,8}", fullmatch=True)
values = st.text(alphabet=st.characters(blacklist_characters="\"'\n\r", blacklist_categories=("Cs",)),
                 min_size=1, max_size=10).filter(lambda v: v.strip() == v and "]" not in v)
selectors = st.one_of(st.integers(-50, 50).map(Index), st.builds(Filter, names, values))
steps = st.tuples(names, st.lists(selectors, max_size=2))


@settings(max_examples=300, deadline=None)
@given(st.lists(steps, min_size=1, max_size=5))
def test_format_then_parse_is_identity(parts):
    text = ".".join(n + "".join(str(s) for s in sels) for n, sels in parts)
    fp = parse_field_path(text)
    assert [(s.name, list(s.selectors)) for s in fp.steps] == [(n, sels) for n, sels in parts]
    assert parse_field_path(str(fp)) == fp


@settings(max_examples=500, deadline=None)
@given(st.text(max_size=40))
def test_arbitrary_text_parses_or_raises_profile_error(text):
    try:
        fp = parse_field_path(text)
    except ProfileError:
        return
    assert parse_field_path(str(fp)) == fp
