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
from ..errors import ModelFileError, NotEnoughDataError, UsageError
from ..log import Log
from ..vibration.features import (PSDSpec, SegmentSet, TICSpec, cut_segments, logpsd_from_psd, tic_segments,
                                  virtual_input_features, welch_psd)
from ..vibration.model import VehicleModel, load_vehicle_model, model_from_dict
from .estimators import PNN, UNKNOWN, LogisticClassifier, PairwiseVoting, SVMClassifier
from .evaluate import Evaluation, evaluate
from .labels import segment_labels
from .smoothing import smooth_probabilities

METHODS = ("vibration", "tic", "mcr", "svm")


@dataclass
class SegmentFeatures:
    """Features of one run's segments (both sides stacked for TIC)."""

    run: str
    start_s: np.ndarray
    end_s: np.ndarray
    side: list[str]
    X: np.ndarray
    y: list[str | None]
    raw: Any = None  # method-specific cache (e.g. the unbinned PSD for tuning)

    @property
    def n(self) -> int:
        return int(self.start_s.size)

    def labelled(self) -> np.ndarray:
        return np.array([v is not None for v in self.y], dtype=bool)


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
    vehicle_model: str | None = None
    segment_m: float = 1.0
    mcr_window_s: float = 10.0
    mcr_classifier: str = "logistic"  # or "rules"
    smooth: float | None = None       # p_stay of the transition model; None = off


# ----------------------------------------------------------------------------- features
def psd_spec(opts: TrainOptions) -> PSDSpec:
    return PSDSpec(tuple(opts.channels), opts.segment_s, tuple(opts.band_hz), opts.spacing_hz,
                   stats_channels=tuple(opts.stats_channels))


def psd_features(log: Log, spec: PSDSpec, label_from: str | None) -> SegmentFeatures:
    n_psd = len(spec.channels)
    seg = cut_segments(log, list(spec.channels) + list(spec.stats_channels), spec.segment_s, spec.rate_hz)
    f, p = welch_psd(seg.data[:, :n_psd], seg.rate_hz, spec.nperseg)
    extra = segment_stats(seg.data[:, n_psd:])
    X = np.hstack([logpsd_from_psd(f, p, spec.band_hz, spec.spacing_hz), extra])
    y = segment_labels(log, seg.start_s, seg.end_s, label_from) if label_from else [None] * seg.n
    return SegmentFeatures(log.label, seg.start_s, seg.end_s, ["both"] * seg.n, X, y, raw=(f, p, extra))


def segment_stats(data: np.ndarray) -> np.ndarray:
    """(n_seg, n_ch, n_samp) -> (n_seg, 2 n_ch): mean and standard deviation of each channel."""
    if data.shape[1] == 0:
        return np.zeros((data.shape[0], 0))
    return np.hstack([data.mean(axis=-1), data.std(axis=-1)])


