"""Leave-one-run-out searches of the tunables of every method (``train --tune``) and the nested
evaluation of a tuned method (``train --tune --cv``): no choice that scores a run ever saw it.

- svm: segment length, C and smoothing P (SVM_GRID; SVM_STATS_CHOICE also whether the
  ``--stats-channels`` statistics are kept);
- vibration: band, spacing, p and threshold, with a confidence-first objective;
- tic: travel per segment and P; mcr: P; logistic: segment, C and P (GRIDS);
- ensemble: segment and P, by the one-SE rule on held-out log-probabilities (one_se_choice);
  the others by accuracy over the held-out segments.

With fewer than three runs a search holds out terrain stretches instead of runs (cv_units).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import NotEnoughDataError, UsageError
from ..log import Log
from ..vibration.features import logpsd_from_psd
from .evaluate import Evaluation, evaluate
from .features import SegmentFeatures
from .pipeline import (
    TrainOptions,
    _loro_folds,
    _score_held,
    _stack,
    collect_features,
    features_for,
    fit_model,
)

# Fixed before looking at any score: C a decade either side of the default, segment lengths over
# the 2-5 s range, and the smoothing from off to "a terrain lasts ~50 segments".
# "stats": (True, False) makes a search with --stats-channels also score the log-PSDs alone.
# Off by default: measured nested on BorealTC it lowered the honest score (docs/classify.md).
# "run" (one terrain per run, the limit P -> 1) was added in the third pass, after LORO scores on
# BorealTC had been seen; its honest value is the nested score (docs/classify.md). With
# --speed-correction, "speed_correction": (True, False) scores each candidate with and without it.
SVM_GRID: dict[str, tuple] = {"segment_s": (2.0, 3.0, 5.0), "svm_c": (1.0, 10.0, 100.0),
                              "smooth": (None, 0.8, 0.9, 0.95, 0.98, "run"), "stats": (True,),
                              "speed_correction": (True, False)}
SVM_STATS_CHOICE: dict[str, tuple] = {**SVM_GRID, "stats": (True, False)}

# Search objectives (a grid's "objective"; accuracy when absent), see one_se_choice.
ACCURACY, ONE_SE = "accuracy", "one-se"
LOG_FLOOR = 1e-3  # as the smoothing's emission floor: one confident miss costs at most log(1000)
ONE_SE_TEXT = ("one-standard-error rule on the held-out log-probability of the true terrain "
               "(leave-one-run-out on the training runs): the simplest feature setting within one SE "
               "over held-out runs of the best, then its candidate of highest class-balanced log-probability")


def svm_features_by_segment(logs: Sequence[Log], opts: TrainOptions,
                            grid: dict[str, tuple] | None = None) -> dict[float, list[SegmentFeatures]]:
    """Features of every run at each candidate segment length (per run, so no run sees another)."""
    grid = grid or SVM_GRID
    out = {}
    for seg in grid["segment_s"]:
        try:
            out[float(seg)] = features_for(logs, replace(opts, segment_s=float(seg)))
        except NotEnoughDataError:
            continue
    if not out:
        raise NotEnoughDataError("no run holds a full segment of any candidate length")
    return out


def tune_svm(by_segment: dict[float, Sequence[SegmentFeatures]], opts: TrainOptions,
             grid: dict[str, tuple] | None = None) -> tuple[TrainOptions, dict]:
    """Leave-one-run-out search, on the runs given only, over segment length, C, smoothing P
    and (with ``--stats-channels``) the statistics kept or dropped; objective: accuracy over
    the held-out segments (strictly better wins, so ties keep the earlier, shorter-segment /
    smaller-C / weaker-smoothing / with-statistics candidate)."""
    grid = grid or SVM_GRID
    refits = [{"svm_c": float(c)} for c in grid["svm_c"]]
    stats = [True] if not opts.stats_channels else [bool(v) for v in grid.get("stats", (True,))]
    speed = [False] if not opts.speed_correction else [bool(v) for v in grid.get("speed_correction", (True,))]
    best, results = None, []
    for keep, corr in itertools.product(stats, speed):
        feats = {k: [variant_features(f, opts, keep, corr) for f in v] for k, v in by_segment.items()}
        o = replace(opts, stats_channels=opts.stats_channels if keep else (), speed_correction=corr)
        try:
            tuned, search = search_refit_and_smoothing(feats, o, "segment_s", refits, grid["smooth"], {"svm_c": "C"})
        except NotEnoughDataError:
            continue
        if opts.stats_channels:
            search["best"]["stats_channels"] = ",".join(tuned.stats_channels) or "none"
        if opts.speed_correction:
            search["best"]["speed_correction"] = corr
        results.append(search["n_candidates"])
        if best is None or search["best"]["accuracy"] > best[1]["best"]["accuracy"] + 1e-12:
            best = (tuned, search)
    if best is None:
        raise NotEnoughDataError("tuning needs runs (or terrain stretches) of at least two terrains")
    best[1]["n_candidates"] = int(sum(results))
    return best


def variant_features(f: SegmentFeatures, opts: TrainOptions, keep_stats: bool, speed_correction: bool) -> SegmentFeatures:
    """A run's features (extracted with ``opts``) for a candidate that may drop the statistics
    and the speed covariate (the last column, see psd_matrix)."""
    if opts.speed_correction and not speed_correction:
        fr, p, extra = f.raw
        f = replace(f, X=f.X[:, :-1], raw=(fr, p, extra[:, :-1]))
    return f if keep_stats else without_stats(f, opts)


def without_stats(f: SegmentFeatures, opts: TrainOptions) -> SegmentFeatures:
    """A vibration/svm run's features without the ``stats_channels`` mean/std columns (they sit
    between the spectra and the motion features, see psd_matrix)."""
    n = 2 * len(opts.stats_channels)
    if n == 0:
        return f
    fr, p, extra = f.raw
    start = f.X.shape[1] - extra.shape[1]
    keep = np.r_[0:start, start + n:f.X.shape[1]]
    return replace(f, X=f.X[:, keep], raw=(fr, p, extra[:, n:]))


def search_refit_and_smoothing(by_key: dict[float, Sequence[SegmentFeatures]], opts: TrainOptions, key: str,
                               refits: Sequence[dict], smooths: Sequence, names: dict[str, str] | None = None,
                               objective: str = ACCURACY) -> tuple[TrainOptions, dict]:
    """The search every method but vibration uses: for each feature setting ``key`` (a key of
    ``by_key``, simplest first) and estimator setting in ``refits``, leave-one-run-out folds are
    fitted once and scored with each smoothing P. Objective ``accuracy``: accuracy over held-out
    segments, ties keep the earlier candidate; ``one-se``: see one_se_choice. ``names`` renames
    option fields in the reported candidates."""
    names = names or {}
    results, scored, best = [], [], None
    for value, feats in by_key.items():
        feats = cv_units(feats)
        labels = sorted({v for f in feats for v in f.y if v is not None})
        for refit in refits:
            o = replace(opts, **{key: float(value)}, **refit, smooth=None, tune=False)
            folds = list(_loro_folds(feats, o))
            if not folds:
                continue
            for p_stay in smooths:
                out: tuple[list, list, list] = ([], [], [])
                logp: list[float] = []
                for model, held in folds:
                    model.tunables["smooth"] = p_stay
                    _score_held(model, held, out)
                    if objective == ONE_SE:
                        logp += true_log_probabilities(model, held)
                ev = evaluate(out[0], out[1], labels, runs=out[2])
                results.append({key: float(value), **{names.get(k, k): v for k, v in refit.items()},
                                "smooth": p_stay, "accuracy": ev.accuracy, "balanced_accuracy": ev.balanced_accuracy})
                scored.append((value, replace(o, smooth=p_stay), results[-1], (out[0], out[2], logp)))
                if best is None or ev.accuracy > best[0] + 1e-12:
                    best = (ev.accuracy, replace(o, smooth=p_stay), results[-1])
    if best is None:
        raise NotEnoughDataError("tuning needs runs (or terrain stretches) of at least two terrains")
    if objective == ONE_SE:
        chosen, rule = one_se_choice(scored)
        return chosen[1], {"objective": ONE_SE_TEXT, "best": chosen[2], "n_candidates": len(results), "one_se": rule}
    return best[1], {"objective": "accuracy over held-out segments, leave-one-run-out on the training runs",
                     "best": best[2], "n_candidates": len(results)}


def true_log_probabilities(model, held: SegmentFeatures) -> list[float]:
    """log max(p(true terrain), LOG_FLOOR) of each labelled held-out segment, after the
    model's smoothing (0 probability for a terrain the model was not trained on)."""
    prob = model.probabilities(held)
    col = {c: i for i, c in enumerate(model.labels)}
    return [float(np.log(max(prob[k, col[held.y[k]]] if held.y[k] in col else 0.0, LOG_FLOOR)))
            for k in np.nonzero(held.labelled())[0]]


