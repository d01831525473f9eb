"""Messages are sentences: no Python reprs (None, np.float64(...), dict literals) reach the user."""

from __future__ import annotations

import json

import numpy as np
import pytest

from terrainctl.errors import InputError, ModelFileError
from terrainctl.formatting import counts_text, interval, num, percent, plus_minus, value_text

PY_REPR = ("None", "np.float64", "np.int64", "{'", "array(")


def test_value_and_count_text():
    assert value_text(None) == "none" and value_text(np.float64(16.5)) == "16.5"
    assert value_text("x") == "'x'" and value_text(np.int64(3)) == "3"
    assert counts_text({"not_finite": 0, "torque_not_positive": 3, "slip_out_of_range": 1}) == \
        "3 torque not positive, 1 slip out of range"
    assert counts_text({"a": 0}) == "none"


def test_number_formatters():
    assert num(np.float64(2.0921), ".3g") == "2.09" and num(None) == "-" and num(float("nan")) == "-"
    assert plus_minus(1.988, 0.0151) == "1.99 ± 0.0151" and plus_minus(1.988, None) == "1.99"
    assert interval([1.5893, 1.9988]) == "[1.59, 2]" and interval(None) == "-"
    assert percent(0.9534) == "95.3 %" and percent("x") == "-"


def test_duplicate_timestamp_error_names_the_number(tmp_path):
    from terrainctl.io import load_log
    p = tmp_path / "dup.csv"
    p.write_text("t,gyro_z\n16.0,0.1\n16.5,0.2\n16.5,0.3\n")
    with pytest.raises(InputError) as e:
        load_log([p])
    msg = str(e.value)
    assert "duplicate timestamp 16.5 in column 't' at line 4" in msg
    assert not any(r in msg for r in PY_REPR), msg


@pytest.mark.parametrize("doc, expect", [
    ({}, "schema none, expected 'terrainctl.classifier'"),
    ({"schema": "terrainctl.classifier"}, "unsupported model version none"),
])
def test_model_file_errors_say_none_in_words(tmp_path, doc, expect):
    from terrainctl.classify.modelfile import validate_doc
    with pytest.raises(ModelFileError) as e:
        validate_doc(doc, "m.json")
    assert expect in str(e.value)
    assert "None" not in str(e.value)


def test_selftest_text_names_no_effect_in_words():
    from terrainctl.diagnose.selftest import SelftestReport
    rep = SelftestReport("soil", 2, ["no-missing-effect"] * 2, {"dynamics": ["dynamics", None]}, 1.0, [])
    text = rep.text()
    assert "otherwise named no effect" in text and "None" not in text
    json.dumps(rep.to_dict())
