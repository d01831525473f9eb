"""Fit, compare, screen, select: the diagnosis loop on one model adapter and its dataset.

Held-out figures are by whole run (or by time block with gaps for long single runs). Fold fits
are one bounded Gauss-Newton step from the full-data optimum (exact for the linearized problem,
with the held-out prediction evaluated on the nonlinear model), which makes leave-one-run-out
affordable for every candidate; ``exact_cv=True`` refits each fold in full instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as sps
from scipy.optimize import lsq_linear

from ..threads import single_thread
from .effects import Effect
from .model import (
    Composite,
    Dataset,
    FitResult,
    ModelAdapter,
    fit,
    jacobian_fd,
    stack_targets,
)
from .stats import (
    andrews_bandwidth,
    hac_meat,
    holm,
    run_jackknife,
    score_test,
)

# The gates' thresholds are the adapter's (``ModelAdapter.gates``, diagnose/gates.py).
ACTIVE_RMS = 0.25        # a fold 'sees' an effect whose term moves it by 0.25 noise sd (RMS)
CANDIDATE_NFEV = 60      # candidates start one Gauss-Newton step from their optimum
# UNTESTED: a candidate with raw score-test p >= alpha fails gate 1 whatever follows (Holm only
# raises p), so screen neither fits nor cross-validates it (empty params, NaN gain and delta BIC,
# folds_computed False), as the term proposal does: 0.5 s CPU each on benchmarks/diagnose.py.


# ------------------------------------------------------------------------------ metrics

@dataclass
class Metrics:
    fit_percent: float
    rmse: float
    bias: float
    heldout_fit_percent: float
    heldout_rmse: float
    heldout_bias: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    den = float(np.linalg.norm(y - y.mean()))
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / den)) if den > 0 else float("nan")


def metrics(y: np.ndarray, yhat: np.ndarray, y_cv: np.ndarray) -> Metrics:
    ok = np.isfinite(y_cv)
    return Metrics(fit_percent(y, yhat), float(np.sqrt(np.mean((y - yhat) ** 2))),
                   float(np.mean(yhat - y)),
                   fit_percent(y[ok], y_cv[ok]) if ok.any() else float("nan"),
                   float(np.sqrt(np.mean((y[ok] - y_cv[ok]) ** 2))) if ok.any() else float("nan"),
                   float(np.mean(y_cv[ok] - y[ok])) if ok.any() else float("nan"))


# ------------------------------------------------------------------------------ fitted state

@dataclass
class CV:
    sse: np.ndarray                 # weighted stacked SSE per fold
    pred: dict[str, np.ndarray]     # held-out predictions per output (physical units)
    refits: int = 0                 # folds whose one-step update was not trusted and refitted
    x: list[np.ndarray] = field(default_factory=list)   # each fold's parameter vector


@dataclass
class State:
    comp: Composite
    fit: FitResult
    weights: dict[str, float]
    pred: dict[str, np.ndarray]
    resid: np.ndarray               # weighted stacked (measured - model)
    cv: CV
    cov: np.ndarray                 # HAC sandwich covariance of the parameters
    metrics: dict[str, Metrics]     # per output
    cov_run: np.ndarray | None = None   # delete-one-run jackknife (CR3), leave-one-run-out only

    @property
    def names(self) -> list[str]:
        return self.comp.names

    def params(self) -> dict[str, float]:
        return self.fit.params()

    def stderr(self) -> dict[str, float]:
        d = np.sqrt(np.clip(np.diag(self.cov), 0, None))
        return {n: float(s) for n, s in zip(self.names, d)}

    def ci(self, level: float = 0.95) -> dict[str, tuple[float, float]]:
        """Each parameter's interval: from the run jackknife with a t reference on (runs - 1)
        degrees of freedom when there is one, else from the HAC covariance (normal); see
        run_jackknife."""
        p = self.params()
        if self.cov_run is not None:
            se = np.sqrt(np.clip(np.diag(self.cov_run), 0, None))
            q = float(sps.t.ppf(0.5 + level / 2, len(self.cv.x) - 1))
        else:
            se = np.sqrt(np.clip(np.diag(self.cov), 0, None))
            q = float(sps.norm.ppf(0.5 + level / 2))
        return {n: (p[n] - q * float(s), p[n] + q * float(s)) for n, s in zip(self.names, se)}

    def effect_params(self, effect: Effect) -> dict[str, float]:
        p = self.params()
        return {k: p[f"{effect.name}.{k}"] for k in effect.parameters}


def output_weights(adapter: ModelAdapter, ds: Dataset, effects: Sequence[Effect] = (),
                   x0: dict[str, float] | None = None) -> tuple[dict[str, float], FitResult]:
    """Weights 1/RMS per output from a first fit, so each output counts by its own noise; an
    adapter with its own estimator (soil: fit --model soil) gives that estimator's weights."""
    adapter = adapter.bound(ds)
    comp = Composite(adapter, effects)
    allrows = np.arange(ds.n)
    if ds.problem is not None and ds.problem.weights is not None:
        w = {o: float(ds.problem.weights[o]) for o in ds.outputs}
        start = comp.start(x0 if x0 is not None else adapter.initial(ds))
        return w, fit(comp, ds, allrows, w, start)
    w = {}
    for o in ds.outputs:
        y = ds.y(o)
        s = float(np.std(np.diff(y))) / math.sqrt(2) if y.size > 2 else float(np.std(y))
        w[o] = 1.0 / max(s, float(np.std(y)) * 1e-3, 1e-12)
    res = fit(comp, ds, allrows, w, comp.start(x0 if x0 is not None else adapter.initial(ds)))
    pred = comp.predict(res.x, ds.frame)
    w = {o: 1.0 / max(float(np.sqrt(np.mean((ds.y(o) - pred[o]) ** 2))), 1e-12) for o in ds.outputs}
    return w, res


