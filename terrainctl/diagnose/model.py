"""Model adapters' common shape, the sample table, and the base+effects fit engine."""

from __future__ import annotations

import abc
import copy
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ..errors import NotEnoughDataError
from .effects import Base, Effect
from .gates import DEFAULT_GATES, Gates


@dataclass(frozen=True)
class Param:
    name: str
    initial: float
    lower: float
    upper: float
    unit: str
    scale: float = 0.0   # typical magnitude for the optimizer (0: from the bounds)

    def typical(self) -> float:
        if self.scale > 0:
            return self.scale
        w = self.upper - self.lower
        return max(abs(self.initial), 0.1 * w if math.isfinite(w) else 1.0, 1e-12)


@dataclass(frozen=True)
class Problem:
    """What a model adapter derives from the data it is given, frozen: the free parameters, the
    fixed constants (``context``), the outputs and, when the adapter has its own estimator, the
    output weights and the start. ``ModelAdapter.bound`` gives an adapter working on it."""

    params: tuple[Param, ...]
    context: Mapping[str, Any]
    outputs: tuple[str, ...]
    primary: str
    weights: Mapping[str, float] | None = None
    initial: Mapping[str, float] | None = None


@dataclass
class Dataset:
    """Samples of one model, rows ordered by time within runs.

    frame: one row per sample with the model's inputs, outputs and derived variables, plus
    ``run`` (label) and ``t`` (s). ``folds`` are (train, test) row index pairs for held-out
    figures: leave-one-run-out, or blocks of long runs with gaps dropped around the test block.
    """

    frame: pd.DataFrame
    outputs: tuple[str, ...]
    primary: str
    run_codes: np.ndarray
    folds: list[tuple[np.ndarray, np.ndarray]]
    fold_kind: str                 # "leave-one-run-out" | "blocks"
    fold_labels: list[str]
    notes: list[str] = field(default_factory=list)
    problem: Problem | None = None

    @property
    def n(self) -> int:
        return len(self.frame)

    @property
    def n_runs(self) -> int:
        return int(np.unique(self.run_codes).size)

    def y(self, out: str) -> np.ndarray:
        return self.frame[out].to_numpy(float)


def make_dataset(frame: pd.DataFrame, outputs: Sequence[str], primary: str,
                 min_folds: int = 4, n_blocks: int = 5, gap_s: float | None = None,
                 notes: list[str] | None = None, problem: Problem | None = None) -> Dataset:
    """Build folds: leave-one-run-out with >= min_folds runs, else contiguous time blocks.

    Blocks drop ``gap_s`` seconds on each side of the test block from training (default: 5 % of
    the run) so autocorrelated noise does not leak from neighbours into the held-out score."""
    if len(frame) == 0:
        raise NotEnoughDataError("no samples to diagnose")
    frame = frame.reset_index(drop=True)
    labels = frame["run"].astype(str).to_numpy()
    uniq, first = np.unique(labels, return_index=True)
    order = uniq[np.argsort(first)]
    code_of = {lab: i for i, lab in enumerate(order)}
    codes = np.array([code_of[x] for x in labels])
    notes = list(notes or [])
    folds: list[tuple[np.ndarray, np.ndarray]] = []
    fold_labels: list[str] = []
    if order.size >= min_folds:
        for i, lab in enumerate(order):
            test = np.nonzero(codes == i)[0]
            train = np.nonzero(codes != i)[0]
            folds.append((train, test))
            fold_labels.append(str(lab))
        kind = "leave-one-run-out"
    else:
        t = frame["t"].to_numpy(float)
        block = np.zeros(len(frame), dtype=int)
        for i in range(order.size):
            idx = np.nonzero(codes == i)[0]
            edges = np.linspace(0, idx.size, n_blocks + 1).astype(int)
            for b in range(n_blocks):
                block[idx[edges[b]:edges[b + 1]]] = i * n_blocks + b
        for b in np.unique(block):
            test = np.nonzero(block == b)[0]
            run = codes[test[0]]
            rt = t[codes == run]
            gap = gap_s if gap_s is not None else 0.05 * float(rt.max() - rt.min())
            lo, hi = t[test].min() - gap, t[test].max() + gap
            near = (codes == run) & (t >= lo) & (t <= hi)
            train = np.nonzero(~near)[0]
            if train.size == 0:
                continue
            folds.append((train, test))
            fold_labels.append(f"{order[run]}#block{b % n_blocks + 1}")
        kind = "blocks"
        notes.append(f"only {order.size} run(s): held-out figures use {len(folds)} time blocks "
                     "with gaps, not whole runs")
    return Dataset(frame, tuple(outputs), primary, codes, folds, kind, fold_labels, notes, problem)