def one_se_choice(scored: Sequence[tuple]) -> tuple[tuple, dict]:
    """Choose among (feature value, options, result, (truth, runs, log p)) candidates. Accuracy
    after smoothing is coarse (with one terrain per run a run is all right or all wrong), so
    the score is the held-out log-probability of the true terrain, a proper and continuous one.
    The one-SE rule (Hastie, Tibshirani & Friedman 7.10): over the held-out runs, the mean
    per-run log-probability of each candidate; the first feature value in the grid's order
    (shortest segment: finest time resolution, most training segments) whose best candidate
    is within one standard error of the overall best is kept; among that value's candidates
    the highest class-balanced mean log-probability wins (ties keep the earlier)."""
    def per_run(c):
        _, runs, logp = c[3]
        r, lp = np.asarray(runs, dtype=object), np.asarray(logp)
        return np.array([lp[r == k].mean() for k in dict.fromkeys(r.tolist())])

    def balanced(c):
        truth, _, logp = c[3]
        t, lp = np.asarray(truth, dtype=object), np.asarray(logp)
        return float(np.mean([lp[t == k].mean() for k in dict.fromkeys(t.tolist())]))

    means = [float(per_run(c).mean()) for c in scored]
    top = int(np.argmax(means))
    runs_top = per_run(scored[top])
    se = float(runs_top.std(ddof=1) / np.sqrt(runs_top.size)) if runs_top.size > 1 else 0.0
    for value in dict.fromkeys(c[0] for c in scored):
        idx = [i for i, c in enumerate(scored) if c[0] == value]
        if max(means[i] for i in idx) >= means[top] - se:
            bal = [balanced(scored[i]) for i in idx]
            pick = idx[int(np.argmax(bal))]
            return scored[pick], {"best_mean_log_probability": means[top], "se": se,
                                  "chosen_mean_log_probability": means[pick],
                                  "chosen_balanced_log_probability": max(bal)}
    raise AssertionError("the best candidate's own value is within one SE")  # unreachable


