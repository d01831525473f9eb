"""The effect protocol, the registry, and loading user effect files.

An effect is a named physical term a base model leaves out. Built-in effects and user effects
use the same protocol and the same code path (``register``), so a user's effect gets exactly the
treatment a built-in one does: screening, held-out gain, ``--with``.

Protocol (a user file defines module-level ``EFFECTS = [Effect(...), ...]``, or calls
``register(Effect(...))``)::

    Effect(
        name="battery-sag",                    # what --with NAME refers to
        model="mcr",                           # "soil" | "drawbar" | "mcr" (or a tuple)
        description="current rises as the battery voltage sags",
        equation="I = I_base + a (V0 - V_batt)",
        parameters={"a": (0.0, -5.0, 5.0, "A/V")},   # name -> (initial, lower, upper, unit)
        term=lambda p, data, base: p["a"] * (25.0 - data["battery_voltage"]),
        mode="add",                            # "add": y = base + term; "multiply": y = base * term
        variables=("battery_voltage",),        # data columns the term needs
    )

``term(params, data, base)`` gets the effect's parameters (dict), the samples (a pandas
DataFrame with the model's columns, see ``terrainctl effects --model M``) and ``base``: the
prediction before this effect, a mapping output name -> array with ``base.params`` (the base
model's fitted parameters), ``base.primary`` (the primary output's name) and ``base.context``
(fixed model constants, e.g. ``wheel`` and ``n`` for soil). It returns an array
(applied to the primary output) or a dict output name -> array. The initial parameter values must
be the "effect absent" values (term 0 for "add", factor 1 for "multiply"): the screening test is
taken there.
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import pandas as pd

from ..errors import InputError, UsageError

MODELS = ("soil", "drawbar", "mcr")


class Base(dict):
    """The prediction before an effect: output -> array, plus the base model's parameters."""

    def __init__(self, outputs: Mapping[str, np.ndarray], params: Mapping[str, float],
                 primary: str, model: str, context: Mapping[str, Any] | None = None,
                 plain: Mapping[str, np.ndarray] | None = None) -> None:
        super().__init__(outputs)
        # The base model's own prediction before any effect (terms that re-run the physics
        # return their change relative to it).
        self.plain = dict(plain) if plain is not None else dict(outputs)
        self.params = dict(params)
        self.primary = primary
        self.model = model
        self.context = dict(context or {})


TermFn = Callable[[dict, pd.DataFrame, Base], "np.ndarray | dict[str, np.ndarray]"]