class ModelAdapter(abc.ABC):
    """One model the diagnosis can run on. Subclasses set the class attributes and predict()."""

    name: str = ""
    description: str = ""
    outputs: tuple[str, ...] = ()
    primary: str = ""
    params: tuple[Param, ...] = ()
    # Columns a black-box residual model may not use (measured outputs and their sensors:
    # their noise is in the residual, so they would "explain" it).
    not_features: tuple[str, ...] = ()
    columns_doc: dict[str, str] = {}
    context: dict[str, Any] = {}
    gates: Gates = DEFAULT_GATES   # the three gates' thresholds, calibrated per model

    @abc.abstractmethod
    def predict(self, theta: dict[str, float], data: pd.DataFrame) -> dict[str, np.ndarray]:
        """Outputs (name -> array over rows of data) for base parameters theta."""

    @abc.abstractmethod
    def dataset(self, logs: list[Any]) -> Dataset:
        """The model's sample table from loaded runs."""

    def predict_jacobian(self, theta: dict[str, float], data: pd.DataFrame
                         ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]] | None:
        """Outputs and their derivatives {output: (rows, len(params))} w.r.t. the base
        parameters in ``params`` order, for an adapter with an analytic Jacobian; None means
        the engine differentiates by finite differences."""
        return None

    def initial(self, ds: Dataset) -> dict[str, float]:
        """Starting values (the problem's, e.g. its estimator's solution, else the table's)."""
        if ds.problem is not None and ds.problem.initial is not None:
            return dict(ds.problem.initial)
        return {p.name: p.initial for p in self.params}

    def bound(self, ds: Dataset) -> "ModelAdapter":
        """This adapter working on ds's problem: a copy with its parameters, context and outputs
        (``dataset()`` itself changes nothing on the adapter)."""
        prob = ds.problem
        if prob is None or getattr(self, "_problem", None) is prob:
            return self
        new = copy.copy(self)
        new._problem = prob
        new.params, new.context = prob.params, dict(prob.context)
        new.outputs, new.primary = tuple(prob.outputs), prob.primary
        return new