def build_state(adapter: ModelAdapter, ds: Dataset, effects: Sequence[Effect],
                weights: dict[str, float], x0: np.ndarray | None = None,
                exact_cv: bool = False, max_nfev: int = 200) -> State:
    adapter = adapter.bound(ds)
    comp = Composite(adapter, effects)
    allrows = np.arange(ds.n)
    if x0 is None:
        x0 = comp.start(adapter.initial(ds))
    res = fit(comp, ds, allrows, weights, x0, max_nfev=max_nfev)
    pred = comp.predict(res.x, ds.frame)
    y = stack_targets(ds, allrows, weights)
    r = y - np.concatenate([pred[o] * weights[o] for o in ds.outputs])
    cv = cross_validate(comp, res, ds, weights, exact=exact_cv)
    cov = sandwich(res.jac, r, len(ds.outputs), ds.run_codes, comp.scale)
    mets = {o: metrics(ds.y(o), pred[o], cv.pred[o]) for o in ds.outputs}
    cov_run = run_jackknife(res.x, cv.x) if ds.fold_kind == "leave-one-run-out" else None
    return State(comp, res, weights, pred, r, cv, cov, mets, cov_run)


def _stack_rows(idx: np.ndarray, n: int, n_out: int) -> np.ndarray:
    return np.concatenate([idx + k * n for k in range(n_out)])


# A one-step fold update is trusted when the training RSS falls by at least this share of what
# its linearisation predicts (a trust-region ratio); otherwise the fold is refitted in full. On
# BorealTC sandy loam the one step scored speed-dependence -568 % where the refit gives +55 %:
# its exponent trades off with i_max, and the linear step overshot far outside the valley.
TRUST_RATIO = 0.5