@dataclass(frozen=True)
class Effect:
    name: str
    model: str | tuple[str, ...]
    description: str
    equation: str
    parameters: Mapping[str, tuple[float, float, float, str]]
    term: TermFn
    mode: str = "add"
    variables: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()      # outputs the term touches (documentation); empty = primary
    source: str = "built-in"
    scales: Mapping[str, float] = field(default_factory=dict)  # typical parameter magnitudes

    @property
    def models(self) -> tuple[str, ...]:
        return (self.model,) if isinstance(self.model, str) else tuple(self.model)

    def validate(self) -> None:
        where = f"effect {self.name!r} ({self.source})"
        if not self.name or not isinstance(self.name, str):
            raise InputError(f"{where}: name must be a non-empty string")
        bad = [m for m in self.models if m not in MODELS]
        if bad:
            raise InputError(f"{where}: model must be one of {', '.join(MODELS)}, not {bad[0]!r}")
        if self.mode not in ("add", "multiply"):
            raise InputError(f"{where}: mode must be 'add' or 'multiply'")
        if not callable(self.term):
            raise InputError(f"{where}: term must be callable(params, data, base)")
        if not self.parameters:
            raise InputError(f"{where}: needs at least one parameter")
        for pname, spec in self.parameters.items():
            if len(spec) != 4:
                raise InputError(f"{where}: parameter {pname!r} must be (initial, lower, upper, unit)")
            init, lo, hi, _unit = spec
            if not (float(lo) <= float(init) <= float(hi)) or float(lo) >= float(hi):
                raise InputError(f"{where}: parameter {pname!r} needs lower <= initial <= upper")

    def initial(self) -> dict[str, float]:
        return {k: float(v[0]) for k, v in self.parameters.items()}

    def scale_of(self, pname: str) -> float:
        if pname in self.scales:
            return float(self.scales[pname])
        _init, lo, hi, _u = self.parameters[pname]
        width = float(hi) - float(lo)
        return max(abs(float(_init)), 0.1 * width if np.isfinite(width) else 1.0, 1e-12)

    def apply(self, params: dict, data: pd.DataFrame, base: Base) -> dict[str, np.ndarray]:
        """The prediction after this effect (new dict; base is not modified)."""
        out = self.term(params, data, base)
        if not isinstance(out, Mapping):
            out = {base.primary: out}
        pred = {k: np.asarray(v, float) for k, v in base.items()}
        for key, val in out.items():
            if key not in pred:
                raise InputError(f"effect {self.name!r}: term returned unknown output {key!r} "
                                 f"(model outputs: {', '.join(pred)})")
            val = np.broadcast_to(np.asarray(val, float), pred[key].shape)
            pred[key] = pred[key] + val if self.mode == "add" else pred[key] * val
        return pred

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "model": list(self.models), "description": self.description,
                "equation": self.equation, "mode": self.mode,
                "parameters": {k: {"initial": v[0], "lower": v[1], "upper": v[2], "unit": v[3]}
                               for k, v in self.parameters.items()},
                "variables": list(self.variables), "source": self.source}


class Registry:
    """Effects by (model, name); one code path for built-in and user effects."""

    def __init__(self) -> None:
        self._effects: dict[tuple[str, str], Effect] = {}

    def register(self, effect: Effect, replace: bool = False) -> None:
        effect.validate()
        for m in effect.models:
            key = (m, effect.name)
            if key in self._effects and not replace:
                raise InputError(f"effect {effect.name!r} for model {m!r} is already registered "
                                 f"({self._effects[key].source})")
            self._effects[key] = effect

    def for_model(self, model: str) -> list[Effect]:
        return [e for (m, _n), e in self._effects.items() if m == model]

    def get(self, model: str, name: str) -> Effect:
        try:
            return self._effects[(model, name)]
        except KeyError:
            have = ", ".join(e.name for e in self.for_model(model)) or "none"
            raise UsageError(f"no effect {name!r} for model {model!r} (have: {have})") from None

    def copy(self) -> "Registry":
        r = Registry()
        r._effects = dict(self._effects)
        return r


def builtin_registry() -> Registry:
    from .builtin import builtin_effects
    reg = Registry()
    for eff in builtin_effects():
        reg.register(eff)
    return reg


def load_effects_file(path: str | Path, registry: Registry) -> list[Effect]:
    """Import a user's Python file and register its effects (module-level EFFECTS list).

    The file runs as ordinary Python with the user's privileges: it is their own code."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: effects file not found")
    if p.suffix.lower() == ".toml":
        from .termfile import load_term_file   # expressions, no Python (docs/diagnose.md)
        return load_term_file(p, registry)
    mod_name = f"terrainctl_user_effects_{abs(hash(str(p.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, p)
    if spec is None or spec.loader is None:
        raise InputError(f"{p}: cannot import as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - a user's file: report, don't crash
        raise InputError(f"{p}: error while importing: {type(exc).__name__}: {exc}") from None
    effects = getattr(module, "EFFECTS", None)
    if effects is None:
        raise InputError(f"{p}: define a module-level list EFFECTS = [Effect(...), ...]")
    out: list[Effect] = []
    for eff in effects:
        if not isinstance(eff, Effect):
            raise InputError(f"{p}: EFFECTS must hold terrainctl.diagnose.Effect objects")
        if eff.source == "built-in":
            eff = Effect(**{**eff.__dict__, "source": str(p)})
        registry.register(eff)
        out.append(eff)
    return out