class Composite:
    """Base model plus an ordered list of effects, as one parameter vector."""

    def __init__(self, adapter: ModelAdapter, effects: Sequence[Effect] = ()) -> None:
        self.adapter = adapter
        self.effects = list(effects)
        names, lo, hi, x0, sc, units = [], [], [], [], [], []
        for p in adapter.params:
            names.append(p.name); lo.append(p.lower); hi.append(p.upper)
            x0.append(p.initial); sc.append(p.typical()); units.append(p.unit)
        self.n_base = len(names)
        self.slices: list[slice] = []
        for e in self.effects:
            start = len(names)
            for k, (init, low, up, unit) in e.parameters.items():
                names.append(f"{e.name}.{k}"); lo.append(float(low)); hi.append(float(up))
                x0.append(float(init)); sc.append(e.scale_of(k)); units.append(unit)
            self.slices.append(slice(start, len(names)))
        self.names = names
        self.lower = np.array(lo, float)
        self.upper = np.array(hi, float)
        self.x0 = np.array(x0, float)
        self.scale = np.array(sc, float)
        self.units = units

    def start(self, base_theta: dict[str, float] | None = None,
              known: dict[str, float] | None = None) -> np.ndarray:
        x = self.x0.copy()
        for src in (base_theta or {}), (known or {}):
            for i, n in enumerate(self.names):
                if n in src:
                    x[i] = src[n]
        return np.clip(x, self.lower, self.upper)

    def as_dict(self, x: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, x)}

    def base_theta(self, x: np.ndarray) -> dict[str, float]:
        return {p.name: float(x[i]) for i, p in enumerate(self.adapter.params)}

    def apply_effects(self, x: np.ndarray, data: pd.DataFrame, plain: Mapping[str, np.ndarray],
                      context: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
        """The effects of x applied to the base model's prediction ``plain`` (at x's base
        parameters); ``context`` replaces the adapter's (see stacked_jacobian)."""
        base_theta = self.base_theta(x)
        ctx = self.adapter.context if context is None else context
        pred = dict(plain)
        for e, sl in zip(self.effects, self.slices):
            ep = {k: float(v) for k, v in zip(e.parameters, x[sl])}
            pred = e.apply(ep, data, Base(pred, base_theta, self.adapter.primary, self.adapter.name,
                                         ctx, plain))
        return pred

    def predict(self, x: np.ndarray, data: pd.DataFrame) -> dict[str, np.ndarray]:
        return self.apply_effects(x, data, self.adapter.predict(self.base_theta(x), data))

    def stacked(self, x: np.ndarray, data: pd.DataFrame, weights: dict[str, float]) -> np.ndarray:
        return self._stack(self.predict(x, data), weights)

    def _stack(self, pred: Mapping[str, np.ndarray], weights: Mapping[str, float]) -> np.ndarray:
        return np.concatenate([pred[o] * weights[o] for o in self.adapter.outputs])

    def stacked_jacobian(self, x: np.ndarray, data: pd.DataFrame, weights: dict[str, float],
                         steps: np.ndarray, cols: Sequence[int]) -> tuple[np.ndarray, np.ndarray] | None:
        """(stacked prediction, its columns d/dx_c for c in cols) from the adapter's analytic
        base Jacobian, or None when it has none.

        The base model is evaluated once. A base column with effects attached is the effects'
        change when the base outputs move along their analytic derivative and the base
        parameter by its step (effects may use both); an effect column is a finite difference
        of the effects alone on the unchanged base prediction (the base does not depend on
        effect parameters). Steps that would pass the upper bound go backwards."""
        got = self.adapter.predict_jacobian(self.base_theta(x), data)
        if got is None:
            return None
        plain, J = got
        f0 = self._stack(self.apply_effects(x, data, plain), weights)
        out = np.empty((f0.size, len(cols)))
        # Effects that re-run the base physics (grouser, rate-shear) see, in a base column,
        # this request to linearise it (LINEARIZE_KEY): one analytic Jacobian of the modified
        # model per effect and call instead of a load balance per column.
        lin: dict[str, Any] = {"theta": self.base_theta(x), "name": None, "h": 0.0, "memo": {}}
        ctx = {**self.adapter.context, LINEARIZE_KEY: lin}
        names = [p.name for p in self.adapter.params]
        for j, c in enumerate(cols):
            if c < self.n_base and not self.effects:
                out[:, j] = np.concatenate([J[o][:, c] * weights[o] for o in self.adapter.outputs])
                continue
            xp = x.copy()
            xp[c] = x[c] + steps[c] if x[c] + steps[c] <= self.upper[c] else x[c] - steps[c]
            h = xp[c] - x[c]
            if c < self.n_base:
                moved = {o: plain[o] + h * J[o][:, c] for o in plain}
                lin["name"], lin["h"] = names[c], h
                pred = self.apply_effects(xp, data, moved, context=ctx)
            else:
                pred = self.apply_effects(xp, data, plain)
            out[:, j] = (self._stack(pred, weights) - f0) / h
        return f0, out


@dataclass
class FitResult:
    x: np.ndarray
    names: list[str]
    rss: float                 # weighted, stacked
    n_obs: int                 # stacked residual count
    jac: np.ndarray            # d(weighted residual)/dx at x, stacked (n_obs, p)
    success: bool
    at_bound: list[str]

    def params(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, self.x)}


def stack_targets(ds: Dataset, idx: np.ndarray, weights: dict[str, float]) -> np.ndarray:
    return np.concatenate([ds.frame[o].to_numpy(float)[idx] * weights[o] for o in ds.outputs])


FD_STEP = 1e-6      # forward-difference step in scaled parameters (typical magnitude 1)
# Context key of Composite.stacked_jacobian's request to an adapter's physics re-run by an
# effect: {"theta": base parameters at the expansion point, "name": the base parameter moved,
# "h": its step, "memo": per-call cache}; see adapters.soil_forces.
LINEARIZE_KEY = "_linearize"
# Relative RSS / step tolerance of the fits. 1e-6 of an RSS of ~3e4 (10 000 samples x 3
# outputs in noise units) is 0.03, far below every gate (delta BIC -10, held-out gain 2.5 %);
# scipy's 1e-8 spent up to 30 more evaluations (each a load balance) creeping along the
# c-phi-bulldozing valley. The estimator (fit --model soil) stops at the same 1e-6.
FIT_TOL = 1e-6