def cross_validate(comp: Composite, res: FitResult, ds: Dataset, weights: dict[str, float],
                   exact: bool = False) -> CV:
    n, n_out = ds.n, len(ds.outputs)
    allrows = np.arange(n)
    y = stack_targets(ds, allrows, weights)
    f = comp.stacked(res.x, ds.frame, weights)
    r = y - f
    Js = res.jac * comp.scale[None, :]
    lb = (comp.lower - res.x) / comp.scale
    ub = (comp.upper - res.x) / comp.scale
    sse = np.zeros(len(ds.folds))
    pred = {o: np.full(n, np.nan) for o in ds.outputs}
    refits = 0
    xs: list[np.ndarray] = []
    for k, (train, test) in enumerate(ds.folds):
        xk = fit(comp, ds, train, weights, res.x).x if exact else None
        if xk is None:
            rows = _stack_rows(train, n, n_out)
            # Same bounded least squares on the QR-reduced p x p system (much cheaper).
            Q, Rm = np.linalg.qr(Js[rows])
            sol = lsq_linear(Rm, Q.T @ r[rows], bounds=(np.minimum(lb, 0), np.maximum(ub, 0)),
                             method="bvls", max_iter=200)
            xk = np.clip(res.x + sol.x * comp.scale, comp.lower, comp.upper)
            if not _step_trusted(comp, ds, train, weights, r[rows], Js[rows], sol.x, xk):
                xk = fit(comp, ds, train, weights, res.x).x
                refits += 1
        xs.append(xk)
        pk = comp.predict(xk, ds.frame.iloc[test])
        e = np.concatenate([(ds.y(o)[test] - pk[o]) * weights[o] for o in ds.outputs])
        sse[k] = float(e @ e)
        for o in ds.outputs:
            pred[o][test] = pk[o]
    return CV(sse, pred, refits, xs)


def _step_trusted(comp: Composite, ds: Dataset, train: np.ndarray, weights: dict[str, float],
                  r0: np.ndarray, J: np.ndarray, step: np.ndarray, xk: np.ndarray) -> bool:
    """Does the nonlinear training RSS at the one-step update fall by at least TRUST_RATIO of
    the decrease its linearisation predicts?"""
    rss0 = float(r0 @ r0)
    lin = r0 - J @ step
    predicted = rss0 - float(lin @ lin)
    if predicted <= 1e-9 * max(rss0, 1e-300):
        return True          # no move: nothing to distrust
    rk = stack_targets(ds, train, weights) - comp.stacked(xk, ds.frame.iloc[train], weights)
    actual = rss0 - float(rk @ rk) if np.all(np.isfinite(rk)) else -np.inf
    return actual >= TRUST_RATIO * predicted


def sandwich(jac: np.ndarray, r: np.ndarray, n_out: int, runs: np.ndarray,
             scale: np.ndarray) -> np.ndarray:
    """HAC sandwich covariance (J'J)^-1 M (J'J)^-1 with per-sample scores summed over outputs."""
    Js = jac * scale[None, :]
    n = r.size // n_out
    A = Js.T @ Js
    U = (Js * r[:, None]).reshape(n_out, n, -1).sum(axis=0)
    L = andrews_bandwidth(r.reshape(n_out, n).sum(axis=0), runs)
    M = hac_meat(U, runs, L)
    Ainv = np.linalg.pinv(A, rcond=1e-12)
    C = Ainv @ M @ Ainv
    return C * np.outer(scale, scale)


# ------------------------------------------------------------------------------ screening

@dataclass
class Candidate:
    name: str
    heldout_gain: float
    p_raw: float
    p_adj: float
    delta_bic: float
    folds_improved: int
    n_folds: int
    accepted: bool
    params: dict[str, float]
    test_kind: str
    heldout_rmse_change: float
    passes: bool = False
    reason: str = ""
    rmse_change_by_output: dict[str, float] = field(default_factory=dict)
    folds_active: int = 0
    folds_improved_active: int = 0
    p_boot: float | None = None
    t_stat: float = float("nan")
    folds_computed: bool = True     # False: raw p >= alpha, neither fitted nor cross-validated
    nuisance: list[dict] = field(default_factory=list)   # gate figures per nuisance variant

    def to_dict(self) -> dict:
        d = {"name": self.name, "heldout_gain": self.heldout_gain, "p_adj": self.p_adj,
             "delta_bic": self.delta_bic, "folds_improved": self.folds_improved,
             "accepted": self.accepted, "params": self.params, "p_raw": self.p_raw,
             "n_folds": self.n_folds, "test": self.test_kind,
             "heldout_rmse_change": self.heldout_rmse_change,
             "heldout_rmse_change_by_output": self.rmse_change_by_output,
             "folds_active": self.folds_active,
             "folds_improved_active": self.folds_improved_active, "passes_gates": self.passes,
             "reason": self.reason, "folds_computed": self.folds_computed}
        if self.p_boot is not None:
            d["p_boot"] = self.p_boot
        if self.nuisance:
            d["nuisance"] = self.nuisance
        return d


