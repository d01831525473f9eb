"""Logs -> segment features -> trained model -> per-segment labels, and leave-one-run-out
evaluation. Methods:

- ``vibration``: Brooks–Iagnemma pairwise-LDA voting on Welch log-PSD of fixed-duration segments.
- ``svm``: scikit-learn RBF SVM on the same log-PSD features (the BorealTC baseline kind);
  ``tune`` picks segment length, C and the smoothing by leave-one-run-out on the training runs.
- ``tic``: Terrain Input Classification: PNN on the spatial spectra of the left and right
  virtual inputs (Eq 17), classified per side.
- ``mcr``: MCR curve, noise and slip features (terrainctl.mcr.features) in the paper's rule
  logic or a scikit-learn logistic regression.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from .. import __version__
from ..errors import ChannelMissingError, ModelFileError, NotEnoughDataError, UsageError
from ..log import Log
from ..vibration.features import PSDSpec, SegmentSet, TICSpec, logpsd_from_psd, virtual_input_features
from ..vibration.model import VehicleModel
from .estimators import UNKNOWN
from .evaluate import Evaluation, evaluate
from .features import SegmentFeatures, psd_features, psd_matrix, segment_stats, tic_features  # noqa: F401
from .methods import METHODS as REGISTRY
from .methods import estimator_from_params, method as method_of
from .smoothing import smooth_probabilities

METHODS = tuple(REGISTRY)


@dataclass
class TrainOptions:
    method: str = "vibration"
    label_from: str = "terrain"
    segment_s: float = 1.0
    channels: tuple[str, ...] = ("accel_z",)
    stats_channels: tuple[str, ...] = ()
    band_hz: tuple[float, float] = (1.0, 50.0)
    spacing_hz: float = 1.0
    p: int | None = None
    threshold: float = 1.0
    tune: bool = False
    svm_c: float = 10.0
    sigma: float | None = None
    vehicle_model: Any = None         # built-in name, JSON path or vehicle-model dict
    segment_m: float = 1.0
    mcr_window_s: float = 10.0
    mcr_classifier: str = "logistic"  # or "rules"
    smooth: float | None = None       # p_stay of the transition model; None = off
    frequency: str = "time"           # vibration/svm: "time" (Hz) or "spatial" (cycles/m, track speed)
    motion_features: bool = False     # vibration/svm: append forward, turn and track speed


# ----------------------------------------------------------------------------- features
def psd_spec(opts: TrainOptions) -> PSDSpec:
    return PSDSpec.from_dict(feature_definition(replace(opts, method="svm")))


def _stack(feats: Sequence[SegmentFeatures]) -> tuple[np.ndarray, np.ndarray]:
    X = [f.X[f.labelled()] for f in feats]
    y = [np.array(f.y, dtype=object)[f.labelled()] for f in feats]
    if not X or sum(len(a) for a in X) == 0:
        raise NotEnoughDataError("no labelled segment to train on (check --label-from)")
    return np.vstack(X), np.concatenate(y)


# ----------------------------------------------------------------------------- model
@dataclass
class TrainedModel:
    method: str
    estimator: Any
    features: dict[str, Any]
    tunables: dict[str, Any]
    provenance: dict[str, Any] = field(default_factory=dict)
    vehicle: VehicleModel | None = None  # TIC: resolved from ``features`` once, at construction

    def __post_init__(self) -> None:
        if self.vehicle is None:
            self.vehicle = method_of(self.method).vehicle(self.features)

    @property
    def labels(self) -> list[str]:
        return list(self.estimator.classes_)

    def to_doc(self) -> dict[str, Any]:
        return {"method": self.method, "labels": self.labels, "features": self.features,
                "tunables": self.tunables, "provenance": self.provenance,
                "params": {"estimator": self.estimator.method, **self.estimator.to_params()}}

    @staticmethod
    def from_doc(doc: dict[str, Any]) -> "TrainedModel":
        params = dict(doc["params"])
        kind = params.pop("estimator", None)
        if doc["method"] not in REGISTRY:
            raise ModelFileError(f"unknown method {doc['method']!r} in model file")
        meth = REGISTRY[doc["method"]]
        if kind not in meth.estimators:
            raise ModelFileError(f"estimator {kind!r} does not belong to method {doc['method']!r}"
                                 if kind in ("vibration", "pnn", "svm", "logistic", "mcr-rules")
                                 else f"unknown estimator {kind!r} in model file")
        est = estimator_from_params(kind, params)
        if list(est.classes_) != list(doc["labels"]):
            raise ModelFileError("model labels do not match the estimator's classes")
        feats = doc["features"]
        try:
            meth.check_features(feats)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"model feature definition incomplete ({exc})") from None
        return TrainedModel(doc["method"], est, feats, dict(doc["tunables"]), dict(doc["provenance"]))

    # -- applying the model -----------------------------------------------------------
    def segment_features(self, log: Log, label_from: str | None = None) -> SegmentFeatures:
        return REGISTRY[self.method].extract(log, self.features, label_from, self.vehicle)

    def predict_features(self, feats: SegmentFeatures) -> tuple[list[str], np.ndarray]:
        """Labels and per-class scores, with the optional temporal smoothing per run and side."""
        if feats.n == 0:
            return [], np.zeros((0, len(self.labels)))
        est = self.estimator
        labels = est.predict(feats.X)
        scores = est.scores(feats.X)
        p_stay = self.tunables.get("smooth")
        if p_stay:
            labels = list(labels)
            scores = np.array(scores, dtype=np.float64)
            prob = est.probabilities(feats.X)
            sides = np.array(feats.side)
            for s in np.unique(sides):
                idx = np.nonzero(sides == s)[0]
                idx = idx[np.argsort(feats.start_s[idx])]
                post = smooth_probabilities(prob[idx], float(p_stay))
                for row, (j, k) in enumerate(zip(idx, np.argmax(post, axis=1))):
                    # The voting method keeps its caution: a weak smoothed majority stays unknown.
                    conf_ok = self.method != "vibration" or post[row, k] >= 0.6
                    labels[j] = self.labels[k] if conf_ok else UNKNOWN
                scores[idx] = post
        return list(labels), np.asarray(scores)

    def classify_window(self, data: np.ndarray, rate_hz: float, speed: float | None = None) -> list[tuple[str, str]]:
        """On-line use: one window of raw samples (n_channels, n_samples), channels in the
        model's feature order (PSD channels, stats channels, then wheel_speed_l/r when the
        model uses motion features or spatial frequency; TIC: vertical, roll), to
        [(side, label)]. No smoothing (it needs the neighbouring segments)."""
        data = np.asarray(data, dtype=np.float64)[None]
        if self.method in ("vibration", "svm"):
            X, _ = psd_matrix(data, rate_hz, PSDSpec.from_dict(self.features))
            return [("both", self.estimator.predict(X)[0])]
        if self.method == "tic":
            if not speed or speed <= 0:
                raise UsageError("TIC needs the speed of the window")
            spec = TICSpec.from_dict(self.features)
            seg = SegmentSet("", [spec.vertical, spec.roll], rate_hz, np.zeros(1), np.zeros(1), data,
                             np.array([speed]))
            left, right = virtual_input_features(seg, spec, self.vehicle)
            lab = self.estimator.predict(np.vstack([left, right]))
            return [("left", lab[0]), ("right", lab[1])]
        raise UsageError(f"classify_window does not support method {self.method}")

    def classify(self, log: Log, label_from: str | None = None) -> "Classification":
        feats = self.segment_features(log, label_from)
        labels, scores = self.predict_features(feats)
        return Classification(feats, labels, scores, self.labels)


@dataclass
class Classification:
    feats: SegmentFeatures
    labels: list[str]
    scores: np.ndarray
    classes: list[str]

    def segments(self) -> list[dict[str, Any]]:
        f = self.feats
        order = np.lexsort((np.array([{"left": 0, "right": 1}.get(s, 0) for s in f.side]), f.start_s))
        out = []
        for i in order:
            out.append({"run": f.run, "start_s": float(f.start_s[i]), "end_s": float(f.end_s[i]),
                        "label": self.labels[i], "side": f.side[i],
                        "scores": {c: float(v) for c, v in zip(self.classes, self.scores[i])},
                        "truth": f.y[i]})
        return out


def summary(labels: Sequence[str]) -> dict[str, float]:
    if not labels:
        return {}
    names, counts = np.unique(np.asarray(labels, dtype=str), return_counts=True)
    return {str(n): float(c) / len(labels) for n, c in zip(names, counts)}


def extract(log: Log, method: str, features: dict[str, Any], label_from: str | None) -> SegmentFeatures:
    return method_of(method).extract(log, features, label_from)


def feature_definition(opts: TrainOptions) -> dict[str, Any]:
    return method_of(opts.method).feature_definition(opts)


def make_estimator(opts: TrainOptions):
    return method_of(opts.method).make_estimator(opts)


SKIPPABLE = (NotEnoughDataError, ChannelMissingError)


def skip_reason(log: Log, exc: Exception) -> str:
    """The error's message without the run name it usually starts with (shown beside it)."""
    text = str(exc)
    return text[len(log.label) + 2:] if text.startswith(f"{log.label}: ") else text