def tic_features(log: Log, spec: TICSpec, vehicle: VehicleModel, label_from: str | None) -> SegmentFeatures:
    seg = tic_segments(log, spec)
    left, right = virtual_input_features(seg, spec, vehicle)
    if label_from:
        yl = segment_labels(log, seg.start_s, seg.end_s, label_from, side="left")
        yr = segment_labels(log, seg.start_s, seg.end_s, label_from, side="right")
    else:
        yl = yr = [None] * seg.n
    return SegmentFeatures(log.label, np.concatenate([seg.start_s, seg.start_s]),
                           np.concatenate([seg.end_s, seg.end_s]),
                           ["left"] * seg.n + ["right"] * seg.n, np.vstack([left, right]), list(yl) + list(yr))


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

    @property
    def labels(self) -> list[str]:
        return list(self.estimator.classes_)

    def to_doc(self) -> dict[str, Any]:
        return {"method": self.method, "labels": self.labels, "features": self.features,
                "tunables": self.tunables, "provenance": self.provenance,
                "params": {"estimator": self.estimator.method, **self.estimator.get_params()}}

    @staticmethod
    def from_doc(doc: dict[str, Any]) -> "TrainedModel":
        params = dict(doc["params"])
        kind = params.pop("estimator", None)
        table = {"vibration": PairwiseVoting, "pnn": PNN, "svm": SVMClassifier,
                 "logistic": LogisticClassifier}
        if kind == "mcr-rules":
            from .mcr import MCRRules
            est = MCRRules.from_params(params)
        elif kind in table:
            est = table[kind].from_params(params)
        else:
            raise ModelFileError(f"unknown estimator {kind!r} in model file")
        if list(est.classes_) != list(doc["labels"]):
            raise ModelFileError("model labels do not match the estimator's classes")
        feats = doc["features"]
        try:
            if doc["method"] in ("vibration", "svm"):
                PSDSpec.from_dict(feats)
            elif doc["method"] == "tic":
                TICSpec.from_dict(feats)
                model_from_dict(feats["vehicle_model"], "vehicle_model")
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"model feature definition incomplete ({exc})") from None
        return TrainedModel(doc["method"], est, feats, dict(doc["tunables"]), dict(doc["provenance"]))

    # -- applying the model -----------------------------------------------------------
    def segment_features(self, log: Log, label_from: str | None = None) -> SegmentFeatures:
        return extract(log, self.method, self.features, label_from)

    def predict_features(self, feats: SegmentFeatures) -> tuple[list[str], np.ndarray]:
        """Labels and per-class scores, with the optional temporal smoothing per run and side."""
        if feats.n == 0:
            return [], np.zeros((0, len(self.labels)))
        est = self.estimator
        _check_width(est, feats)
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
        model's feature order (PSD channels then stats channels; TIC: vertical, roll), to
        [(side, label)]. No smoothing (it needs the neighbouring segments)."""
        data = np.asarray(data, dtype=np.float64)[None]
        if self.method in ("vibration", "svm"):
            spec = PSDSpec.from_dict(self.features)
            n_psd = len(spec.channels)
            f, p = welch_psd(data[:, :n_psd], rate_hz, spec.nperseg)
            X = np.hstack([logpsd_from_psd(f, p, spec.band_hz, spec.spacing_hz), segment_stats(data[:, n_psd:])])
            return [("both", self.estimator.predict(X)[0])]
        if self.method == "tic":
            if not speed or speed <= 0:
                raise UsageError("TIC needs the speed of the window")
            spec = TICSpec.from_dict(self.features)
            if not hasattr(self, "_vehicle"):
                self._vehicle = model_from_dict(self.features["vehicle_model"], "vehicle_model")
            seg = SegmentSet("", [spec.vertical, spec.roll], rate_hz, np.zeros(1), np.zeros(1), data,
                             np.array([speed]))
            left, right = virtual_input_features(seg, spec, self._vehicle)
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
    if method in ("vibration", "svm"):
        return psd_features(log, PSDSpec.from_dict(features), label_from)
    if method == "tic":
        vehicle = model_from_dict(features["vehicle_model"], "vehicle_model")
        return tic_features(log, TICSpec.from_dict(features), vehicle, label_from)
    if method == "mcr":
        from .mcr import mcr_features
        feats = mcr_features(log, float(features["window_s"]), label_from)
        want = features.get("columns")
        if want is not None and list(feats.raw) != list(want):
            raise UsageError(f"{log.label}: MCR features {feats.raw} differ from the model's {want}")
        return feats
    raise UsageError(f"--method must be one of {', '.join(METHODS)}")


def feature_definition(opts: TrainOptions) -> dict[str, Any]:
    if opts.method in ("vibration", "svm"):
        return psd_spec(opts).to_dict()
    if opts.method == "tic":
        d = TICSpec(segment_m=opts.segment_m).to_dict()
        d["vehicle_model"] = load_vehicle_model(opts.vehicle_model).to_dict()
        return d
    if opts.method == "mcr":
        return {"kind": "mcr", "window_s": opts.mcr_window_s}
    raise UsageError(f"--method must be one of {', '.join(METHODS)}")


def make_estimator(opts: TrainOptions):
    if opts.method == "vibration":
        return PairwiseVoting(p=opts.p, threshold=opts.threshold)
    if opts.method == "svm":
        return SVMClassifier(C=opts.svm_c)
    if opts.method == "tic":
        return PNN(sigma=opts.sigma)
    if opts.method == "mcr":
        if opts.mcr_classifier == "rules":
            from .mcr import MCRRules
            return MCRRules()
        return LogisticClassifier()
    raise UsageError(f"--method must be one of {', '.join(METHODS)}")


def tunables_of(opts: TrainOptions) -> dict[str, Any]:
    t: dict[str, Any] = {"smooth": opts.smooth}
    if opts.method == "vibration":
        t.update(band_hz=list(opts.band_hz), spacing_hz=opts.spacing_hz, p=opts.p, threshold=opts.threshold)
    elif opts.method == "svm":
        t.update(C=opts.svm_c, band_hz=list(opts.band_hz), spacing_hz=opts.spacing_hz)
    elif opts.method == "tic":
        t.update(sigma=opts.sigma, segment_m=opts.segment_m)
    elif opts.method == "mcr":
        t.update(classifier=opts.mcr_classifier, window_s=opts.mcr_window_s)
    return t


def features_for(logs: Sequence[Log], opts: TrainOptions) -> list[SegmentFeatures]:
    fdef = feature_definition(opts)
    out = []
    for log in logs:
        try:
            out.append(extract(log, opts.method, fdef, opts.label_from))
        except NotEnoughDataError:
            continue
    if not out:
        raise NotEnoughDataError("no run holds a full segment")
    return out


def fit_model(feats: Sequence[SegmentFeatures], opts: TrainOptions, provenance: dict | None = None) -> TrainedModel:
    X, y = _stack(feats)
    est = make_estimator(opts)
    fdef = feature_definition(opts)
    if opts.method == "mcr":
        fdef["columns"] = list(feats[0].raw or [])
        if any(list(f.raw or []) != fdef["columns"] for f in feats):
            raise NotEnoughDataError("MCR feature columns differ between runs")
        if hasattr(est, "columns"):
            est.columns = fdef["columns"]
    est = est.fit(X, y)
    tun = tunables_of(opts)
    if opts.method == "tic":
        tun["sigma"] = est.sigma_
    if opts.method == "vibration":
        tun["p"] = est.p_
    return TrainedModel(opts.method, est, fdef, tun, provenance or {})


def train(logs: Sequence[Log], opts: TrainOptions,
          svm_by_segment: dict[float, list[SegmentFeatures]] | None = None
          ) -> tuple[TrainedModel, list[SegmentFeatures], dict]:
    """``svm_by_segment``: svm_features_by_segment(logs, opts) when the caller already has it
    (the nested evaluation of `train --tune --cv` reuses the same features)."""
    t0 = time.perf_counter()
    search = None
    if opts.tune and opts.method == "svm":
        by_segment = svm_by_segment if svm_by_segment is not None else svm_features_by_segment(logs, opts)
        opts, search = tune_svm(by_segment, opts)
        feats = by_segment[opts.segment_s]
    else:
        feats = features_for(logs, opts)
    if opts.tune and opts.method == "vibration":
        opts, search = tune_vibration(feats, opts)
        feats = features_for(logs, opts)
    prov = {"terrainctl": __version__, "runs": [f.run for f in feats],
            "n_segments": int(sum(int(f.labelled().sum()) for f in feats)),
            "label_from": opts.label_from}
    model = fit_model(feats, opts, prov)
    model.provenance["train_seconds"] = round(time.perf_counter() - t0, 3)
    return model, feats, {"search": search} if search else {}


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
    results = []
    best = None
    for seg, feats in by_segment.items():
        labels = sorted({v for f in feats for v in f.y if v is not None})
        for c in grid["svm_c"]:
            o = replace(opts, segment_s=seg, svm_c=float(c), smooth=None, tune=False)
            folds = list(_loro_folds(feats, o))
            if not folds:
                continue
            for p_stay in grid["smooth"]:
                out: tuple[list, list, list] = ([], [], [])
                for model, held in folds:
                    model.tunables["smooth"] = p_stay
                    _score_held(model, held, out)
                ev = evaluate(out[0], out[1], labels, runs=out[2])
                results.append({"segment_s": seg, "C": float(c), "smooth": p_stay, "accuracy": ev.accuracy,
                                "balanced_accuracy": ev.balanced_accuracy})
                if best is None or ev.accuracy > best[0] + 1e-12:
                    best = (ev.accuracy, replace(o, smooth=p_stay), results[-1])
    if best is None:
        raise NotEnoughDataError("tuning needs at least three runs with two terrains")
    return best[1], {"objective": "accuracy over held-out segments, leave-one-run-out on the training runs",
                     "best": best[2], "n_candidates": len(results)}


def nested_leave_one_run_out(by_segment: dict[float, Sequence[SegmentFeatures]], opts: TrainOptions,
                             grid: dict[str, tuple] | None = None) -> tuple[Evaluation, list[dict]]:
    """Honest score of ``svm --tune``: each outer held-out run is classified by a model whose
    segment length, C and smoothing were chosen by leave-one-run-out on the other runs only.
    Returns the evaluation and the choice made in each outer fold."""
    runs = list(dict.fromkeys(f.run for feats in by_segment.values() for f in feats))
    labels = sorted({v for feats in by_segment.values() for f in feats for v in f.y if v is not None})
    out: tuple[list, list, list] = ([], [], [])
    choices = []
    for run in runs:
        inner = {s: [f for f in feats if f.run != run] for s, feats in by_segment.items()}
        try:
            tuned, search = tune_svm(inner, opts, grid)
        except NotEnoughDataError:
            continue
        held = [f for f in by_segment[tuned.segment_s] if f.run == run]
        if not held or not held[0].labelled().any():
            continue
        model = fit_model(inner[tuned.segment_s], tuned)
        _score_held(model, held[0], out)
        choices.append({"run": run, **{k: search["best"][k] for k in ("segment_s", "C", "smooth")}})
    if not out[0]:
        raise NotEnoughDataError("nested leave-one-run-out found no fold with two terrains to train on")
    return evaluate(out[0], out[1], labels, runs=out[2]), choices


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


def _check_width(est: Any, feats: SegmentFeatures) -> None:
    """A log whose features do not have the model's width (another sample rate, other
    channels) is an input the model cannot take: one clear line, not a numpy error."""
    ref = getattr(est, "columns_", None) if hasattr(est, "curve_idx_") else None
    if ref is None:
        ref = getattr(est, "mean_", getattr(est, "mu_", None))
    want = None if ref is None else len(ref)
    got = feats.X.shape[1] if feats.X.ndim == 2 else None
    if want is not None and got != want:
        from ..errors import InputError
        raise InputError(f"{feats.run or 'log'}: gives {got} features per segment, the model takes "
                         f"{want} (another sample rate or channel set than the training logs?)")