@dataclass
class Screen:
    candidates: list[Candidate]
    states: dict[str, State] = field(default_factory=dict)
    G: dict[str, np.ndarray] = field(default_factory=dict)   # null-derivative columns


def missing_variables(effect: Effect, ds: Dataset) -> list[str]:
    return [v for v in effect.variables if v not in ds.frame.columns
            or not np.isfinite(ds.frame[v].to_numpy(float)).all()]


def null_start(state: State, comp1: Composite) -> np.ndarray:
    """The current optimum, extended by the new effects' null values."""
    return np.concatenate([state.fit.x, comp1.x0[state.comp.x0.size:]])


def gauss_newton_start(state: State, comp1: Composite, G: np.ndarray,
                       ds: Dataset | None = None) -> np.ndarray:
    """Start for the fit of state's model plus new effects: one bounded Gauss-Newton step on
    [J, G] (G: the new columns at their null) from state's optimum, the score test's own
    linearisation. The null puts a scale-like term on its bound, where the first steps of the
    bounded fit are confined by the bound scaling; this start is inside, in the joint direction
    of base parameters and term, and an unbounded step clipped to the bounds would not be.

    With ``ds`` the step is damped: the best of the full step, 1/2, 1/4, 1/10 and the null by
    the weighted residual. A parameter the model holds nonlinearly (the soil modulus K, the
    exponent n) can be thrown onto a bound by the full linear step, where the fit then stays
    in a far worse minimum (measured: K 2.9e6 -> 1e4, RSS 1e9 against 1.7e3 from the null)."""
    x_null = null_start(state, comp1)
    A = np.hstack([state.fit.jac, G]) * comp1.scale[None, :]
    lb = np.minimum((comp1.lower - x_null) / comp1.scale, 0.0)
    ub = np.maximum((comp1.upper - x_null) / comp1.scale, 0.0)
    Q, R = np.linalg.qr(A)
    sol = lsq_linear(R, Q.T @ state.resid, bounds=(lb, ub), method="bvls", max_iter=200)
    full = np.clip(x_null + sol.x * comp1.scale, comp1.lower, comp1.upper)
    if ds is None:
        return full
    allrows = np.arange(ds.n)
    y = stack_targets(ds, allrows, state.weights)
    best, best_rss = full, float("inf")
    for a in (1.0, 0.5, 0.25, 0.1, 0.0):
        x = np.clip(x_null + a * (full - x_null), comp1.lower, comp1.upper)
        r = y - comp1.stacked(x, ds.frame, state.weights)
        rss = float(r @ r) if np.all(np.isfinite(r)) else float("inf")
        if rss < best_rss:
            best, best_rss = x, rss
    return best


