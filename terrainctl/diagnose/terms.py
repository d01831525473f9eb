"""Terms written as expressions (``--with-term``, TOML effect files) and term proposal.

A term is an ``Effect`` whose ``term`` is a bound expression (terrainctl.diagnose.expr), so it is
fitted jointly with the base model, screened and gated exactly like a built-in effect.

Proposal (SINDy-like sparse selection): a library of candidate terms for the primary output is
built from the log's channels (deviation from a reference, its square, its product with the
load and with the model's own prediction, its rate) and selected forward with the engine's own
screen (HAC score test with Holm over the whole library, grouped leave-one-run-out gain, delta
BIC), at most three terms, each refitted jointly with the base model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np

from ..channels import CHANNELS
from ..errors import InputError, UsageError
from ..threads import single_thread
from .effects import Effect
from .engine import Candidate, State, screen
from .expr import (BoundTerm, Unit, bind, format_unit, infer_units, parse_term, parse_unit,
                   render_number)
from .expr import unit_product as _mul
from .model import Dataset, ModelAdapter
from .stats import holm, score_test

MAX_TERMS = 3
FINALISTS = 8          # library terms with the smallest score-test p per step go through the full screen
PER_CHANNEL = 2        # ... at most this many of them built on the same channel
SCALE_SHARE = 0.1      # a parameter's optimizer scale moves its output by 0.1 sd
# Held-out gain a library term needs (the engine's MIN_GAIN is for a registry effect named in
# advance). The proposal takes the best of ~50 terms, and on null testbed logs the soil fit's own
# misfit in the load is real structure that products with W or DP_model (and proxies of the
# slip program: time_in_run, wheel_angle) reach: 4 of 60 nulls passed every gate at 2.5 %, with
# gains of 2.7-3.4 % and p_adj down to 0.002 (Holm over the library). Measured at this bar
# (docs/diagnose.md, "Measured: proposal"): the best first-step library gain on 150 fresh nulls
# is at most 4.3 %; the terms of the planted effects gain 24-47 % (battery) and 11.4-23.5 %
# (slip drag, on top of the registry proxy it later drops). A smaller slip drag than the
# benchmark's is missed first.
LIBRARY_MIN_GAIN = 0.10
# Units of the sample-table columns (docs/diagnose.md, "Columns of the sample table").
COLUMN_UNITS = {"t": "s", "time_in_run": "s", "W": "N", "T": "N*m", "DP": "N", "z": "m",
                "theta1": "rad", "slip": "-", "omega": "rad/s", "V": "m/s", "speed": "m/s",
                "current": "A", "motor_temperature": "degC", "battery_voltage": "V",
                "slip_velocity": "m/s", "domega_dt": "rad/s^2", "dV_dt": "m/s^2", "dz_dt": "m/s",
                "wheel_angle": "rad"}
MODEL_OUTPUTS = {"soil": (("W", "T", "DP"), "DP"), "drawbar": (("DP",), "DP"),
                 "mcr": (("current",), "current")}
# Stated references of the library's deviations; a channel not listed here and not in
# MEAN_REFERENCE is taken about zero (speeds, rates, slip, sinkage, load: a physical zero).
STATED_REFERENCE = {"motor_temperature": 25.0}
MEAN_REFERENCE = ("battery_voltage",)      # no nominal voltage is logged: the log's mean
# Slow channels that also sense the output (views.SLOW_CHANNELS): used smoothed over +-1 s.
SLOW_CHANNELS = ("battery_voltage", "motor_temperature")
RAW_RATES = ("battery_voltage", "motor_temperature", "W", "omega", "speed")
NOT_LIBRARY = ("t", "run", "segment", "side", "direction")


def column_units(columns: Sequence[str]) -> dict[str, str]:
    out = {}
    for c in columns:
        if c in COLUMN_UNITS:
            out[c] = COLUMN_UNITS[c]
        elif c in CHANNELS and CHANNELS[c].kind == "numeric":
            out[c] = CHANNELS[c].unit
    return out


def known_channels() -> set[str]:
    from .adapters import MCR_COLUMNS, TESTBED_COLUMNS
    return set(CHANNELS) | set(TESTBED_COLUMNS) | set(MCR_COLUMNS)


def _normal(text: str) -> str:
    return " ".join(text.split())


def param_unit(bound: BoundTerm, pname: str, out_unit: Unit | None) -> str:
    """Unit of a parameter that is a plain factor of an additive term (else '')."""
    import ast

    if bound.spec.mode != "add" or out_unit is None or len(bound.params) != 1:
        return ""
    node = bound.spec.tree
    # The parameter must be a factor of the top-level product chain.
    chain = [node]
    factors = []
    while chain:
        n = chain.pop()
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Mult):
            chain += [n.left, n.right]
        elif isinstance(n, ast.UnaryOp):
            chain.append(n.operand)
        else:
            factors.append(n)
    if not any(isinstance(f, ast.Name) and f.id == pname for f in factors):
        return ""
    unit_of = {c: parse_unit(u) for c, u in column_units(bound.channels).items()}
    for m in bound.models:
        o = m[:-len("_model")]
        unit_of[m] = parse_unit(COLUMN_UNITS.get(o, ""))
    unit_of[pname] = ()
    try:
        kind = infer_units(bound.spec.text, node, bound.spec.offset, unit_of, set())
    except UsageError:
        return ""
    if kind[0] != "known":
        return ""
    return format_unit(_mul(out_unit, kind[1], -1))


def data_scales(bound: BoundTerm, ds: Dataset, start: Mapping[str, float]) -> dict[str, float]:
    """Optimizer scale of each parameter: the change that moves the output by 0.1 of its sd
    (the term's derivative at the start values, measured outputs standing in for the model)."""
    base = {o: ds.y(o) for o in ds.outputs}
    y_sd = max(float(np.std(ds.y(bound.output))), 1e-12)
    v0 = bound(start, ds.frame, base)[bound.output]
    out = {}
    for p in bound.params:
        probe = dict(start)
        probe[p] = start[p] + 1.0
        d = bound(probe, ds.frame, base)[bound.output] - v0
        rms = float(np.sqrt(np.nanmean(d ** 2))) if np.isfinite(d).any() else 0.0
        out[p] = SCALE_SHARE * y_sd / rms if rms > 0 and math.isfinite(rms) else 1.0
    return out


def term_effect(text: str, adapter: ModelAdapter, ds: Dataset,
                parameters: Mapping[str, tuple[float, float, float, str]] | None = None,
                name: str | None = None, source: str = "--with-term",
                description: str = "") -> Effect:
    """An Effect from an expression, bound to the dataset's columns (CLI: parameters start at 0,
    unbounded; a term file states start values and bounds)."""
    spec = parse_term(text)
    units = column_units(ds.frame.columns)
    bound = bind(spec, list(ds.frame.columns), ds.outputs, ds.primary, units,
                 declared=list(parameters) if parameters is not None else None,
                 known_channels=sorted(known_channels()))
    out_unit = parse_unit(units.get(bound.output, ""))
    if parameters is None:
        parameters = {p: (0.0, -math.inf, math.inf, param_unit(bound, p, out_unit))
                      for p in bound.params}
    start = {p: float(parameters[p][0]) for p in bound.params}
    check_absent_at_start(bound, ds, start)
    return Effect(name or _normal(text), adapter.name, description or f"term {_normal(text)}",
                  _normal(text), dict(parameters), bound, bound.spec.mode, bound.channels,
                  (bound.output,), source, data_scales(bound, ds, start))


def check_absent_at_start(bound: BoundTerm, ds: Dataset, start: Mapping[str, float]) -> None:
    """The screening test is taken at the start values, so there the term must be absent."""
    base = {o: ds.y(o) for o in ds.outputs}
    v = bound(start, ds.frame, base)[bound.output]
    want = 1.0 if bound.spec.mode == "multiply" else 0.0
    scale = max(1.0, float(np.nanmax(np.abs(v)))) if bound.spec.mode == "multiply" else 1.0
    dev = float(np.nanmax(np.abs(v - want))) if np.isfinite(v).any() else math.inf
    if not dev <= 1e-9 * scale * max(1.0, float(np.std(ds.y(bound.output)))):
        what = "1 (a factor: write e.g. 1 + a*(...))" if want else "0 (write it as a*(...))"
        vals = ", ".join(f"{k} = {v:g}" for k, v in start.items())
        raise UsageError(f"term {bound.spec.text!r}: at its start values ({vals}) the term must "
                         f"be {what}, so that the screening test is taken where it is absent")


def rescale(effect: Effect, ds: Dataset) -> Effect:
    """Data-driven optimizer scales for an expression effect from a term file (unless stated)."""
    if not isinstance(effect.term, BoundTerm):
        return effect
    if any(c not in ds.frame.columns for c in effect.term.channels):
        return effect          # the screen reports it as not testable (needs the channel)
    start = effect.initial()
    try:
        check_absent_at_start(effect.term, ds, start)
    except UsageError as exc:
        raise InputError(f"{effect.source}: effect {effect.name!r}: {exc}") from None
    if effect.scales:
        return effect
    return replace(effect, scales=data_scales(effect.term, ds, start))


# ------------------------------------------------------------------------------ library

@dataclass(frozen=True)
class LibraryTerm:
    feature: str           # expression without the coefficient (parseable)
    equation: str          # the same with units on the references, for people
    channels: tuple[str, ...]
    unit: Unit | None      # unit of the feature


def _channels_for_library(adapter: ModelAdapter, ds: Dataset) -> list[str]:
    from .views import candidate_variables
    cols = [c for c in candidate_variables(adapter, ds) if c not in NOT_LIBRARY
            and c not in adapter.not_features]
    if adapter.name in ("soil", "drawbar") and "W" in ds.frame.columns and "W" not in cols:
        cols.insert(0, "W")
    return cols


def build_library(adapter: ModelAdapter, ds: Dataset) -> list[LibraryTerm]:
    """Candidate features for the primary output: for each channel x with reference x0,
    d = x - x0, d^2, d W (load), d * <primary>_model, and d/dt of raw slow or command channels."""
    out_name = ds.primary
    units = column_units(ds.frame.columns)
    load = "W" if adapter.name in ("soil", "drawbar") and "W" in ds.frame.columns else None
    lib: list[LibraryTerm] = []
    for x in _channels_for_library(adapter, ds):
        xs = f"smooth({x})" if x in SLOW_CHANNELS else x
        v = ds.frame[x].to_numpy(float)
        ref = STATED_REFERENCE.get(x, float(np.mean(v)) if x in MEAN_REFERENCE else 0.0)
        u = units.get(x, "")
        if ref:
            r = render_number(ref)
            d, deq = f"({xs} - {r})", f"({xs} - {r} {u})".replace(" degC", " degC")
        else:
            d, deq = xs, xs
        ux = parse_unit(u) if x in units else None
        sq = lambda a: None if a is None else _mul(a, a)  # noqa: E731
        prod = lambda a, b: None if a is None or b is None else _mul(a, b)  # noqa: E731
        lib.append(LibraryTerm(d, deq, (x,), ux))
        lib.append(LibraryTerm(f"{d}**2", f"{deq}^2", (x,), sq(ux)))
        if load and x != load:
            lib.append(LibraryTerm(f"{d}*{load}", f"{deq} {load}", (x, load),
                                   prod(ux, parse_unit(units[load]))))
        lib.append(LibraryTerm(f"{d}*{out_name}_model", f"{deq} {out_name}_model", (x,),
                               prod(ux, parse_unit(units.get(out_name, "")))))
        if x in RAW_RATES and f"d{x}_dt" not in ds.frame.columns:   # soil has domega_dt
            lib.append(LibraryTerm(f"ddt({x})", f"d{x}/dt", (x,),
                                   None if ux is None else _mul(ux, (("s", 1.0),), -1)))
    return lib


def _library_effect(term: LibraryTerm, k: int, adapter: ModelAdapter, ds: Dataset) -> Effect:
    text = f"{ds.primary} += a{k}*{term.feature}"
    return term_effect(text, adapter, ds, source="term proposal",
                       description=f"proposed term {ds.primary} += a{k} {term.equation}")


# ------------------------------------------------------------------------------ proposal

@dataclass
class ProposedTerm:
    expression: str
    equation: str
    output: str
    channels: tuple[str, ...]
    param: str
    value: float
    ci: tuple[float, float]
    unit: str
    candidate: Candidate

    def to_dict(self) -> dict[str, Any]:
        c = self.candidate
        return {"expression": self.expression, "equation": self.equation, "output": self.output,
                "channels": list(self.channels),
                "params": {self.param: {"value": self.value, "ci": list(self.ci),
                                        "unit": self.unit}},
                "heldout_gain": c.heldout_gain, "heldout_rmse_change": c.heldout_rmse_change,
                "p_adj": c.p_adj, "delta_bic": c.delta_bic,
                "folds_improved_active": c.folds_improved_active, "folds_active": c.folds_active}


@dataclass
class Proposal:
    output: str
    unit: str
    library_size: int
    terms: list[ProposedTerm]
    steps: list[list[dict[str, Any]]]
    heldout_rmse_before: float
    heldout_rmse_after: float
    final: State = field(repr=False, default=None)  # type: ignore[assignment]
    dropped: list[Any] = field(default_factory=list)   # backward.Dropped: registry proxies
    offsets: Any = None           # offsets.Offsets: the per-run offset candidate, when testable

    @property
    def found(self) -> bool:
        """A term or the per-run offsets passed the gates."""
        return bool(self.terms) or bool(self.offsets is not None and self.offsets.passes)

    def refresh(self, final: State, dropped: Sequence[Any], before: float) -> None:
        """Values, intervals and the held-out error from ``final`` (the model left after the
        registry effects that were proxies of the terms were dropped); ``before``: the held-out
        error of that model without the terms."""
        p, ci = final.params(), final.ci()
        for t in self.terms:
            key = f"{t.candidate.name}.{t.param}"
            t.value = p[key]
            t.ci = ci[key]
        self.final = final
        self.heldout_rmse_after = final.metrics[self.output].heldout_rmse
        self.heldout_rmse_before = before
        self.dropped = list(self.dropped) + list(dropped)

    def message(self) -> str:
        off = ""
        if self.offsets is not None and self.offsets.passes:
            o = self.offsets
            off = (f"; {self.output} differs between runs by a constant no channel explains "
                   f"(per-run offsets, sd {float(np.std(o.values)):.3g} {self.unit}, within-run "
                   f"held-out gain {100 * o.heldout_gain:+.0f} %): a sensor re-zeroed between "
                   "runs or a run-level condition the log does not record")
        if not self.terms:
            if off:
                return f"no channel term passes the gates{off}"
            return (f"the term library ({self.library_size} candidates from the log's channels) "
                    "holds nothing that passes the gates")
        b, a = self.heldout_rmse_before, self.heldout_rmse_after
        ch = a / b - 1.0 if b > 0 else float("nan")
        keep = " ".join(f"--with-term {t.expression!r}" for t in self.terms)
        return (f"proposed: {'; '.join(t.expression for t in self.terms)} (held-out "
                f"{self.output} RMSE {b:.3g} -> {a:.3g} {self.unit}, {100 * ch:+.0f} %); "
                f"keep with {keep}{off}")

    def to_dict(self) -> dict[str, Any]:
        return {"output": self.output, "unit": self.unit, "library_size": self.library_size,
                "terms": [t.to_dict() for t in self.terms], "steps": self.steps,
                "heldout_rmse_before": self.heldout_rmse_before,
                "heldout_rmse_after": self.heldout_rmse_after,
                "dropped_effects": [d.to_dict() for d in self.dropped],
                "offsets": self.offsets.to_dict() if self.offsets is not None else None,
                "message": self.message()}


def propose_terms(adapter: ModelAdapter, ds: Dataset, state: State, exact_cv: bool = False,
                  max_terms: int = MAX_TERMS, unit: str = "") -> Proposal:
    """Forward selection over the library with the engine's gates, starting from ``state``."""
    with single_thread():
        return _propose(adapter, ds, state, exact_cv, max_terms, unit)


def _prescreen(ds: Dataset, state: State, effects: Sequence[Effect]) -> list[float]:
    """The engine's score test for each library term (linear in its coefficient, so the
    null-derivative column is the feature itself, weighted, on the primary output's rows)."""
    n_out = len(ds.outputs)
    Js = state.fit.jac * state.comp.scale[None, :]
    k_out = ds.outputs.index(ds.primary)
    w = state.weights[ds.primary]
    out = []
    for e in effects:
        g = e.term({p: 1.0 for p in e.parameters}, ds.frame, state.pred)[ds.primary]
        G = np.zeros((n_out * ds.n, 1))
        G[k_out * ds.n:(k_out + 1) * ds.n, 0] = np.where(np.isfinite(g), g, 0.0) * w
        st = score_test(state.resid, Js, G, n_out, ds.run_codes)
        out.append(st.p if st.kind != "not-testable" and math.isfinite(st.p) else float("nan"))
    return out


def _finalists(finite: list[int], pvals: list[float], library: list[LibraryTerm]) -> list[int]:
    """The FINALISTS smallest-p library terms, at most PER_CHANNEL of them per channel: the
    variants of one proxy (x, x^2, x W of a channel that drifts with the runs) must not crowd
    the term that carries the structure out of the screen."""
    taken: list[int] = []
    count: dict[str, int] = {}
    for i in sorted(finite, key=lambda i: pvals[i]):
        key = library[i].channels[0]
        if count.get(key, 0) < PER_CHANNEL:
            taken.append(i)
            count[key] = count.get(key, 0) + 1
        if len(taken) == FINALISTS:
            break
    return taken


def library_gate(c: Candidate) -> None:
    """The engine's gates with the library's held-out gain bar (LIBRARY_MIN_GAIN) in place of
    the registry's: a candidate that passed on a gain at or below it fails, and its reason
    names the bar it missed."""
    if c.test_kind == "not-testable" or c.heldout_gain > LIBRARY_MIN_GAIN:
        return
    parts = [f for f in c.reason.split("; ") if f != "passes all three gates"]
    gain = (f"held-out gain {100 * c.heldout_gain:.1f} % <= {100 * LIBRARY_MIN_GAIN:.0f} % "
            "(library bar)")
    score = [f for f in parts if f.startswith("score test")]
    rest = [f for f in parts if not f.startswith(("score test", "held-out gain"))]
    c.passes = False
    c.reason = "; ".join(score + [gain] + rest)


def _propose(adapter: ModelAdapter, ds: Dataset, state: State, exact_cv: bool, max_terms: int,
             unit: str) -> Proposal:
    library = build_library(adapter, ds)
    before = state.metrics[ds.primary].heldout_rmse
    current = state
    chosen: list[tuple[LibraryTerm, Effect, Candidate]] = []
    steps: list[list[dict[str, Any]]] = []
    remaining = list(library)
    for step in range(max_terms):
        k = step + 1
        effects = [_library_effect(t, k, adapter, ds) for t in remaining]
        pvals = _prescreen(ds, current, effects)
        finite = [i for i, p in enumerate(pvals) if math.isfinite(p)]
        if not finite:
            break
        n_tests = len(finite)
        padj = holm([pvals[i] for i in finite])
        adj = dict(zip(finite, padj))
        order = _finalists(finite, pvals, remaining)
        # The screen's own score test gives these same p-values (a library term is linear in
        # its coefficient): a finalist that fails it here cannot pass there, so only the
        # others are fitted and cross-validated.
        live = [i for i in order if adj[i] < adapter.gates.alpha]
        scr = screen(adapter, ds, current, [effects[i] for i in live], exact_cv=exact_cv,
                     n_tests=n_tests)
        for c in scr.candidates:
            library_gate(c)
        rows = [{**c.to_dict(), "expression": effects[i].equation,
                 "equation": effects[i].description} for i, c in zip(live, scr.candidates)]
        rows += [{"name": effects[i].name, "expression": effects[i].equation,
                  "equation": effects[i].description, "p_raw": pvals[i], "p_adj": adj[i],
                  "heldout_gain": float("nan"), "delta_bic": float("nan"), "accepted": False,
                  "passes_gates": False, "folds_active": 0, "folds_improved_active": 0,
                  "reason": f"score test p_adj {adj[i]:.3g} >= {adapter.gates.alpha:g}"}
                 for i in order if i not in live]
        steps.append(rows)
        passing = [(i, c) for i, c in zip(live, scr.candidates) if c.passes]
        if not passing:
            break
        i_best, best = max(passing, key=lambda ic: ic[1].heldout_gain)
        best.accepted = True
        rows[live.index(i_best)]["accepted"] = True
        chosen.append((remaining[i_best], effects[i_best], best))
        current = scr.states[best.name]
        remaining = [t for j, t in enumerate(remaining) if j != i_best]
    terms = []
    p, ci = current.params(), current.ci()
    out_unit = parse_unit(COLUMN_UNITS.get(ds.primary, ""))
    for lt, eff, cand in chosen:
        (pname,) = list(eff.parameters)
        key = f"{eff.name}.{pname}"
        cu = "?" if lt.unit is None or out_unit is None else format_unit(_mul(out_unit, lt.unit, -1))
        terms.append(ProposedTerm(eff.equation, f"{ds.primary} += {pname} {lt.equation}", ds.primary,
                                  lt.channels, pname, p[key],
                                  ci[key], cu, cand))
    from .offsets import screen_offsets
    offsets = screen_offsets(ds, current, n_tests=len(library) + 1, unit=unit,
                             gates=adapter.gates)
    return Proposal(ds.primary, unit, len(library), terms, steps, before,
                    current.metrics[ds.primary].heldout_rmse, current, offsets=offsets)


def proposal_lines(prop: Mapping[str, Any]) -> list[str]:
    """Human lines for the CLI (from Proposal.to_dict())."""
    out = [f"term proposal for {prop['output']}: library of {prop['library_size']} candidates "
           f"from the log's channels, the {FINALISTS} with the smallest score-test p per step "
           f"(at most {PER_CHANNEL} per channel) screened "
           f"(Holm over the whole library, same gates as effects but a held-out gain > "
           f"{100 * LIBRARY_MIN_GAIN:.0f} %):"]

    def num(x: float, spec: str) -> str:
        return format(x, spec) if x is not None and math.isfinite(x) else "-"

    for k, rows in enumerate(prop["steps"]):
        for r in rows:
            mark = "ACCEPTED" if r["accepted"] else r["reason"].split("; ")[0]
            folds = f"{r['folds_improved_active']}/{r['folds_active']}" \
                if math.isfinite(r["heldout_gain"]) else "-"
            out.append(f"  step {k + 1}: {r['expression']:<52} gain "
                       f"{num(100 * r['heldout_gain'], '+6.1f'):>6} %  p_adj {num(r['p_adj'], '.2g')}"
                       f"  dBIC {num(r['delta_bic'], '.1f')}  folds {folds}  {mark}")
    for t in prop["terms"]:
        (pn, pv), = t["params"].items()
        out.append(f"  proposed: {t['equation']}")
        out.append(f"      {pn} = {pv['value']:.4g} [{pv['ci'][0]:.4g}, {pv['ci'][1]:.4g}] {pv['unit']}"
                   f"  (held-out gain {100 * t['heldout_gain']:+.1f} %)")
    off = prop.get("offsets")
    if off is not None:
        from .offsets import Offsets
        out.append("  last candidate: " + Offsets(**off).line())
    if prop["terms"]:
        out.append(f"  held-out {prop['output']} RMSE {prop['heldout_rmse_before']:.4g} -> "
                   f"{prop['heldout_rmse_after']:.4g} {prop['unit']} with the proposed term(s)")
    return out
