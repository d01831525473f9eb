"""``diagnose``: compare, find where it fails, name the missing effect, add it.

Verdicts:
- "missing-effect": a registry effect passed all three gates (HAC score test after Holm,
  held-out gain by run, delta BIC) in forward selection;
- "unexplained-structure": after the registry effects are in, a black-box residual model still
  predicts the residual on held-out runs (names the variables, never an effect);
- "no-missing-effect": neither.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from .adapters import get_adapter
from .bootstrap import bootstrap_maxt
from .effects import Effect, Registry, builtin_registry, load_effects_file
from .engine import Candidate, Selection, State, forward_select
from .model import Dataset, ModelAdapter
from .views import ResidualStructure, Views, residual_structure, residual_views

VERDICTS = ("missing-effect", "no-missing-effect", "unexplained-structure")


def summary(state: State, ds: Dataset) -> dict[str, Any]:
    m = state.metrics[ds.primary]
    p = state.params()
    ci = state.ci()
    return {"fit_percent": m.fit_percent, "heldout_rmse": m.heldout_rmse, "params": p,
            "param_ci": {k: list(ci[k]) for k in p},
            "param_ci_method": "run jackknife (CR3), t(runs - 1)" if state.cov_run is not None
            else "HAC sandwich, normal",
            "rmse": m.rmse, "bias": m.bias, "heldout_fit_percent": m.heldout_fit_percent,
            "heldout_bias": m.heldout_bias, "primary": ds.primary,
            "outputs": {o: mm.to_dict() for o, mm in state.metrics.items()},
            "at_bound": list(state.fit.at_bound),
            "param_units": dict(zip(state.comp.names, state.comp.units))}


def primary_residual(state: State, ds: Dataset) -> np.ndarray:
    return ds.y(ds.primary) - state.pred[ds.primary]


@dataclass
class DiagnoseResult:
    model: str
    verdict: str
    effect: str | None
    candidates: list[Candidate]
    baseline: dict[str, Any]
    with_: list[str]
    after: dict[str, Any] | None
    residual_structure: ResidualStructure
    message: str
    selected: list[str]
    steps: list[list[Candidate]]
    views_before: Views
    views_after: Views | None
    shifts: list[dict[str, Any]]
    data: dict[str, Any]
    dataset: Dataset = field(repr=False, default=None)  # type: ignore[assignment]
    selection: Selection = field(repr=False, default=None)  # type: ignore[assignment]
    adapter: ModelAdapter = field(repr=False, default=None)  # type: ignore[assignment]
    proposal: Any = None          # terms.Proposal when the term proposal ran

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "verdict": self.verdict,
            "effect": self.effect,
            "candidates": [c.to_dict() for c in self.candidates],
            "baseline": self.baseline,
            "with": list(self.with_),
            "after": self.after,
            "residual_structure": self.residual_structure.to_dict(),
            "message": self.message,
            "selected": list(self.selected),
            "steps": [[c.to_dict() for c in s] for s in self.steps],
            "parameter_shifts": self.shifts,
            "diagnostics": self.views_before.to_dict(),
            "diagnostics_after": self.views_after.to_dict() if self.views_after else None,
            "data": self.data,
            "proposed_terms": [t.to_dict() for t in self.proposal.terms] if self.proposal else [],
            "proposal": self.proposal.to_dict() if self.proposal else None,
        }


def make_registry(model: str, effects_files: Sequence[str | Path] = ()) -> Registry:
    reg = builtin_registry()
    for f in effects_files:
        load_effects_file(f, reg)
    if not reg.for_model(model):
        raise UsageError(f"no effects registered for model {model!r}")
    return reg


def parameter_shifts(before: State, after: State) -> list[dict[str, Any]]:
    pb, pa = before.params(), after.params()
    cb, ca = before.ci(), after.ci()
    out = []
    for k in pa:
        row = {"name": k, "after": pa[k], "after_ci": list(ca[k])}
        if k in pb:
            row.update({"before": pb[k], "before_ci": list(cb[k]),
                        "shift": pa[k] - pb[k]})
        else:
            row.update({"before": None, "before_ci": None, "shift": None})
        out.append(row)
    return out


def _fmt_pct(x: float) -> str:
    return f"{100 * x:+.0f} %" if math.isfinite(x) else "n/a"


def verdict_message(verdict: str, effect: str | None, cands: list[Candidate],
                    rs: ResidualStructure, with_: list[str], before: dict, after: dict | None,
                    unit: str, primary: str, alpha: float) -> str:
    parts = []
    if with_ and after is not None:
        b, a = before["heldout_rmse"], after["heldout_rmse"]
        ch = a / b - 1 if b and math.isfinite(b) and math.isfinite(a) else float("nan")
        parts.append(f"with {' + '.join(with_)}: held-out {primary} RMSE {b:.3g} -> {a:.3g} {unit} "
                     f"({_fmt_pct(ch)})")
    if verdict == "missing-effect":
        c = next(c for c in cands if c.name == effect)
        what = f"held-out RMSE {_fmt_pct(c.heldout_rmse_change)}"
        if not (abs(c.heldout_rmse_change) >= 0.01) and c.rmse_change_by_output:
            # The effect acts on another output (e.g. torque): say where the error falls.
            o, ch = min(c.rmse_change_by_output.items(), key=lambda kv: kv[1])
            what = f"held-out {o} RMSE {_fmt_pct(ch)}, {primary} {_fmt_pct(c.heldout_rmse_change)}"
        parts.append(f"missing: {effect} ({what}); add with --with {effect}")
    elif verdict == "unexplained-structure":
        names = ", ".join(rs.variables) or "the logged variables"
        lead = f"after {effect}, " if effect else ""
        parts.append(f"{lead}structure remains that no registered effect explains: the residual "
                     f"depends on {names} (black-box r2_cv {rs.r2_cv:.2f}); write an effect for it "
                     "(--effects-file)")
    else:
        tested = [c for c in cands if c.test_kind != "not-testable"]
        # a candidate whose raw score-test p is >= alpha has no folds (engine UNTESTED)
        best = max((c for c in tested if math.isfinite(c.heldout_gain)),
                   key=lambda c: c.heldout_gain, default=None)
        tail = (f" (best candidate {best.name}: held-out gain {100 * best.heldout_gain:+.1f} %)" if best
                else f" (every candidate's score test p >= {alpha:g})" if tested else "")
        rest = "the rest of the registry" if with_ else "the registry"
        # The black box predicts nothing on held-out runs: say that, not "no structure", since
        # the binned views may still show small offsets the gates did not count.
        parts.append(f"no missing effect found in {rest}{tail}; the black-box residual model "
                     f"predicts nothing on held-out runs (r2_cv {rs.r2_cv:.2f})" if math.isfinite(rs.r2_cv)
                     else f"no missing effect found in {rest}{tail}")
    return "; ".join(parts)


UNITS = {"DP": "N", "T": "N*m", "W": "N", "current": "A"}


def _drop_proxies(adapter: ModelAdapter, ds: Dataset, sel: Selection, proposal: Any,
                  cands: list[Candidate], n_registry: int, exact_cv: bool, verdict: str, msg: str,
                  rs: ResidualStructure) -> tuple[str | None, str, str]:
    """Registry effects accepted before the proposed term(s) are tested again given them
    (diagnose/backward.py); the dropped ones leave ``sel.selected``, the candidate rows say why,
    and the proposal and verdict are refreshed from the model that is left."""
    from .backward import drop_proxies
    terms = [t.expression for t in proposal.terms]
    final, dropped = drop_proxies(adapter, ds, proposal.final, sel.selected, terms,
                                  n_tests=n_registry, exact_cv=exact_cv)
    if not dropped:
        return (sel.selected[0] if sel.selected else None), verdict, msg
    names = {d.name for d in dropped}
    left = [n for n in sel.selected if n not in names]
    if left:
        from .backward import without
        before = final
        for t in proposal.terms:
            before = without(adapter, ds, before, t.candidate.name, exact_cv)
    else:
        before = sel.forced or sel.base
    proposal.refresh(final, dropped, before.metrics[ds.primary].heldout_rmse)
    for c in cands:
        d = next((d for d in dropped if d.name == c.name), None)
        if d is not None:
            c.accepted = False
            c.reason = (f"accepted, then dropped given {'; '.join(terms)}: "
                        f"{d.candidate.reason}")
    sel.selected[:] = left
    sel.final = final
    what = ", ".join(f"{d.name} (held-out gain {100 * d.candidate.heldout_gain:+.1f} % given the "
                     "term)" for d in dropped)
    if sel.selected:
        effect = sel.selected[0]
        c = next(c for c in cands if c.name == effect)
        if verdict != "missing-effect":
            return effect, verdict, f"{msg}; dropped as a proxy of the proposed term: {what}"
        return effect, verdict, (f"missing: {effect} (held-out RMSE {_fmt_pct(c.heldout_rmse_change)})"
                                 f"; add with --with {effect}; dropped as a proxy of the proposed "
                                 f"term: {what}")
    return None, "unexplained-structure", (
        f"no registered effect is missing once the proposed term is in (dropped as its proxy: "
        f"{what}); structure remains that no registered effect explains (black-box r2_cv "
        f"{rs.r2_cv:.2f})")


def diagnose(logs: Sequence[Any], model: str, with_: Sequence[str] = (),
             effects_files: Sequence[str | Path] = (), bootstrap: int = 0, seed: int = 0,
             max_steps: int = 3, exact_cv: bool = False, adapter: ModelAdapter | None = None,
             registry: Registry | None = None, dataset: Dataset | None = None,
             with_terms: Sequence[str] = (), propose: bool = False,
             progress: Callable[[str], None] | None = None,
             **adapter_kw: Any) -> DiagnoseResult:
    """Run the whole loop on loaded runs (``Log`` objects) for one model.

    with_terms: expressions added like --with effects (``--with-term``); propose: run the term
    proposal (it also runs when structure remains that no registered effect explains);
    progress: gets a line per stage (baseline, screening k of N, re-screening, bootstrap,
    black box).

    Long because it is the loop's one script, read top to bottom in the order it runs (forced
    effects, forward selection, bootstrap, candidate rows, black box, term proposal, views):
    each stage is one call into engine, terms or views, and the lines between hand one stage's
    result to the next."""
    adapter = adapter or get_adapter(model, **adapter_kw)
    registry = registry or make_registry(model, effects_files)
    ds = dataset or adapter.dataset(list(logs))
    adapter = adapter.bound(ds)
    from .terms import rescale, term_effect
    effects = [rescale(e, ds) for e in registry.for_model(model)]
    forced: list[Effect] = []
    for name in with_:
        e = next(f for f in effects if f.name == registry.get(model, name).name)
        if e.name in {f.name for f in forced}:
            raise UsageError(f"--with {name} given twice")
        forced.append(e)
    for text in with_terms:
        e = term_effect(text, adapter, ds)
        if e.name in {f.name for f in forced}:
            raise UsageError(f"--with-term {text!r} given twice")
        forced.append(e)
    with_ = [f.name for f in forced]
    sel = forward_select(adapter, ds, effects, forced, max_steps=max_steps, exact_cv=exact_cv,
                         progress=progress)
    if bootstrap and sel.steps:
        if progress is not None:
            progress(f"bootstrap, B = {bootstrap}")
        before = sel.forced or sel.base
        bootstrap_maxt(ds, before, sel.steps[0], bootstrap, seed=seed)
    # Each candidate's row: from the step it was selected in, else its last screening.
    last: dict[str, Candidate] = {}
    for scr in sel.steps:
        for c in scr.candidates:
            if c.name not in last or not last[c.name].accepted:
                last[c.name] = c
    order = [e.name for e in effects if e.name not in {f.name for f in forced}]
    cands = [last[n] for n in order if n in last]
    cands.sort(key=lambda c: (not c.accepted, -(c.heldout_gain if math.isfinite(c.heldout_gain) else -9)))
    e_final = primary_residual(sel.final, ds)
    if progress is not None:
        progress("black-box residual check")
    rs = residual_structure(adapter, ds, e_final, seed=seed)
    effect = sel.selected[0] if sel.selected else None
    if rs.present:
        verdict = "unexplained-structure"
    elif sel.selected:
        verdict = "missing-effect"
    else:
        verdict = "no-missing-effect"
    base_sum = summary(sel.base, ds)
    after_sum = summary(sel.forced, ds) if sel.forced is not None else None
    unit = UNITS.get(ds.primary, "")
    msg = verdict_message(verdict, effect, cands, rs, list(with_), base_sum, after_sum, unit, ds.primary,
                          alpha=adapter.gates.alpha)
    proposal = None
    if propose or rs.present:
        from .terms import propose_terms
        proposal = propose_terms(adapter, ds, sel.final, exact_cv=exact_cv, unit=unit)
        if proposal.terms and sel.selected:
            effect, verdict, msg = _drop_proxies(adapter, ds, sel, proposal, cands, len(effects),
                                                 exact_cv, verdict, msg, rs)
        if proposal.found and verdict == "no-missing-effect":
            # A library term that passes the gates is structure no registered effect explains,
            # whatever the (weak) black box said.
            verdict = "unexplained-structure"
            msg = (f"no missing effect found in the registry, but structure remains that no "
                   f"registered effect explains (black-box r2_cv {rs.r2_cv:.2f}): "
                   + proposal.message())
        else:
            msg += "; " + proposal.message()
    if model == "drawbar":
        msg += " (drawbar form: terms may stand in for the form's approximation; use --model soil for physics)"
    vb = residual_views(adapter, ds, primary_residual(sel.base, ds), sel.base.names, sel.base.cov,
                        sel.base.fit.x, sel.base.fit.at_bound)
    va = None
    shifts: list[dict[str, Any]] = []
    if sel.forced is not None:
        va = residual_views(adapter, ds, primary_residual(sel.forced, ds), sel.forced.names,
                            sel.forced.cov, sel.forced.fit.x, sel.forced.fit.at_bound)
        shifts = parameter_shifts(sel.base, sel.forced)
    data = {"n_samples": ds.n, "n_runs": ds.n_runs, "folds": ds.fold_kind,
            "n_folds": len(ds.folds), "outputs": list(ds.outputs), "primary": ds.primary,
            "primary_unit": unit, "notes": list(ds.notes),
            "weights": {o: float(w) for o, w in sel.base.weights.items()},
            "context": {k: (v.to_dict() if hasattr(v, "to_dict") else v)
                        for k, v in adapter.context.items()},
            "horizon": "static (each sample predicted from its own inputs)",
            "gates": adapter.gates.as_dict(),
            "heldout": "leave-one-run-out" if ds.fold_kind == "leave-one-run-out"
            else "time blocks with gaps"}
    return DiagnoseResult(model, verdict, effect, cands, base_sum, list(with_), after_sum, rs, msg,
                          list(sel.selected), [s.candidates for s in sel.steps], vb, va, shifts,
                          data, ds, sel, adapter, proposal)


def list_effects(model: str | None = None, effects_files: Sequence[str | Path] = ()) -> list[Effect]:
    reg = builtin_registry()
    for f in effects_files:
        load_effects_file(f, reg)
    models = [model] if model else ["soil", "drawbar", "mcr"]
    out: list[Effect] = []
    for m in models:
        if m not in ("soil", "drawbar", "mcr"):
            raise UsageError(f"--model must be soil, drawbar or mcr, not {m!r}")
        out.extend(reg.for_model(m))
    return out
