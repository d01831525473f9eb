"""The term expression language: whitelist, error columns, evaluation, units (property tests)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from terrainctl.diagnose.expr import (ExprError, bind, evaluate, format_unit, parse_term,
                                      parse_unit)
from terrainctl.errors import ChannelMissingError, UsageError

COLS = ["t", "run", "W", "T", "DP", "z", "slip", "battery_voltage", "motor_temperature",
        "slip_velocity"]
UNITS = {"t": "s", "W": "N", "T": "N*m", "DP": "N", "z": "m", "slip": "-",
         "battery_voltage": "V", "motor_temperature": "degC", "slip_velocity": "m/s"}
OUTPUTS = ("W", "T", "DP")


def _bind(text: str, **kw):
    return bind(parse_term(text), COLS, OUTPUTS, "DP", UNITS, **kw)


class _ScalarEnv:
    def __init__(self, values):
        self.values = values

    def name(self, n):
        return self.values[n]


# A grammar that writes an expression and computes its value alongside (numpy semantics).
LEAF_NAMES = {"x": 1.7, "y": -0.4, "zed": 3.0}


def _leaf():
    num = st.floats(min_value=-50, max_value=50, allow_nan=False).map(
        lambda v: (repr(float(abs(v))), float(abs(v))))
    name = st.sampled_from(sorted(LEAF_NAMES)).map(lambda n: (n, LEAF_NAMES[n]))
    return st.one_of(num, name)


def _combine(children):
    def binop(pair, op):
        (ta, va), (tb, vb) = pair
        f = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[op]
        with np.errstate(all="ignore"):
            return f"({ta} {op} {tb})", float(f(va, vb))

    def func(child, fn):
        t, v = child
        f = {"exp": np.exp, "tanh": np.tanh, "abs": np.abs, "sqrt": np.sqrt, "log": np.log}[fn]
        with np.errstate(all="ignore"):
            return f"{fn}({t})", float(f(v))

    def minmax(pair, fn):
        (ta, va), (tb, vb) = pair
        return f"{fn}({ta}, {tb})", float(np.minimum(va, vb) if fn == "min" else np.maximum(va, vb))

    return st.one_of(
        st.builds(binop, st.tuples(children, children), st.sampled_from("+-*/")),
        st.builds(func, children, st.sampled_from(["exp", "tanh", "abs", "sqrt", "log"])),
        st.builds(minmax, st.tuples(children, children), st.sampled_from(["min", "max"])),
        children.map(lambda c: (f"(-{c[0]})", -c[1])),
        children.map(lambda c: (f"({c[0]})**2", _square(c[1]))),
    )


def _square(v: float) -> float:
    with np.errstate(all="ignore"):
        return float(np.float64(v) ** 2)


EXPRESSIONS = st.recursive(_leaf(), _combine, max_leaves=12)


@settings(max_examples=150, deadline=None)
@given(EXPRESSIONS)
def test_whitelisted_expressions_parse_and_evaluate_like_numpy(expr):
    text, want = expr
    spec = parse_term(f"DP += {text}")
    assert spec.output == "DP" and spec.op == "+="
    got = float(evaluate(spec.tree, _ScalarEnv(LEAF_NAMES)))
    if math.isnan(want):
        assert math.isnan(got)
    else:
        assert got == pytest.approx(want, rel=1e-12, abs=1e-300)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=60))
def test_any_text_is_accepted_or_refused_with_a_column(text):
    try:
        parse_term(text)
    except ExprError as exc:
        msg = str(exc)
        assert "\n" not in msg
        if "column" in msg:
            col = int(msg.split("column ")[1].split(" ")[0])
            assert 1 <= col <= len(text) + 1


FORBIDDEN = [
    ("__import__('os').system('true')", "__import__"),
    ("a.b", "a.b"),
    ("x[0]", "x[0]"),
    ("lambda q: q", "lambda"),
    ("'text'", "'text'"),
    ("a < b", "a < b"),
    ("a if b else c", "a if"),
    ("(a, b)", "(a, b)"),
    ("[a]", "[a]"),
    ("open(a)", "open"),
    ("a % b", "%"),
    ("a // b", "//"),
    ("True", "True"),
    ("1j", "1j"),
    ("a and b", "a and"),
    ("exp(x=1)", "exp"),
    ("exp(a, b)", "exp"),
    ("f'{a}'", "f'"),
]


@pytest.mark.parametrize("rhs,at", FORBIDDEN)
def test_forbidden_constructs_are_refused_pointing_at_them(rhs, at):
    text = f"DP -= {rhs}"
    with pytest.raises(ExprError) as exc:
        parse_term(text)
    msg = str(exc.value)
    col = int(msg.split("column ")[1].split(" ")[0])
    assert text[col - 1:].startswith(at), (msg, text[col - 1:])
    assert isinstance(exc.value, UsageError)   # exit 2


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 20), st.sampled_from(["a.b", "x[1]", "'s'", "a % 2", "foo(a)"]))
def test_error_column_moves_with_the_offending_text(pad, bad):
    text = "DP += a*W" + " " * pad + " + " + bad
    with pytest.raises(ExprError) as exc:
        parse_term(text)
    col = int(str(exc.value).split("column ")[1].split(" ")[0])
    assert col - 1 >= len("DP += a*W") + pad


def test_syntax_error_and_plain_assignment():
    with pytest.raises(ExprError, match="column 9 .*syntax error.*never closed"):
        parse_term("DP -= a*(W ")
    with pytest.raises(ExprError, match="column 11 .*syntax error"):
        parse_term("DP -= a*W W")
    with pytest.raises(ExprError, match="column 4.*use \\+=, -= or \\*="):
        parse_term("DP = a*W")
    with pytest.raises(ExprError, match="empty"):
        parse_term("   ")


def test_bind_names_channels_model_quantities_and_parameters():
    b = _bind("DP -= a*(battery_voltage - 24)*W + b2*DP_model")
    assert b.output == "DP" and b.params == ("a", "b2")
    assert b.channels == ("battery_voltage", "W") and b.models == ("DP_model",)
    assert format_unit(b.unit) == "?" or b.unit is None or b.unit == (("N", 1.0),)
    # the term's own measured output is refused
    with pytest.raises(ExprError, match="measured output"):
        _bind("DP += a*DP")
    # a misspelt channel is not silently a parameter
    with pytest.raises(ExprError, match="did you mean battery_voltage"):
        _bind("DP += a*batery_voltage")
    # a channel this log lacks: exit 4
    with pytest.raises(ChannelMissingError):
        _bind("DP += a*motor_current", known_channels=["motor_current"])
    with pytest.raises(ExprError, match="at least one free parameter"):
        _bind("DP += 0.1*W")
    with pytest.raises(ExprError, match="not an output"):
        _bind("current += a*W")


def test_units_are_checked_against_the_channel_table():
    _bind("DP -= a*(battery_voltage - 24)*W")                   # a absorbs 1/V
    with pytest.raises(ExprError, match="cannot combine V and N"):
        _bind("DP += a*(battery_voltage - W)")
    with pytest.raises(ExprError, match="term is in V but must be N"):
        _bind("DP += a*W + battery_voltage")
    with pytest.raises(ExprError, match="exp\\(\\) needs a dimensionless argument, got V"):
        _bind("DP += a*exp(battery_voltage)")
    _bind("DP += a*exp(b*motor_temperature)")                    # b absorbs 1/K
    with pytest.raises(ExprError, match="dimensionless factor"):
        _bind("DP *= 1 + a + slip_velocity")
    _bind("DP *= 1 + a*slip_velocity**2")
    assert parse_unit("rad/s^2") == (("s", -2.0),)
    assert format_unit(parse_unit("N*s^2/m^2")) == "N*s^2/m^2"
    assert parse_unit("degC") == (("K", 1.0),)


def test_bound_term_evaluates_on_a_table_with_smooth_and_rates():
    t = np.arange(40) * 0.1
    df = pd.DataFrame({"t": np.concatenate([t, t + 10]), "run": ["a"] * 40 + ["b"] * 40,
                       "W": 50.0, "T": 1.0, "DP": 0.0, "z": 0.01, "slip": 0.2,
                       "battery_voltage": np.concatenate([24 + t, 23 - t]),
                       "motor_temperature": 30.0, "slip_velocity": 0.1})
    b = _bind("DP -= a*(smooth(battery_voltage) - 24)*W + c*ddt(battery_voltage)")
    out = b({"a": 0.01, "c": 2.0}, df, {"DP": np.zeros(80)})["DP"]
    rate = np.concatenate([np.ones(40), -np.ones(40)])
    sm = df["battery_voltage"].to_numpy()
    # away from the run ends the running mean of a line is the line (to half a sample: a +-1 s
    # window on a 0.1 s grid holds 20 or 21 samples as t +- 1 rounds)
    inner = np.r_[15:25, 55:65]
    assert np.allclose(out[inner], -(0.01 * (sm[inner] - 24) * 50 + 2.0 * rate[inner]),
                       atol=0.5 * 0.01 * 0.1 * 50 + 1e-9)