def nested_leave_one_run_out(by_segment: dict[float, Sequence[SegmentFeatures]], opts: TrainOptions,
                             grid: dict[str, tuple] | None = None) -> tuple[Evaluation, list[dict]]:
    """Honest score of ``svm --tune`` (see nested_cv), on the svm cache {segment: features}."""
    return nested_cv(TuningCache(dict(by_segment), [], tuple(opts.stats_channels), opts.speed_correction), opts,
                     lambda inner, o: tune_svm(inner.by_key, o, grid))


def nested_cv(cache: TuningCache, opts: TrainOptions, tuner=None) -> tuple[Evaluation, list[dict]]:
    out, labels, choices = nested_predictions(cache, opts, tuner)
    return evaluate(out[0], out[1], labels, runs=out[2]), choices


def nested_predictions(cache: TuningCache, opts: TrainOptions, tuner=None) -> tuple[tuple, list[str], list[dict]]:
    """Honest score of ``--tune`` for any method: each outer held-out run is classified by a
    model whose tunables were chosen by the method's search on the other runs only (with two
    runs, the search holds out terrain stretches of the one left, see cv_units). Returns the
    evaluation and the choice made in each outer fold."""
    tuner = tuner or (lambda inner, o: tune(inner, o))
    runs = cache.runs()
    labels = sorted({v for feats in cache.by_key.values() for f in feats for v in f.y if v is not None})
    out: tuple[list, list, list] = ([], [], [])
    choices = []
    for run in runs:
        inner = cache.without(run)
        try:
            tuned, search = tuner(inner, opts)
        except NotEnoughDataError:
            continue
        held = [f for f in tuned_features(cache, tuned) if f.run == run]
        if not held or not held[0].labelled().any():
            continue
        model = fit_model(tuned_features(inner, tuned), tuned)
        _score_held(model, held[0], out)
        best = search["best"]
        choices.append({"run": run, **{k: v for k, v in best.items() if k not in (
            "accuracy", "balanced_accuracy", "unknown_rate", "min_confidence")}})
    if not out[0]:
        raise NotEnoughDataError("nested leave-one-run-out found no fold with two terrains to train on")
    return out, labels, choices


def tune_score(ev: Evaluation, min_confidence: float) -> tuple[float, float]:
    """Search objective, compared as a tuple: first every returned label must be trusted at
    least ``min_confidence`` (confidence given equal priors, leave-one-run-out), then as many
    segments as possible must be right. A wrong label is worse than "unknown"."""
    confs = [v["confidence_equal_priors"] for v in ev.per_class.values() if v["returned"]]
    worst = min(confs) if confs else 0.0
    return (min(worst, min_confidence), ev.accuracy)


