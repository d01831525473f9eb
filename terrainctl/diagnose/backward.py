"""Backward step after a term: registry effects that were only proxies for it are dropped.

Forward selection takes the registry first, so an effect that correlates with the missing term
(the multiplicative temperature-torque for an additive temperature offset in the current) passes
the gates before the term is known. Once a term is in, each effect accepted earlier is tested
again as the last one in: the model without it (everything else, the term included) refitted,
then the effect screened on top with the engine's own gates (score test with Holm over the
same family size as when it was accepted, held-out gain by run, fold vote, delta BIC). An
effect that no longer passes is dropped, the one with the smallest held-out gain first, and the
others are tested again without it, until every effect left passes given the rest.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .engine import Candidate, State, build_state, screen
from .model import Composite, Dataset, ModelAdapter


@dataclass
class Dropped:
    name: str
    candidate: Candidate          # the effect screened as the last one in, given the term(s)
    given: list[str]              # the terms it was tested against

    def to_dict(self) -> dict[str, Any]:
        c = self.candidate
        return {"name": self.name, "given": list(self.given), "heldout_gain": c.heldout_gain,
                "p_adj": c.p_adj, "delta_bic": c.delta_bic, "reason": c.reason}


def without(adapter: ModelAdapter, ds: Dataset, state: State, name: str,
            exact_cv: bool = False) -> State:
    """``state``'s model refitted without effect ``name``, started at its own optimum."""
    effects = [e for e in state.comp.effects if e.name != name]
    comp = Composite(adapter.bound(ds), effects)
    return build_state(adapter, ds, effects, state.weights, comp.start(state.params()),
                       exact_cv=exact_cv)


def drop_proxies(adapter: ModelAdapter, ds: Dataset, state: State, droppable: Sequence[str],
                 terms: Sequence[str], n_tests: int | None = None,
                 exact_cv: bool = False) -> tuple[State, list[Dropped]]:
    """Test each of ``droppable`` (effect names in ``state``) as the last effect in; drop the
    failing one with the smallest held-out gain, repeat. Returns the final state and the dropped
    effects with the screen row that dropped them. ``terms`` only names what they were tested
    against in the report."""
    dropped: list[Dropped] = []
    left = [n for n in droppable if n in {e.name for e in state.comp.effects}]
    while left:
        trials = []
        for name in left:
            eff = next(e for e in state.comp.effects if e.name == name)
            reduced = without(adapter, ds, state, name, exact_cv)
            # every candidate cross-validated: the one to drop is chosen by held-out gain
            cand = screen(adapter, ds, reduced, [eff], exact_cv=exact_cv, n_tests=n_tests,
                          folds_for_all=True).candidates[0]
            trials.append((name, cand, reduced))
        failing = [t for t in trials if not t[1].passes]
        if not failing:
            break
        name, cand, reduced = min(failing, key=lambda t: t[1].heldout_gain
                                  if t[1].heldout_gain == t[1].heldout_gain else -1e300)
        dropped.append(Dropped(name, cand, list(terms)))
        state = reduced
        left = [n for n in left if n != name]
    return state, dropped