def collect_features(logs: Sequence[Log], opts: TrainOptions) -> tuple[list[SegmentFeatures], list[dict[str, str]]]:
    """Features of every run the method can use, and {run, reason} for each run it cannot
    (too short, not moving for TIC, a channel missing): those are reported, never fatal."""
    meth = method_of(opts.method)
    fdef = meth.feature_definition(opts)
    vehicle = meth.vehicle(fdef)
    out, skipped = [], []
    for log in logs:
        try:
            out.append(meth.extract(log, fdef, opts.label_from, vehicle))
        except SKIPPABLE as exc:
            skipped.append({"run": log.label, "reason": skip_reason(log, exc)})
    if not out:
        why = f" ({skipped[0]['reason']})" if skipped else ""
        raise NotEnoughDataError(f"no run holds a full segment{why}")
    return out, skipped


def features_for(logs: Sequence[Log], opts: TrainOptions) -> list[SegmentFeatures]:
    return collect_features(logs, opts)[0]


def fit_model(feats: Sequence[SegmentFeatures], opts: TrainOptions, provenance: dict | None = None) -> TrainedModel:
    X, y = _stack(feats)
    meth = method_of(opts.method)
    est = meth.make_estimator(opts)
    fdef = meth.feature_definition(opts)
    if opts.method == "mcr":
        fdef["columns"] = list(feats[0].raw or [])
        if any(list(f.raw or []) != fdef["columns"] for f in feats):
            raise NotEnoughDataError("MCR feature columns differ between runs")
        if hasattr(est, "columns"):
            est.columns = fdef["columns"]
    est = est.fit(X, y)
    return TrainedModel(opts.method, est, fdef, meth.tunables(opts, est), provenance or {})


