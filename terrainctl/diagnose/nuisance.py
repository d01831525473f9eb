"""The robustness gate for a fixed input the adapter can only estimate from the log.

The drawbar form's orthogonal-distance fit weighs the torque noise against the drawbar pull's
by a ratio estimated from the log (drawbar_eiv). Along "K1 down, a smooth function of W and slip
standing in for the torque" the fit's objective is flat in expectation and tilts by the error
of that ratio: one tilt for the whole log, the same in every run, so neither the score test's
HAC covariance nor the fold vote sees it, and a stand-in term passes every gate on a null
(docs/diagnose.md, the drawbar bullet). A two-step (Murphy-Topel) correction would add the
ratio error's share to the score's variance only; refitting at both ends of the ratio's
uncertainty carries it into the held-out gain and the fold vote as well (the adapter's
``nuisance_contexts``: the log's own between-run spread and the estimator's bias band): a term
that stands in for the tilt changes sign of merit across the band, a missing effect passes at
both ends. A candidate passes only if it passes at its least favourable end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from .effects import Effect
from .model import Dataset, ModelAdapter


def _fails_only_folds(c) -> bool:
    """Passes every gate but the fold vote: a looser fold share (re-scoring) could pass it."""
    return c.folds_computed and not c.passes and bool(c.reason) and all(
        f.startswith("better in") for f in c.reason.split("; "))


def robust_passing(adapter: ModelAdapter, ds: Dataset, state, scr, candidates: Sequence[Effect],
                   exact_cv: bool = False) -> list:
    """The candidates of ``scr`` that pass in every nuisance variant of the adapter's context.

    Each variant refits the current model (its effects from the current fit, the same output
    weights) and screens the candidates that passed, or failed only the fold vote, with Holm
    over the whole step's testable family. Their figures per variant go to
    ``Candidate.nuisance``; one that passed at the estimate and fails at a variant says so in
    its reason."""
    from .engine import build_state, screen
    variants = adapter.nuisance_contexts()
    near = [c for c in scr.candidates if c.passes or _fails_only_folds(c)]
    if not variants or not near:
        return [c for c in scr.candidates if c.passes]
    by_name = {e.name: e for e in candidates}
    n_tests = sum(c.test_kind != "not-testable" for c in scr.candidates)
    for label, ctx in variants:
        ds_v = replace(ds, problem=replace(ds.problem, context=ctx))
        ad_v = adapter.bound(ds_v)
        base_v = build_state(ad_v, ds_v, state.comp.effects, state.weights, state.fit.x,
                             exact_cv=exact_cv)
        scr_v = screen(ad_v, ds_v, base_v, [by_name[c.name] for c in near], exact_cv=exact_cv,
                       label=f"screening at {label}", n_tests=n_tests)
        for c, cv in zip(near, scr_v.candidates):
            c.nuisance.append({"variant": label, "p_raw": cv.p_raw, "p_adj": cv.p_adj,
                               "heldout_gain": cv.heldout_gain, "delta_bic": cv.delta_bic,
                               "folds_active": cv.folds_active,
                               "folds_improved_active": cv.folds_improved_active,
                               "passes_gates": cv.passes})
            if c.passes and not cv.passes:
                c.passes = False
                c.reason = f"passes at the estimated noise ratio, not at {label}: {cv.reason}"
    return [c for c in scr.candidates if c.passes]
