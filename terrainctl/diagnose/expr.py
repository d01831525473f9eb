"""A safe expression language for user terms: ``DP -= a*(battery_voltage - 24)*W``.

The text is parsed into a Python syntax tree (``ast.parse`` only builds the tree; nothing is
compiled or evaluated) and every node is checked against a whitelist: numbers, names, the
operators + - * / **, unary minus/plus, and calls of a few functions by name. Evaluation walks
the checked tree with numpy, so no user text ever runs as code. Errors are ``UsageError``
(exit 2) with the column of the offending character.

Names are bound against a model's sample table: a column is a channel, ``<output>_model`` is the
base model's prediction of an output, and any other name is a free parameter (fitted). Units are
inferred where the channel table knows them and checked against the output.
"""

from __future__ import annotations

import ast
import difflib
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import ChannelMissingError, UsageError

MAX_LENGTH = 400
MAX_NODES = 200
OPERATORS = {"+=": "add", "-=": "subtract", "*=": "multiply"}
# name -> number of arguments
FUNCTIONS = {"exp": 1, "log": 1, "sqrt": 1, "abs": 1, "tanh": 1, "min": 2, "max": 2,
             "smooth": 1, "ddt": 1}
DIMENSIONLESS_ARG = ("exp", "log", "tanh")
SMOOTH_HALF_WIDTH_S = 1.0   # smooth(x): centred running mean over +-1 s within each run
MODEL_SUFFIX = "_model"

_ASSIGN = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(\+=|-=|\*=|=)")


class ExprError(UsageError):
    """An expression that does not parse or bind; the message names the column."""


def _fail(text: str, col: int, why: str) -> ExprError:
    col = max(1, min(col, len(text) + 1))
    here = text[col - 1:col + 11]
    return ExprError(f"term {text!r}, column {col}" + (f" ({here!r})" if here else " (end)")
                     + f": {why}")


@dataclass(frozen=True)
class TermSpec:
    """A parsed term: ``output op rhs`` (output None means the model's primary output)."""

    text: str
    output: str | None
    op: str                 # "+=", "-=" or "*="
    tree: ast.expr
    offset: int             # 0-based column where the right-hand side starts in text

    @property
    def mode(self) -> str:
        return "multiply" if self.op == "*=" else "add"

    def names(self) -> list[str]:
        """Names used (not function names), in order of first appearance."""
        seen: list[str] = []
        for node in _walk_ordered(self.tree):
            if isinstance(node, ast.Name) and node.id not in seen:
                seen.append(node.id)
        return seen

    def smoothed_or_rates(self) -> list[tuple[str, str]]:
        return [(n.func.id, n.args[0].id) for n in _walk_ordered(self.tree)
                if isinstance(n, ast.Call) and n.func.id in ("smooth", "ddt")]


def _walk_ordered(node: ast.AST):
    """Pre-order walk; a call's function name is part of the call, not a name of the term."""
    yield node
    for child in ast.iter_child_nodes(node):
        if isinstance(node, ast.Call) and child is node.func:
            continue
        yield from _walk_ordered(child)


def parse_term(text: str) -> TermSpec:
    """Parse and whitelist-check a term; raise ExprError pointing at the bad character."""
    if not isinstance(text, str) or not text.strip():
        raise ExprError("empty term: write e.g. 'DP -= a*(battery_voltage - 24)*W'")
    if len(text) > MAX_LENGTH:
        raise _fail(text, MAX_LENGTH + 1, f"longer than {MAX_LENGTH} characters")
    if "\n" in text or "\r" in text:
        raise _fail(text, text.find("\n") + 1 if "\n" in text else text.find("\r") + 1,
                    "a term is one line")
    m = _ASSIGN.match(text)
    output, op, offset = None, "+=", 0
    if m:
        if m.group(2) == "=":
            raise _fail(text, m.start(2) + 1, "use +=, -= or *= (a term adds to or scales the "
                                              "model's output; it does not replace it)")
        output, op, offset = m.group(1), m.group(2), m.end()
    rhs = text[offset:]
    if not rhs.strip():
        raise _fail(text, len(text) + 1, "nothing after the operator")
    try:
        tree = ast.parse(rhs.strip(), mode="eval").body
    except SyntaxError as exc:
        lead = len(rhs) - len(rhs.lstrip())
        why = f"syntax error ({exc.msg})" if exc.msg and exc.msg != "invalid syntax" else "syntax error"
        raise _fail(text, offset + lead + int(exc.offset or 1), why) from None
    except (RecursionError, MemoryError, ValueError):
        raise _fail(text, offset + 1, "expression too deeply nested") from None
    offset += len(rhs) - len(rhs.lstrip())
    _check(text, tree, offset)
    return TermSpec(text, output, op, tree, offset)