def tune_vibration(feats: Sequence[SegmentFeatures], opts: TrainOptions,
                   grid: dict[str, Sequence] | None = None,
                   min_confidence: float = 0.98) -> tuple[TrainOptions, dict]:
    """Leave-one-run-out search over band, spacing, p and threshold (shared by all pairs)."""
    feats = cv_units(feats)
    nyq = float(feats[0].raw[0][-1])
    grid = grid or {
        "band_hz": [(1.0, nyq), (1.0, nyq / 2), (2.0, nyq), (0.5, nyq / 4)],
        "spacing_hz": [1.0, 2.0, 4.0],
        "p": [None, 5, 10, 15],
        "threshold": [0.5, 1.0, 1.5, 2.0],
    }
    labels = sorted({v for f in feats for v in f.y if v is not None})
    results = []
    best = None
    for band, spacing, p in itertools.product(grid["band_hz"], grid["spacing_hz"], grid["p"]):
        try:
            binned = [replace(f, X=np.hstack([logpsd_from_psd(f.raw[0], f.raw[1], tuple(band), spacing), f.raw[2]]))
                      for f in feats]
        except UsageError:
            continue
        o = replace(opts, band_hz=tuple(band), spacing_hz=spacing, p=p, tune=False)
        actual: list[str] = []
        votes = []
        for i, held in enumerate(binned):
            rest = [f for j, f in enumerate(binned) if j != i]
            _, y = _stack(rest)
            m = held.labelled()
            if len(set(y.tolist())) < 2 or not m.any():
                continue
            model = fit_model(rest, o)
            actual += [held.y[k] for k in np.nonzero(m)[0]]
            votes.append((model, held.X[m]))
        if not actual:
            continue
        for thr in grid["threshold"]:
            predicted: list[str] = []
            for model, X in votes:
                model.estimator.threshold = thr
                predicted += model.estimator.predict(X)
            ev = evaluate(actual, predicted, labels)
            s = tune_score(ev, min_confidence)
            results.append({"band_hz": list(band), "spacing_hz": spacing, "p": p, "threshold": thr,
                            "accuracy": ev.accuracy, "unknown_rate": ev.unknown_rate,
                            "min_confidence": s[0]})
            if best is None or s > best[0]:
                best = (s, replace(o, threshold=thr), results[-1])
    if best is None:
        raise NotEnoughDataError("tuning needs at least two runs with two terrains")
    return best[1], {"objective": f"every returned label >= {min_confidence:.0%} confidence (equal priors), "
                                  "then highest accuracy; leave-one-run-out",
                     "best": best[2], "n_candidates": len(results)}


# ----------------------------------------------------------------------------- any method's search
# Fixed before any score was seen (like SVM_GRID): TIC's travel per segment a factor of two
# either side of the default, MCR's window as given (--window); both with svm's smoothing values.
# logistic (third pass): svm's segment lengths, C a decade either side of 0.1 (the value of the
# earlier passes' scratch runs).
GRIDS: dict[str, dict[str, tuple]] = {
    "tic": {"segment_m": (0.5, 1.0, 2.0), "smooth": SVM_GRID["smooth"]},
    "logistic": {"segment_s": SVM_GRID["segment_s"], "logistic_c": (0.01, 0.1, 1.0), "smooth": SVM_GRID["smooth"]},
    # ensemble: the members' C as given (--svm-c, --logistic-c); segment length and smoothing searched
    # by the one-SE rule on log-probabilities (issue 14b: by accuracy, the nested search for
    # FLOORING/00 took 3-s segments on a 0.1-point inner edge; docs/classify.md, fourth pass)
    "ensemble": {"segment_s": SVM_GRID["segment_s"], "smooth": SVM_GRID["smooth"], "objective": ONE_SE},
    "mcr": {"mcr_window_s": (), "smooth": SVM_GRID["smooth"]},  # () = the window given (--window)
}


@dataclass
class TuningCache:
    """Features of every run for each candidate feature setting of a search (so the nested
    evaluation extracts them once), and the runs the method could not use."""

    by_key: dict[Any, list[SegmentFeatures]]
    skipped: list[dict[str, str]]
    stats_channels: tuple[str, ...] = ()  # svm: the statistics the features hold (a search may drop them)
    speed_correction: bool = False        # the features end with the speed covariate (an svm search may drop it)

    def without(self, run: str) -> TuningCache:
        return TuningCache({k: [f for f in v if f.run != run] for k, v in self.by_key.items()}, self.skipped,
                           self.stats_channels, self.speed_correction)

    def runs(self) -> list[str]:
        return list(dict.fromkeys(f.run for v in self.by_key.values() for f in v))


