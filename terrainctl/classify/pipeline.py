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

import time
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from .. import __version__
from ..errors import ChannelMissingError, ModelFileError, NotEnoughDataError, UsageError
from ..log import Log
from ..vibration.features import PSDSpec, SegmentSet, TICSpec, virtual_input_features
from ..vibration.model import VehicleModel
from .estimators import UNKNOWN
from .evaluate import Evaluation, evaluate
from .features import SegmentFeatures, psd_features, psd_matrix, segment_stats, tic_features  # noqa: F401
from .methods import METHODS as REGISTRY
from .methods import estimator_from_params, method as method_of
from .smoothing import smooth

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
    logistic_c: float = 0.1           # logistic: inverse L2 regularisation
    sigma: float | None = None
    vehicle_model: Any = None         # built-in name, JSON path or vehicle-model dict
    segment_m: float = 1.0
    mcr_window_s: float = 10.0
    mcr_classifier: str = "logistic"  # or "rules"
    smooth: float | str | None = None  # p_stay of the transition model, "run" (one terrain per run), None = off
    frequency: str = "time"           # vibration/svm: "time" (Hz) or "spatial" (cycles/m, track speed)
    motion_features: bool = False     # vibration/svm: append forward, turn and track speed
    speed_correction: bool = False    # svm: features' within-terrain dependence on log track speed removed
    class_weight: str | None = None   # svm, mcr logistic: None or "balanced"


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
                                 if kind in ("vibration", "pnn", "svm", "logistic", "mcr-rules", "ensemble")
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
        _check_width(est, feats)
        labels = est.predict(feats.X)
        scores = est.scores(feats.X)
        if self.tunables.get("smooth"):
            post = self.probabilities(feats)
            # The voting method keeps its caution: a weak smoothed majority stays unknown.
            conf_ok = (self.method != "vibration") | (post.max(axis=1) >= 0.6)
            labels = [self.labels[k] if ok else UNKNOWN for k, ok in zip(np.argmax(post, axis=1), conf_ok)]
            scores = post
        return list(labels), np.asarray(scores)

    def probabilities(self, feats: SegmentFeatures) -> np.ndarray:
        """Per-segment class probabilities (rows in ``feats`` order, columns ``labels``), after
        the temporal smoothing of each run and side when the model has one."""
        _check_width(self.estimator, feats)
        prob = np.array(self.estimator.probabilities(feats.X), dtype=np.float64)
        p_stay = self.tunables.get("smooth")
        if not p_stay or feats.n == 0:
            return prob
        sides = np.array(feats.side)
        for s in np.unique(sides):
            idx = np.nonzero(sides == s)[0]
            idx = idx[np.argsort(feats.start_s[idx])]
            prob[idx] = smooth(prob[idx], p_stay)
        return prob

    def classify_window(self, data: np.ndarray, rate_hz: float, speed: float | None = None) -> list[tuple[str, str]]:
        """On-line use: one window of raw samples (n_channels, n_samples), channels in the
        model's feature order (PSD channels, stats channels, then wheel_speed_l/r when the
        model uses motion features or spatial frequency; TIC: vertical, roll), to
        [(side, label)]. No smoothing (it needs the neighbouring segments)."""
        data = np.asarray(data, dtype=np.float64)[None]
        if self.method in ("vibration", "svm", "logistic", "ensemble"):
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
          cache: Any = None) -> tuple[TrainedModel, list[SegmentFeatures], dict]:
    """``cache``: tuning_cache(logs, opts) when the caller already has it (the nested
    evaluation of `train --tune --cv` reuses the same features); ``svm_by_segment`` is the
    older name of the svm cache."""
    t0 = time.perf_counter()
    search = None
    from .tuning import TuningCache, tune, tuned_features, tuning_cache
    if cache is None and svm_by_segment is not None:
        cache = TuningCache(dict(svm_by_segment), [], tuple(opts.stats_channels), opts.speed_correction)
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


# The searches live in classify/tuning.py; these names stay importable from here.
_TUNING_NAMES = frozenset(('SVM_GRID', 'GRIDS', 'TuningCache', 'svm_features_by_segment', 'tune_svm', 'search_refit_and_smoothing', 'nested_leave_one_run_out', 'nested_cv', 'nested_predictions', 'tune_score', 'tune_vibration', 'tuning_cache', 'tune', 'tuned_features', 'rebin', 'cv_units'))


def __getattr__(name: str) -> Any:
    if name in _TUNING_NAMES:
        from . import tuning
        return getattr(tuning, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _check_width(est: Any, feats: SegmentFeatures) -> None:
    """A log whose features do not have the model's width (another sample rate, other
    channels) is an input the model cannot take: one clear line, not a numpy error."""
    ref = getattr(est, "columns_", None) if hasattr(est, "curve_idx_") else None
    if ref is None:
        ref = getattr(est, "mean_", getattr(est, "mu_", None))
    want = None if ref is None else len(ref) + int(getattr(est, "covariates", 0))
    got = feats.X.shape[1] if feats.X.ndim == 2 else None
    if want is not None and got != want:
        from ..errors import InputError
        raise InputError(f"{feats.run or 'log'}: gives {got} features per segment, the model takes "
                         f"{want} (another sample rate or channel set than the training logs?)")
