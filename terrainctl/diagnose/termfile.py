"""Effects written as expressions in a small TOML file (``--effects-file F.toml``).

A found term can be kept and shared without Python::

    [[effect]]
    name = "battery-dp"
    model = "soil"                     # soil | drawbar | mcr, or a list of them
    expression = "DP += a*(battery_voltage - 24)*W"   # OUTPUT += | -= | *= EXPR
    description = "drawbar pull sags with the battery, in proportion to the load"
    [effect.parameters.a]
    start = 0.0                        # must make the term absent (0 for +=/-=, factor 1 for *=)
    lower = -1.0
    upper = 1.0
    unit = "1/V"
    scale = 0.001                      # optional: typical magnitude (else from the data)

The expression uses the language of ``--with-term`` (terrainctl.diagnose.expr); every free
name must be declared under ``parameters``. Problems are one-line input errors (exit 3).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from ..errors import InputError, TerrainctlError
from .effects import MODELS, Effect, Registry
from .expr import bind, parse_term

KEYS = {"name", "model", "expression", "description", "parameters", "output"}
PARAM_KEYS = {"start", "lower", "upper", "unit", "scale"}


def load_term_file(path: str | Path, registry: Registry) -> list[Effect]:
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not valid TOML: {exc}") from None
    entries = doc.get("effect")
    if not isinstance(entries, list) or not entries or set(doc) - {"effect"}:
        raise InputError(f"{p}: expected one or more [[effect]] tables and nothing else")
    out = []
    for k, entry in enumerate(entries):
        where = f"{p}: [[effect]] #{k + 1}"
        if not isinstance(entry, dict):
            raise InputError(f"{where}: must be a table")
        try:
            eff = _effect(entry, where, str(p))
        except InputError:
            raise
        except TerrainctlError as exc:
            raise InputError(f"{where}: {exc}") from None
        registry.register(eff)
        out.append(eff)
    return out


def _effect(entry: dict[str, Any], where: str, source: str) -> Effect:
    from .terms import MODEL_OUTPUTS, column_units, known_channels
    from .adapters import MCR_COLUMNS, TESTBED_COLUMNS
    extra = set(entry) - KEYS
    if extra:
        raise InputError(f"{where}: unknown key(s) {', '.join(sorted(extra))} "
                         f"(allowed: {', '.join(sorted(KEYS))})")
    for key in ("name", "model", "expression", "parameters"):
        if key not in entry:
            raise InputError(f"{where}: missing key {key!r}")
    name, expr = entry["name"], entry["expression"]
    if not isinstance(name, str) or not name.strip() or not isinstance(expr, str):
        raise InputError(f"{where}: name and expression must be strings")
    models = entry["model"] if isinstance(entry["model"], list) else [entry["model"]]
    if not models or any(m not in MODELS for m in models):
        raise InputError(f"{where}: model must be one of {', '.join(MODELS)} (or a list)")
    params = _parameters(entry["parameters"], where)
    spec = parse_term(expr)
    if "output" in entry:
        if spec.output is not None and spec.output != entry["output"]:
            raise InputError(f"{where}: output {entry['output']!r} but the expression writes "
                             f"{spec.output!r}")
        spec = parse_term(f"{entry['output']} += {expr}") if spec.output is None else spec
    bound = None
    for m in models:
        outputs, primary = MODEL_OUTPUTS[m]
        cols = list(MCR_COLUMNS if m == "mcr" else TESTBED_COLUMNS)
        # Bound against the model's documented columns; a log lacking one makes the effect
        # "not testable" in the screen, as for any effect.
        bound = bind(spec, cols, outputs, primary, column_units(cols + list(outputs)),
                     declared=list(params), known_channels=sorted(known_channels()))
    assert bound is not None
    unused = [q for q in params if q not in bound.params]
    if unused:
        raise InputError(f"{where}: parameter(s) {', '.join(unused)} not used in the expression")
    specs = {q: (v["start"], v["lower"], v["upper"], v.get("unit", "")) for q, v in params.items()}
    scales = {q: v["scale"] for q, v in params.items() if "scale" in v}
    return Effect(name.strip(), tuple(models) if len(models) > 1 else models[0],
                  str(entry.get("description") or f"term {expr}"), " ".join(spec.text.split()),
                  specs, bound, spec.mode, bound.channels, (bound.output,), source, scales)


def _parameters(table: Any, where: str) -> dict[str, dict[str, Any]]:
    if not isinstance(table, dict) or not table:
        raise InputError(f"{where}: parameters must be a table of [parameters.NAME] tables")
    out = {}
    for q, v in table.items():
        if not isinstance(v, dict):
            raise InputError(f"{where}: parameter {q!r} must be a table (start, lower, upper, unit)")
        bad = set(v) - PARAM_KEYS
        missing = {"start", "lower", "upper"} - set(v)
        if bad or missing:
            raise InputError(f"{where}: parameter {q!r}: "
                             + (f"unknown key(s) {', '.join(sorted(bad))}" if bad else
                                f"missing {', '.join(sorted(missing))}"))
        nums = {}
        for key in ("start", "lower", "upper") + (("scale",) if "scale" in v else ()):
            x = v[key]
            if isinstance(x, bool) or not isinstance(x, (int, float)) or math.isnan(float(x)):
                raise InputError(f"{where}: parameter {q!r}: {key} must be a number")
            nums[key] = float(x)
        if not (nums["lower"] <= nums["start"] <= nums["upper"]) or nums["lower"] >= nums["upper"]:
            raise InputError(f"{where}: parameter {q!r} needs lower <= start <= upper")
        if "scale" in nums and not nums["scale"] > 0:
            raise InputError(f"{where}: parameter {q!r}: scale must be > 0")
        unit = v.get("unit", "")
        if not isinstance(unit, str):
            raise InputError(f"{where}: parameter {q!r}: unit must be a string")
        out[q] = {**nums, "unit": unit}
    return out