def train(logs: Sequence[Log], opts: TrainOptions,
          svm_by_segment: dict[float, list[SegmentFeatures]] | None = None,
          cache: dict | None = None) -> tuple[TrainedModel, list[SegmentFeatures], dict]:
    """``cache``: tuning_cache(logs, opts) when the caller already has it (the nested
    evaluation of `train --tune --cv` reuses the same features); ``svm_by_segment`` is the
    older name of the svm cache."""
    t0 = time.perf_counter()
    search = None
    if cache is None and svm_by_segment is not None:
        cache = TuningCache(dict(svm_by_segment), [])
    if opts.tune:
        if cache is None:
            cache = tuning_cache(logs, opts)
        opts, search = tune(cache, opts)
        feats = tuned_features(cache, opts)
        skipped = cache.skipped
    else:
        feats, skipped = collect_features(logs, opts)
    prov = {"terrainctl": __version__, "runs": [f.run for f in feats],
            "n_segments": int(sum(int(f.labelled().sum()) for f in feats)),
            "label_from": opts.label_from}
    model = fit_model(feats, opts, prov)
    model.provenance["train_seconds"] = round(time.perf_counter() - t0, 3)
    extra: dict[str, Any] = {"search": search} if search else {}
    if skipped:
        extra["skipped"] = skipped
    return model, feats, extra