def screen(adapter: ModelAdapter, ds: Dataset, state: State, candidates: Sequence[Effect],
           exact_cv: bool = False, progress: Callable[[str], None] | None = None,
           label: str = "screening", n_tests: int | None = None,
           folds_for_all: bool = False) -> Screen:
    """Score test on [J, g] (HAC/cluster) + Holm, held-out gain by fold, delta BIC.

    n_tests: size of the family Holm corrects for when ``candidates`` are the smallest-p
    members of a larger one (term proposal screens the best few of its library).
    folds_for_all: fit and cross-validate also the candidates with raw p >= alpha (UNTESTED).

    Long because each candidate runs one fixed sequence (score test, refit from the
    Gauss-Newton start, held-out gain, the folds where it acts) whose intermediate arrays all
    feed its row, and the gates are one pass over the rows after Holm's correction."""
    adapter = adapter.bound(ds)
    gates = adapter.gates
    n_out = len(ds.outputs)
    allrows = np.arange(ds.n)
    out: list[Candidate] = []
    states: dict[str, State] = {}
    Gs: dict[str, np.ndarray] = {}
    K = len(ds.folds)
    base_primary_cv = state.metrics[ds.primary].heldout_rmse
    for k_eff, eff in enumerate(candidates):
        if progress is not None:
            progress(f"{label} {k_eff + 1} of {len(candidates)}: {eff.name}")
        miss = missing_variables(eff, ds)
        if miss:
            out.append(Candidate(eff.name, float("nan"), float("nan"), float("nan"), float("nan"), 0,
                                 K, False, {}, "not-testable", float("nan"),
                                 reason=f"needs channel(s) {', '.join(miss)}"))
            continue
        comp1 = Composite(adapter, state.comp.effects + [eff])
        x_null = null_start(state, comp1)
        cols = list(range(state.comp.x0.size, comp1.x0.size))
        G = jacobian_fd(comp1, x_null, ds, allrows, state.weights, cols)
        Gs[eff.name] = G
        Js = state.fit.jac * state.comp.scale[None, :]
        st = score_test(state.resid, Js, G * comp1.scale[cols][None, :], n_out, ds.run_codes)
        if st.kind == "not-testable":
            reason = ("constant within runs and too few runs vary in it" if st.df
                      else "indistinguishable from the base model's own parameters")
            out.append(Candidate(eff.name, float("nan"), float("nan"), float("nan"), float("nan"), 0,
                                 K, False, {}, "not-testable", float("nan"), reason=reason))
            continue
        if not folds_for_all and not (st.p < gates.alpha):     # UNTESTED
            out.append(Candidate(eff.name, float("nan"), st.p, float("nan"), float("nan"), 0, K,
                                 False, {}, st.kind, float("nan"), t_stat=st.t, folds_computed=False))
            continue
        x_start = gauss_newton_start(state, comp1, G, ds)
        s1 = build_state(adapter, ds, comp1.effects, state.weights, x_start, exact_cv=exact_cv,
                         max_nfev=CANDIDATE_NFEV)
        states[eff.name] = s1
        n_obs = state.resid.size
        k_new = len(cols)
        dbic = float(n_obs * math.log(max(s1.fit.rss, 1e-300) / max(state.fit.rss, 1e-300))
                     + k_new * math.log(n_obs))
        gain = float(1.0 - s1.cv.sse.sum() / max(state.cv.sse.sum(), 1e-300))
        improved_mask = s1.cv.sse < state.cv.sse
        improved = int(np.sum(improved_mask))
        # A fold where the fitted term hardly changes the prediction (a cold run for a
        # temperature effect) can neither confirm nor refute it: only active folds vote.
        x_off = s1.fit.x.copy()
        x_off[cols] = comp1.x0[cols]
        p_off = comp1.predict(x_off, ds.frame)
        # Per sample, the change over all outputs (in noise units): averaging over the stacked
        # outputs diluted a term acting on one output of three by sqrt(3) (dynamics inertia
        # 0.1 kg m^2 moved T by 0.43 noise sd and counted in no fold).
        dpred2 = sum(((s1.pred[o] - p_off[o]) * state.weights[o]) ** 2 for o in ds.outputs)
        active = np.array([float(np.sqrt(np.mean(dpred2[te]))) > ACTIVE_RMS for _tr, te in ds.folds])
        rmse_change = float(s1.metrics[ds.primary].heldout_rmse / base_primary_cv - 1.0) \
            if base_primary_cv > 0 else float("nan")
        by_out = {o: float(s1.metrics[o].heldout_rmse / state.metrics[o].heldout_rmse - 1.0)
                  for o in ds.outputs if state.metrics[o].heldout_rmse > 0}
        out.append(Candidate(eff.name, gain, st.p, float("nan"), dbic, improved, K, False,
                             s1.effect_params(eff), st.kind, rmse_change, t_stat=st.t,
                             rmse_change_by_output=by_out, folds_active=int(active.sum()),
                             folds_improved_active=int(np.sum(improved_mask & active))))
    padj = holm([c.p_raw for c in out], m=n_tests)
    for c, p in zip(out, padj):
        c.p_adj = float(p)
        if c.test_kind == "not-testable":
            continue
        if not c.folds_computed:
            c.reason = (f"score test p_adj {p:.3g} >= {gates.alpha:g}; not fitted, folds not "
                        f"computed (score test p {c.p_raw:.3g} >= {gates.alpha:g})")
            continue
        fails = gates.failures(p, c.heldout_gain, c.folds_active, c.folds_improved_active,
                               c.delta_bic)
        c.passes = not fails
        c.reason = "passes all three gates" if c.passes else "; ".join(fails)
    return Screen(out, states, Gs)