def fit(comp: Composite, ds: Dataset, idx: np.ndarray, weights: dict[str, float],
        x0: np.ndarray | None = None, max_nfev: int = 200) -> FitResult:
    """Bounded least squares of the weighted stacked residual over rows idx."""
    data = ds.frame.iloc[idx]
    y = stack_targets(ds, idx, weights)
    x0 = comp.start() if x0 is None else np.clip(np.asarray(x0, float), comp.lower, comp.upper)
    scale = comp.scale

    last: dict[str, np.ndarray] = {}

    def fun(u: np.ndarray) -> np.ndarray:
        r = comp.stacked(u * scale, data, weights) - y
        r = np.where(np.isfinite(r), r, 1e6)
        last["u"], last["r"] = u.copy(), r
        return r

    lb, ub = comp.lower / scale, comp.upper / scale

    def jac(u: np.ndarray) -> np.ndarray:
        # Forward differences with absolute steps in the scaled variables. least_squares'
        # diff_step is relative to |u|: at an effect's null on its bound (u ~ 1e-10 once made
        # strictly feasible) the step is ~1e-16 and the column rounding noise, of random sign;
        # with a sign into the bound the fit stopped at once. Steps go to the feasible side.
        steps = FD_STEP * np.maximum(1.0, np.abs(u))
        got = comp.stacked_jacobian(u * scale, data, weights, steps * scale, range(u.size))
        if got is not None:
            return got[1] * scale[None, :]
        f0 = last["r"] if "u" in last and np.array_equal(last["u"], u) else fun(u)
        return forward_differences(fun, u, f0, ub, steps, range(u.size))

    u0 = np.clip(x0 / scale, lb, ub)
    sol = least_squares(fun, u0, jac=jac, bounds=(lb, ub), method="trf", x_scale=1.0,
                        max_nfev=max_nfev, ftol=FIT_TOL, xtol=FIT_TOL)
    x = sol.x * scale
    jac_x = sol.jac / scale[None, :]
    r = sol.fun
    span = comp.upper - comp.lower
    at_bound = [n for n, v, lo, hi, w in zip(comp.names, x, comp.lower, comp.upper, span)
                if np.isfinite(w) and (abs(v - lo) < 1e-6 * w or abs(v - hi) < 1e-6 * w)]
    return FitResult(x, list(comp.names), float(r @ r), int(r.size), np.asarray(jac_x),
                     bool(sol.success), at_bound)


def residual_vector(comp: Composite, x: np.ndarray, ds: Dataset, idx: np.ndarray,
                    weights: dict[str, float]) -> np.ndarray:
    return stack_targets(ds, idx, weights) - comp.stacked(x, ds.frame.iloc[idx], weights)


def forward_differences(f: Any, x: np.ndarray, f0: np.ndarray, upper: np.ndarray,
                        steps: np.ndarray, cols: Sequence[int]) -> np.ndarray:
    """Columns (f(x + h e_c) - f0) / h for c in cols; a step that would pass ``upper`` goes
    backwards instead (into the feasible side, also for a null sitting on its lower bound)."""
    out = np.empty((f0.size, len(cols)))
    for j, c in enumerate(cols):
        xp = x.copy()
        xp[c] = x[c] + steps[c] if x[c] + steps[c] <= upper[c] else x[c] - steps[c]
        out[:, j] = (f(xp) - f0) / (xp[c] - x[c])
    return out


def jacobian_fd(comp: Composite, x: np.ndarray, ds: Dataset, idx: np.ndarray,
                weights: dict[str, float], cols: Sequence[int]) -> np.ndarray:
    """d(weighted prediction)/dx for the given parameter columns (forward differences into the
    feasible side, so an effect whose null sits on a bound is differentiated inside)."""
    data = ds.frame.iloc[idx]
    got = comp.stacked_jacobian(x, data, weights, 1e-4 * comp.scale, cols)
    if got is not None:
        return got[1]

    def f(xx: np.ndarray) -> np.ndarray:
        return comp.stacked(xx, data, weights)

    return forward_differences(f, x, f(x), comp.upper, 1e-4 * comp.scale, cols)