# ----------------------------------------------------------------------------- evaluation
def _loro_folds(feats: Sequence[SegmentFeatures], opts: TrainOptions):
    """(model trained without run i, run i) for every run that can be scored."""
    for i, held in enumerate(feats):
        rest = [f for j, f in enumerate(feats) if j != i]
        _, y = _stack(rest)
        if len(set(y.tolist())) < 2 or not held.labelled().any():
            continue
        yield fit_model(rest, opts), held


def _score_held(model: TrainedModel, held: SegmentFeatures, out: tuple[list, list, list]) -> None:
    pred, _ = model.predict_features(held)
    for k in np.nonzero(held.labelled())[0]:
        out[0].append(held.y[k])
        out[1].append(pred[k])
        out[2].append(held.run)


def leave_one_run_out(feats: Sequence[SegmentFeatures], opts: TrainOptions) -> tuple[Evaluation, list[str], list[str]]:
    """Hold out each run in turn, train on the others, classify the held-out run."""
    if len(feats) < 2:
        raise NotEnoughDataError("leave-one-run-out needs at least two runs")
    out: tuple[list, list, list] = ([], [], [])
    labels = sorted({v for f in feats for v in f.y if v is not None})
    for model, held in _loro_folds(feats, opts):
        _score_held(model, held, out)
    if not out[0]:
        raise NotEnoughDataError("leave-one-run-out found no fold with two terrains to train on")
    return evaluate(out[0], out[1], labels, runs=out[2]), out[0], out[1]


# ----------------------------------------------------------------------------- svm tuning
# Fixed before looking at any score: C a decade either side of the default, segment lengths over
# the 2-5 s range, and the smoothing from off to "a terrain lasts ~50 segments".
SVM_GRID: dict[str, tuple] = {"segment_s": (2.0, 3.0, 5.0), "svm_c": (1.0, 10.0, 100.0),
                              "smooth": (None, 0.8, 0.9, 0.95, 0.98)}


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
    """Leave-one-run-out search, on the runs given only, over segment length, C and smoothing P;
    objective: accuracy over the held-out segments (strictly better wins, so ties keep the
    earlier, shorter-segment / smaller-C / weaker-smoothing candidate)."""
    grid = grid or SVM_GRID
    return search_refit_and_smoothing(by_segment, opts, "segment_s",
                                      [{"svm_c": float(c)} for c in grid["svm_c"]], grid["smooth"], {"svm_c": "C"})


def search_refit_and_smoothing(by_key: dict[float, Sequence[SegmentFeatures]], opts: TrainOptions, key: str,
                               refits: Sequence[dict], smooths: Sequence, names: dict[str, str] | None = None
                               ) -> tuple[TrainOptions, dict]:
    """The search every method but vibration uses: for each feature setting ``key`` (a key of
    ``by_key``) and estimator setting in ``refits``, leave-one-run-out folds are fitted once and
    scored with each smoothing P. Objective: accuracy over held-out segments; ties keep the
    earlier candidate. ``names`` renames option fields in the reported candidates."""
    names = names or {}
    results, best = [], None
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
                for model, held in folds:
                    model.tunables["smooth"] = p_stay
                    _score_held(model, held, out)
                ev = evaluate(out[0], out[1], labels, runs=out[2])
                results.append({key: float(value), **{names.get(k, k): v for k, v in refit.items()},
                                "smooth": p_stay, "accuracy": ev.accuracy, "balanced_accuracy": ev.balanced_accuracy})
                if best is None or ev.accuracy > best[0] + 1e-12:
                    best = (ev.accuracy, replace(o, smooth=p_stay), results[-1])
    if best is None:
        raise NotEnoughDataError("tuning needs runs (or terrain stretches) of at least two terrains")
    return best[1], {"objective": "accuracy over held-out segments, leave-one-run-out on the training runs",
                     "best": best[2], "n_candidates": len(results)}