def _check(text: str, tree: ast.expr, offset: int) -> None:
    count = 0
    for node in _walk_ordered(tree):
        count += 1
        if count > MAX_NODES:
            raise _fail(text, offset + 1, f"more than {MAX_NODES} syntax elements")
        col = offset + getattr(node, "col_offset", 0) + 1
        if isinstance(node, ast.BinOp):
            if not isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)):
                raise _fail(text, col + _op_shift(text, node, offset),
                            "operator not allowed (use + - * / **)")
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.USub, ast.UAdd)):
                raise _fail(text, col, "operator not allowed (use + - * / **)")
        elif isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise _fail(text, col, "only numbers are allowed as constants")
        elif isinstance(node, ast.Name):
            if node.id.startswith("_"):
                raise _fail(text, col, f"name {node.id!r} not allowed (leading underscore)")
            if node.id in FUNCTIONS:
                raise _fail(text, col, f"{node.id} is a function: write {node.id}(...)")
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                if isinstance(node.func, ast.Name):
                    raise _fail(text, col, f"unknown function {node.func.id!r} (allowed: "
                                           + ", ".join(FUNCTIONS) + ")")
                raise _fail(text, col, "only the functions " + ", ".join(FUNCTIONS) + " can be called")
            if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
                raise _fail(text, col, f"{node.func.id}() takes plain arguments")
            want = FUNCTIONS[node.func.id]
            if len(node.args) != want:
                raise _fail(text, col, f"{node.func.id}() takes {want} argument(s), "
                                       f"got {len(node.args)}")
            if node.func.id in ("smooth", "ddt") and not isinstance(node.args[0], ast.Name):
                raise _fail(text, col, f"{node.func.id}() takes a channel name")
        elif isinstance(node, (ast.operator, ast.unaryop, ast.Load)):
            continue
        else:
            raise _fail(text, col, f"{type(node).__name__.lower()} not allowed in a term")


def _op_shift(text: str, node: ast.BinOp, offset: int) -> int:
    """Column shift from a BinOp's start to its operator (best effort, for the pointer)."""
    left_end = getattr(node.left, "end_col_offset", None)
    if left_end is None:
        return 0
    seg = text[offset + left_end:]
    stripped = len(seg) - len(seg.lstrip(" )"))
    return left_end - node.col_offset + stripped


# ------------------------------------------------------------------------------ units

Unit = tuple  # sorted tuple of (symbol, exponent) pairs; () is dimensionless

_SYMBOL = re.compile(r"^([A-Za-z]+)(?:\^(-?\d+(?:\.\d+)?))?$")
_DIMENSIONLESS = {"", "-", "1", "rad"}


def parse_unit(text: str) -> Unit | None:
    """'N*m', 'rad/s^2', '1/V' -> Unit; None when it cannot be read. degC counts as K (terms
    use temperature differences); rad is dimensionless."""
    s = (text or "").strip()
    if s in _DIMENSIONLESS:
        return ()
    parts = s.split("/")
    out: dict[str, float] = {}
    for k, part in enumerate(parts):
        for sym in part.split("*"):
            sym = sym.strip()
            if sym in _DIMENSIONLESS:
                continue
            m = _SYMBOL.match(sym)
            if not m:
                return None
            name = "K" if m.group(1) == "degC" else m.group(1)
            if name in _DIMENSIONLESS:
                continue
            e = float(m.group(2) or 1) * (1 if k == 0 else -1)
            out[name] = out.get(name, 0.0) + e
    return _norm(out)