# ------------------------------------------------------------------------------ selection

@dataclass
class Selection:
    base: State                     # base model (plus forced --with effects in `forced`)
    forced: State | None            # base + --with effects, when any
    steps: list[Screen]             # screening of the candidates at each step
    selected: list[str]             # effects accepted by forward selection, in order
    final: State                    # the model after forced + selected effects


def forward_select(adapter: ModelAdapter, ds: Dataset, registry_effects: Sequence[Effect],
                   forced: Sequence[Effect] = (), max_steps: int = 3,
                   exact_cv: bool = False,
                   progress: Callable[[str], None] | None = None) -> Selection:
    # One BLAS thread: the soil screen of benchmarks/diagnose.py took 10.9 s CPU and 48 s wall
    # instead of 4.2 s and 21 s (2 cores shared with other jobs).
    with single_thread():
        return _forward_select(adapter, ds, registry_effects, forced, max_steps, exact_cv, progress)


def _forward_select(adapter: ModelAdapter, ds: Dataset, registry_effects: Sequence[Effect],
                    forced: Sequence[Effect], max_steps: int, exact_cv: bool,
                    progress: Callable[[str], None] | None = None) -> Selection:
    adapter = adapter.bound(ds)
    if progress is not None:
        progress(f"baseline fit on {ds.n} samples")
    weights, first = output_weights(adapter, ds)
    base = build_state(adapter, ds, [], weights, first.x, exact_cv=exact_cv)
    current = base
    forced_state = None
    if forced:
        comp = Composite(adapter, list(forced))
        G = jacobian_fd(comp, null_start(base, comp), ds, np.arange(ds.n), weights,
                        list(range(base.comp.x0.size, comp.x0.size)))
        forced_state = build_state(adapter, ds, list(forced), weights,
                                   gauss_newton_start(base, comp, G, ds), exact_cv=exact_cv)
        current = forced_state
    taken = {e.name for e in forced}
    steps: list[Screen] = []
    selected: list[str] = []
    for _ in range(max_steps):
        remaining = [e for e in registry_effects if e.name not in taken]
        if not remaining:
            break
        scr = screen(adapter, ds, current, remaining, exact_cv=exact_cv, progress=progress,
                     label="screening" if not steps else "re-screening")
        steps.append(scr)
        passing = [c for c in scr.candidates if c.passes]
        if getattr(adapter, "nuisance_contexts", None) is not None:
            from .nuisance import robust_passing  # inputs the adapter can only estimate
            passing = robust_passing(adapter, ds, current, scr, remaining, exact_cv)
        if not passing:
            break
        best = max(passing, key=lambda c: c.heldout_gain)
        best.accepted = True
        selected.append(best.name)
        taken.add(best.name)
        current = scr.states[best.name]
    return Selection(base, forced_state, steps, selected, current)