def nested_leave_one_run_out(by_segment: dict[float, Sequence[SegmentFeatures]], opts: TrainOptions,
                             grid: dict[str, tuple] | None = None) -> tuple[Evaluation, list[dict]]:
    """Honest score of ``svm --tune`` (see nested_cv), on the svm cache {segment: features}."""
    return nested_cv(TuningCache(dict(by_segment), []), opts, lambda inner, o: tune_svm(inner.by_key, o, grid))


def nested_cv(cache: "TuningCache", opts: TrainOptions, tuner=None) -> tuple[Evaluation, list[dict]]:
    out, labels, choices = nested_predictions(cache, opts, tuner)
    return evaluate(out[0], out[1], labels, runs=out[2]), choices


def nested_predictions(cache: "TuningCache", opts: TrainOptions, tuner=None) -> tuple[tuple, list[str], list[dict]]:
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
# either side of the default, MCR's window as given; both with svm's smoothing values.
GRIDS: dict[str, dict[str, tuple]] = {
    "tic": {"segment_m": (0.5, 1.0, 2.0), "smooth": SVM_GRID["smooth"]},
    "mcr": {"mcr_window_s": (10.0,), "smooth": SVM_GRID["smooth"]},
}


@dataclass
class TuningCache:
    """Features of every run for each candidate feature setting of a search (so the nested
    evaluation extracts them once), and the runs the method could not use."""

    by_key: dict[Any, list[SegmentFeatures]]
    skipped: list[dict[str, str]]

    def without(self, run: str) -> "TuningCache":
        return TuningCache({k: [f for f in v if f.run != run] for k, v in self.by_key.items()}, self.skipped)

    def runs(self) -> list[str]:
        return list(dict.fromkeys(f.run for v in self.by_key.values() for f in v))


def _feature_key(opts: TrainOptions) -> str | None:
    return {"svm": "segment_s", "tic": "segment_m", "mcr": "mcr_window_s"}.get(opts.method)


def tuning_cache(logs: Sequence[Log], opts: TrainOptions, grid: dict[str, tuple] | None = None) -> TuningCache:
    key = _feature_key(opts)
    if key is None:  # vibration: one extraction, re-binned per candidate from the raw PSD
        feats, skipped = collect_features(logs, opts)
        return TuningCache({None: feats}, skipped)
    grid = grid or (SVM_GRID if opts.method == "svm" else GRIDS[opts.method])
    by_key, skipped = {}, []
    for value in grid[key]:
        try:
            by_key[float(value)], skipped = collect_features(logs, replace(opts, **{key: float(value)}))
        except NotEnoughDataError:
            continue
    if not by_key:
        raise NotEnoughDataError(f"no run holds a full segment for any candidate {key}")
    return TuningCache(by_key, skipped)


def tune(cache: TuningCache, opts: TrainOptions, grid: dict | None = None) -> tuple[TrainOptions, dict]:
    """The method's leave-one-run-out search on the runs in ``cache`` only."""
    if opts.method == "svm":
        return tune_svm(cache.by_key, opts, grid)
    if opts.method == "vibration":
        return tune_vibration(cache.by_key[None], opts, grid)
    grid = grid or GRIDS[opts.method]
    return search_refit_and_smoothing(cache.by_key, opts, _feature_key(opts), [{}], grid["smooth"])


def tuned_features(cache: TuningCache, opts: TrainOptions) -> list[SegmentFeatures]:
    key = _feature_key(opts)
    if key is None:
        return [rebin(f, opts) for f in cache.by_key[None]]
    return cache.by_key[float(getattr(opts, key))]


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