def _norm(d: Mapping[str, float]) -> Unit:
    return tuple(sorted((k, float(v)) for k, v in d.items() if abs(v) > 1e-9))


def unit_product(a: Unit, b: Unit, sign: float = 1.0) -> Unit:
    d = dict(a)
    for k, v in b:
        d[k] = d.get(k, 0.0) + sign * v
    return _norm(d)


def _pow(a: Unit, p: float) -> Unit:
    return _norm({k: v * p for k, v in a})


def format_unit(u: Unit | None) -> str:
    if u is None:
        return "?"
    if not u:
        return "-"

    def one(k: str, v: float) -> str:
        v = abs(v)
        return k if v == 1 else f"{k}^{v:g}"
    num = "*".join(one(k, v) for k, v in u if v > 0) or "1"
    den = [one(k, v) for k, v in u if v < 0]
    if not den:
        return num
    return f"{num}/{den[0]}" if len(den) == 1 else f"{num}/({'*'.join(den)})"


# Inferred kind of a sub-expression: ("known", unit) | ("free",) fitted factor absorbs any unit |
# ("number",) a literal (takes the unit of what it is added to) | ("unknown",) no unit known.
FREE, NUMBER, UNKNOWN = ("free",), ("number",), ("unknown",)


def infer_units(text: str, node: ast.expr, offset: int, unit_of: Mapping[str, Unit | None],
           params: set[str]) -> tuple:
    col = offset + getattr(node, "col_offset", 0) + 1
    rec = lambda n: infer_units(text, n, offset, unit_of, params)  # noqa: E731
    if isinstance(node, ast.Constant):
        return NUMBER
    if isinstance(node, ast.Name):
        if node.id in params:
            return FREE
        u = unit_of.get(node.id)
        return ("known", u) if u is not None else UNKNOWN
    if isinstance(node, ast.UnaryOp):
        return rec(node.operand)
    if isinstance(node, ast.Call):
        fn = node.func.id
        args = [rec(a) for a in node.args]
        if fn in ("min", "max"):
            return _add_units(text, col, args[0], args[1], fn + "()")
        a = args[0]
        if fn == "smooth":
            return a
        if fn == "ddt":
            return ("known", unit_product(a[1], (("s", 1.0),), -1)) if a[0] == "known" else a
        if fn in DIMENSIONLESS_ARG:
            if a[0] == "known" and a[1]:
                raise _fail(text, col, f"{fn}() needs a dimensionless argument, got "
                                       f"{format_unit(a[1])}")
            return ("known", ()) if a[0] != "free" else FREE
        if fn == "sqrt":
            return ("known", _pow(a[1], 0.5)) if a[0] == "known" else a
        return a  # abs
    assert isinstance(node, ast.BinOp)
    left, right = rec(node.left), rec(node.right)
    if isinstance(node.op, (ast.Add, ast.Sub)):
        return _add_units(text, col + _op_shift(text, node, offset), left, right,
                          "+" if isinstance(node.op, ast.Add) else "-")
    if isinstance(node.op, (ast.Mult, ast.Div)):
        sign = 1.0 if isinstance(node.op, ast.Mult) else -1.0
        if FREE in (left, right):
            return FREE
        if UNKNOWN in (left, right):
            return UNKNOWN
        lu = left[1] if left[0] == "known" else ()
        ru = right[1] if right[0] == "known" else ()
        if left == NUMBER and right == NUMBER:
            return NUMBER
        return ("known", unit_product(lu, ru, sign))
    # power
    expo = _constant_value(node.right)
    if expo is None:
        if left[0] == "known" and left[1]:
            raise _fail(text, col, "a power with a fitted exponent needs a dimensionless base, "
                                   f"got {format_unit(left[1])}")
        return FREE if FREE in (left, right) else ("known", ())
    if left[0] == "known":
        return ("known", _pow(left[1], expo))
    return left