def _feature_key(opts: TrainOptions) -> str | None:
    return {"svm": "segment_s", "logistic": "segment_s", "ensemble": "segment_s", "tic": "segment_m",
            "mcr": "mcr_window_s"}.get(opts.method)


def tuning_cache(logs: Sequence[Log], opts: TrainOptions, grid: dict[str, tuple] | None = None) -> TuningCache:
    key = _feature_key(opts)
    if key is None:  # vibration: one extraction, re-binned per candidate from the raw PSD
        feats, skipped = collect_features(logs, opts)
        return TuningCache({None: feats}, skipped)
    grid = grid or (SVM_GRID if opts.method == "svm" else GRIDS[opts.method])
    by_key, skipped = {}, []
    for value in grid[key] or (getattr(opts, key),):
        try:
            by_key[float(value)], skipped = collect_features(logs, replace(opts, **{key: float(value)}))
        except NotEnoughDataError:
            continue
    if not by_key:
        raise NotEnoughDataError(f"no run holds a full segment for any candidate {key}")
    svm = opts.method == "svm"
    return TuningCache(by_key, skipped, tuple(opts.stats_channels) if svm else (), opts.speed_correction)


def tune(cache: TuningCache, opts: TrainOptions, grid: dict | None = None) -> tuple[TrainOptions, dict]:
    """The method's leave-one-run-out search on the runs in ``cache`` only."""
    if opts.method == "svm":
        return tune_svm(cache.by_key, opts, grid)
    if opts.method == "vibration":
        return tune_vibration(cache.by_key[None], opts, grid)
    grid = grid or GRIDS[opts.method]
    refits = [{"logistic_c": float(c)} for c in grid.get("logistic_c", ())] or [{}]
    return search_refit_and_smoothing(cache.by_key, opts, _feature_key(opts), refits, grid["smooth"],
                                      {"logistic_c": "C"}, grid.get("objective", ACCURACY))


def tuned_features(cache: TuningCache, opts: TrainOptions) -> list[SegmentFeatures]:
    key = _feature_key(opts)
    if key is None:
        return [rebin(f, opts) for f in cache.by_key[None]]
    feats = cache.by_key[float(getattr(opts, key))]
    keep = not (cache.stats_channels and not opts.stats_channels)  # else the search dropped the statistics
    if keep and opts.speed_correction == cache.speed_correction:
        return feats
    held = replace(opts, stats_channels=cache.stats_channels, speed_correction=cache.speed_correction)
    return [variant_features(f, held, keep, opts.speed_correction) for f in feats]


def rebin(f: SegmentFeatures, opts: TrainOptions) -> SegmentFeatures:
    """A vibration/svm run's features for another band and spacing, from its raw PSD."""
    fr, p, extra = f.raw
    if opts.frequency == "spatial":
        return f  # the spatial grid does not depend on band or spacing
    return replace(f, X=np.hstack([logpsd_from_psd(fr, p, tuple(opts.band_hz), opts.spacing_hz), extra]))


def cv_units(feats: Sequence[SegmentFeatures], min_units: int = 3) -> list[SegmentFeatures]:
    """The groups a search holds out: runs, or, with fewer than ``min_units`` runs (e.g. two
    runs that each cross several terrains), each run's consecutive stretches of one terrain,
    so that a search on one or two runs still has folds to train and score on."""
    feats = list(feats)
    if len(feats) >= min_units:
        return feats
    out = []
    for f in feats:
        lab = np.array([str(v) for v in f.y], dtype=object)
        order = np.argsort(f.start_s, kind="stable")
        cut = np.nonzero(lab[order][1:] != lab[order][:-1])[0] + 1
        for k, idx in enumerate(np.split(order, cut)):
            out.append(_take(f, np.sort(idx), f"{f.run}#{k}"))
    return out


def _take(f: SegmentFeatures, idx: np.ndarray, run: str) -> SegmentFeatures:
    raw = f.raw
    if isinstance(raw, tuple) and len(raw) == 3 and getattr(raw[1], "shape", (0,))[0] == f.n:
        raw = (raw[0], raw[1][idx], raw[2][idx])
    return SegmentFeatures(run, f.start_s[idx], f.end_s[idx], [f.side[i] for i in idx], f.X[idx],
                           [f.y[i] for i in idx], raw, None if f.speed is None else f.speed[idx])