def _constant_value(node: ast.expr) -> float | None:
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.operand, ast.Constant):
        v = float(node.operand.value)
        return -v if isinstance(node.op, ast.USub) else v
    return None


def _add_units(text: str, col: int, a: tuple, b: tuple, what: str) -> tuple:
    if UNKNOWN in (a, b):
        return UNKNOWN
    if a[0] == "known" and b[0] == "known":
        if a[1] != b[1]:
            raise _fail(text, col, f"cannot combine {format_unit(a[1])} and {format_unit(b[1])} "
                                   f"with {what}")
        return a
    if a[0] == "known":
        return a
    if b[0] == "known":
        return b
    return FREE if FREE in (a, b) else NUMBER


# ------------------------------------------------------------------------------ binding

@dataclass(frozen=True)
class BoundTerm:
    """A term bound to one model's sample table."""

    spec: TermSpec
    output: str
    channels: tuple[str, ...]          # sample-table columns used
    models: tuple[str, ...]            # outputs whose base prediction is used (<out>_model)
    params: tuple[str, ...]            # free parameters, in order of appearance
    unit: Unit | None                  # inferred unit of the right-hand side (None: unknown)

    def __call__(self, params: Mapping[str, float], data: Any, base: Mapping[str, np.ndarray]):
        """The term's value on the rows of data (a pandas DataFrame), as {output: array}."""
        val = evaluate(self.spec.tree, _Env(params, data, base))
        val = np.broadcast_to(np.asarray(val, float), (len(data),))
        if self.spec.op == "-=":
            val = -val
        return {self.output: val}


def bind(spec: TermSpec, columns: Sequence[str], outputs: Sequence[str], primary: str,
         column_units: Mapping[str, str], declared: Sequence[str] | None = None,
         known_channels: Sequence[str] = ()) -> BoundTerm:
    """Classify the names of a parsed term against a model's columns and outputs.

    declared: the parameter names a term file declares (None: any other name is a parameter,
    as on the command line). known_channels: names that are channels elsewhere (a channel this
    log lacks is reported as missing, exit 4, not taken for a parameter)."""
    text = spec.text
    output = spec.output or primary
    if output not in outputs:
        raise _fail(text, 1, f"{output!r} is not an output of this model (outputs: "
                             f"{', '.join(outputs)})")
    cols = [c for c in columns if c not in ("run",)]
    cols_used, models, params = [], [], []
    for node in _walk_ordered(spec.tree):
        if not isinstance(node, ast.Name) or node.id in cols_used + models + params:
            continue
        name = node.id
        col = spec.offset + node.col_offset + 1
        if name == output:
            raise _fail(text, col, f"{name} is the measured output the term must explain; use "
                                   f"{name}{MODEL_SUFFIX} for the model's prediction")
        if name.endswith(MODEL_SUFFIX) and name[:-len(MODEL_SUFFIX)] in outputs:
            models.append(name)
        elif name in cols:
            cols_used.append(name)
        elif declared is not None:
            if name not in declared:
                raise _fail(text, col, f"unknown name {name!r}: not a column of this model "
                                       f"nor a declared parameter" + _suggest(name, cols))
            params.append(name)
        elif name.endswith(MODEL_SUFFIX):
            raise _fail(text, col, f"{name!r}: {name[:-len(MODEL_SUFFIX)]!r} is not an output "
                                   f"of this model (outputs: {', '.join(outputs)})")
        elif name in known_channels:
            raise ChannelMissingError(f"term {text!r}: {name!r} is not in the log(s) "
                                      f"(columns: {', '.join(cols)})")
        else:
            close = difflib.get_close_matches(name, cols, n=1, cutoff=0.8)
            if close and len(name) > 3:
                raise _fail(text, col, f"unknown name {name!r}" + _suggest(name, cols))
            params.append(name)
    for fn, arg in spec.smoothed_or_rates():
        if arg not in cols_used:
            raise _fail(text, spec.offset + 1, f"{fn}() takes a channel name, not {arg!r}")
    if not params:
        raise _fail(text, spec.offset + 1, "the term needs at least one free parameter "
                                           "(a name that is not a column, e.g. a)")
    unit_of: dict[str, Unit | None] = {c: parse_unit(column_units[c]) if c in column_units else None
                                       for c in cols_used}
    for m in models:
        o = m[:-len(MODEL_SUFFIX)]
        unit_of[m] = parse_unit(column_units[o]) if o in column_units else None
    kind = infer_units(text, spec.tree, spec.offset, unit_of, set(params))
    out_unit = parse_unit(column_units.get(output, "")) if output in column_units else None
    unit = kind[1] if kind[0] == "known" else (() if kind == NUMBER else None)
    if kind[0] == "known" and out_unit is not None:
        want = () if spec.mode == "multiply" else out_unit
        if kind[1] != want:
            what = "a dimensionless factor" if spec.mode == "multiply" else f"{format_unit(out_unit)}"
            raise _fail(text, spec.offset + 1, f"the term is in {format_unit(kind[1])} but must be "
                                               f"{what} ({output}): put a free parameter in front")
    return BoundTerm(spec, output, tuple(cols_used), tuple(models), tuple(params), unit)


def _suggest(name: str, cols: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, cols, n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


# ------------------------------------------------------------------------------ evaluation

class _Env:
    def __init__(self, params: Mapping[str, float], data: Any, base: Mapping[str, np.ndarray]):
        self.params, self.data, self.base = params, data, base

    def name(self, n: str) -> Any:
        if n in self.params:
            return float(self.params[n])
        if n.endswith(MODEL_SUFFIX) and n[:-len(MODEL_SUFFIX)] in self.base:
            return np.asarray(self.base[n[:-len(MODEL_SUFFIX)]], float)
        return self.data[n].to_numpy(float)

    def derived(self, fn: str, n: str) -> np.ndarray:
        import pandas as pd

        from .views import time_smooth
        v = self.data[n].to_numpy(float)
        t = self.data["t"].to_numpy(float)
        # Hashing the labels, not sorting them (np.unique on strings took 10 ms of every
        # evaluation on 10 000 samples); the codes only group the rows by run.
        codes = pd.factorize(self.data["run"].astype(str))[0]
        if fn == "smooth":
            return time_smooth(v, t, codes, SMOOTH_HALF_WIDTH_S)
        out = np.zeros_like(v)
        for c in np.unique(codes):
            m = np.nonzero(codes == c)[0]
            if m.size > 2:
                out[m] = np.gradient(v[m], t[m])
        return out


_BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide,
           ast.Pow: np.power}
_UNARY_FN = {"exp": np.exp, "log": np.log, "sqrt": np.sqrt, "abs": np.abs, "tanh": np.tanh}


def evaluate(node: ast.expr, env: Any) -> Any:
    """Evaluate a whitelisted tree (parse_term checked it) on numpy values."""
    with np.errstate(all="ignore"):
        return _eval(node, env)


def _eval(node: ast.expr, env: Any) -> Any:
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        return env.name(node.id)
    if isinstance(node, ast.UnaryOp):
        v = _eval(node.operand, env)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](np.asarray(_eval(node.left, env), float),
                                      np.asarray(_eval(node.right, env), float))
    if isinstance(node, ast.Call):
        fn = node.func.id
        if fn in ("smooth", "ddt"):
            return env.derived(fn, node.args[0].id)
        args = [np.asarray(_eval(a, env), float) for a in node.args]
        if fn == "min":
            return np.minimum(*args)
        if fn == "max":
            return np.maximum(*args)
        return _UNARY_FN[fn](args[0])
    raise UsageError(f"{type(node).__name__} cannot be evaluated")  # unreachable after _check


def render_number(x: float) -> str:
    """A reference value as the proposal writes it into an expression (4 significant digits)."""
    return f"{float(x):.4g}"
