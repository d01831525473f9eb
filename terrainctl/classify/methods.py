"""One class per classifier method, in a registry (as diagnose's ADAPTERS): what its feature
definition is, how it extracts features from a log, which estimator it fits, which tunables it
stores, how a model file's feature definition is checked, and which options its search covers.
The pipeline looks methods up here instead of branching on their names."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import UsageError
from ..log import Log
from ..vibration.features import PSDSpec, TICSpec
from ..vibration.model import VehicleModel, load_vehicle_model, model_from_dict
from .estimators import PNN, LogisticClassifier, PairwiseVoting, SVMClassifier
from .features import SegmentFeatures, psd_features, tic_features

if TYPE_CHECKING:
    from .pipeline import TrainOptions


class ClassifierMethod:
    """Base: subclasses set ``name``, ``estimators`` (estimator kinds a model file may hold)
    and ``tune_help``, and implement the hooks below."""

    name = ""
    estimators: tuple[str, ...] = ()
    tune_help = ""

    def feature_definition(self, opts: "TrainOptions") -> dict[str, Any]:
        raise UsageError(f"method {self.name} has no feature definition")

    def vehicle(self, features: dict[str, Any]) -> VehicleModel | None:
        """The vehicle model a feature definition carries (TIC only)."""
        return None

    def extract(self, log: Log, features: dict[str, Any], label_from: str | None,
                vehicle: VehicleModel | None = None) -> SegmentFeatures:
        raise UsageError(f"method {self.name} cannot extract features")

    def make_estimator(self, opts: "TrainOptions") -> Any:
        raise UsageError(f"method {self.name} has no estimator")

    def tunables(self, opts: "TrainOptions", estimator: Any) -> dict[str, Any]:
        return {"smooth": opts.smooth}

    def check_features(self, features: dict[str, Any]) -> None:
        """Raise KeyError/TypeError/ValueError when a model file's definition is incomplete."""

    def options_from(self, features: dict[str, Any], tunables: dict[str, Any]) -> dict[str, Any]:
        """TrainOptions fields that reproduce a trained model (for cross-validating it)."""
        return {"smooth": tunables.get("smooth")}


class PSDMethod(ClassifierMethod):
    def feature_definition(self, opts: "TrainOptions") -> dict[str, Any]:
        if opts.speed_correction and self.name not in ("svm", "ensemble"):
            raise UsageError("speed correction is an svm and ensemble option")
        return PSDSpec(tuple(opts.channels), opts.segment_s, tuple(opts.band_hz), opts.spacing_hz,
                       stats_channels=tuple(opts.stats_channels), frequency=opts.frequency,
                       motion_features=opts.motion_features, speed_correction=opts.speed_correction).to_dict()

    def extract(self, log, features, label_from, vehicle=None):
        return psd_features(log, PSDSpec.from_dict(features), label_from)

    def check_features(self, features):
        PSDSpec.from_dict(features)

    def _psd_options(self, features: dict[str, Any]) -> dict[str, Any]:
        spec = PSDSpec.from_dict(features)
        return {"segment_s": spec.segment_s, "band_hz": spec.band_hz, "spacing_hz": spec.spacing_hz,
                "frequency": spec.frequency, "motion_features": spec.motion_features,
                "speed_correction": spec.speed_correction}


class VibrationMethod(PSDMethod):
    name = "vibration"
    estimators = ("vibration",)
    tune_help = "band, spacing, p and threshold"

    def make_estimator(self, opts):
        return PairwiseVoting(p=opts.p, threshold=opts.threshold)

    def tunables(self, opts, estimator):
        return {"smooth": opts.smooth, "band_hz": list(opts.band_hz), "spacing_hz": opts.spacing_hz,
                "p": estimator.p_, "threshold": opts.threshold}

    def options_from(self, features, tunables):
        return {**self._psd_options(features), "smooth": tunables.get("smooth"), "p": tunables["p"],
                "threshold": tunables["threshold"], "band_hz": tuple(tunables["band_hz"]),
                "spacing_hz": tunables["spacing_hz"]}


class LearnedPSDMethod(PSDMethod):
    """A scikit-learn estimator on the log-PSD features: ``c_fields`` pairs the tunables' names
    of its regularisation constants with the TrainOptions fields that set them."""

    c_fields: tuple[tuple[str, str], ...] = ()

    def tunables(self, opts, estimator):
        out = {"smooth": opts.smooth, **{k: getattr(opts, f) for k, f in self.c_fields},
               "band_hz": list(opts.band_hz), "spacing_hz": opts.spacing_hz}
        if opts.class_weight:  # written only when used, so earlier model files are unchanged
            out["class_weight"] = opts.class_weight
        return out

    def options_from(self, features, tunables):
        return {**self._psd_options(features), "smooth": tunables.get("smooth"),
                **{f: tunables[k] for k, f in self.c_fields}, "class_weight": tunables.get("class_weight")}


class SVMMethod(LearnedPSDMethod):
    name = "svm"
    estimators = ("svm",)
    tune_help = "segment length, C and smoothing"
    c_fields = (("C", "svm_c"),)

    def make_estimator(self, opts):
        return SVMClassifier(C=opts.svm_c, class_weight=opts.class_weight, covariates=int(opts.speed_correction))


class LogisticPSDMethod(LearnedPSDMethod):
    """Multinomial logistic regression on the log-PSD features (with --class-weight balanced,
    the best per-segment balanced accuracy measured on BorealTC; docs/classify.md)."""

    name = "logistic"
    estimators = ("logistic",)
    tune_help = "segment length, C and smoothing"
    c_fields = (("C", "logistic_c"),)

    def make_estimator(self, opts):
        return LogisticClassifier(C=opts.logistic_c, class_weight=opts.class_weight)


class EnsembleMethod(LearnedPSDMethod):
    """SVM and logistic regression on the same log-PSD features, probabilities multiplied
    (classify/ensemble.py); with speed correction only the SVM member uses the covariate."""

    name = "ensemble"
    estimators = ("ensemble",)
    tune_help = "segment length and smoothing"
    c_fields = (("C", "svm_c"), ("logistic_C", "logistic_c"))

    def make_estimator(self, opts):
        from .ensemble import EnsembleClassifier
        return EnsembleClassifier(svm_c=opts.svm_c, logistic_c=opts.logistic_c, class_weight=opts.class_weight,
                                  covariates=int(opts.speed_correction))


class TICMethod(ClassifierMethod):
    name = "tic"
    estimators = ("pnn",)
    tune_help = "travel per segment and smoothing (the PNN picks its kernel width itself)"

    def feature_definition(self, opts):
        d = TICSpec(segment_m=opts.segment_m).to_dict()
        d["vehicle_model"] = load_vehicle_model(opts.vehicle_model).to_dict()
        return d

    def vehicle(self, features):
        return model_from_dict(features["vehicle_model"], "vehicle_model")

    def extract(self, log, features, label_from, vehicle=None):
        return tic_features(log, TICSpec.from_dict(features), vehicle or self.vehicle(features), label_from)

    def make_estimator(self, opts):
        return PNN(sigma=opts.sigma)

    def tunables(self, opts, estimator):
        return {"smooth": opts.smooth, "sigma": estimator.sigma_, "segment_m": opts.segment_m}

    def check_features(self, features):
        TICSpec.from_dict(features)
        self.vehicle(features)

    def options_from(self, features, tunables):
        return {"smooth": tunables.get("smooth"), "segment_m": float(features["segment_m"]),
                "vehicle_model": features["vehicle_model"]}


class MCRMethod(ClassifierMethod):
    name = "mcr"
    estimators = ("logistic", "mcr-rules")
    tune_help = "feature window and smoothing"

    def feature_definition(self, opts):
        return {"kind": "mcr", "window_s": opts.mcr_window_s}

    def extract(self, log, features, label_from, vehicle=None):
        from .mcr import mcr_features
        feats = mcr_features(log, float(features["window_s"]), label_from)
        want = features.get("columns")
        if want is not None and list(feats.raw) != list(want):
            raise UsageError(f"{log.label}: MCR features {feats.raw} differ from the model's {want}")
        return feats

    def make_estimator(self, opts):
        if opts.mcr_classifier == "rules":
            from .mcr import MCRRules
            return MCRRules()
        return LogisticClassifier(class_weight=opts.class_weight)

    def tunables(self, opts, estimator):
        out = {"smooth": opts.smooth, "classifier": opts.mcr_classifier, "window_s": opts.mcr_window_s}
        if opts.class_weight:
            out["class_weight"] = opts.class_weight
        return out

    def check_features(self, features):
        float(features["window_s"])

    def options_from(self, features, tunables):
        return {"smooth": tunables.get("smooth"), "mcr_window_s": float(features["window_s"]),
                "mcr_classifier": tunables.get("classifier", "logistic"), "class_weight": tunables.get("class_weight")}


METHODS: dict[str, ClassifierMethod] = {m.name: m for m in (VibrationMethod(), TICMethod(), MCRMethod(), SVMMethod(),
                                                           LogisticPSDMethod(), EnsembleMethod())}


def method(name: str) -> ClassifierMethod:
    try:
        return METHODS[name]
    except KeyError:
        raise UsageError(f"--method must be one of {', '.join(METHODS)}") from None


def estimator_from_params(kind: str | None, params: dict[str, Any]) -> Any:
    """The estimator a model file's ``params`` describe (plain numbers only; no code runs)."""
    from ..errors import ModelFileError
    table: dict[str, Any] = {"vibration": PairwiseVoting, "pnn": PNN, "svm": SVMClassifier,
                             "logistic": LogisticClassifier}
    if kind == "mcr-rules":
        from .mcr import MCRRules
        return MCRRules.from_params(params)
    if kind == "ensemble":
        from .ensemble import EnsembleClassifier
        return EnsembleClassifier.from_params(params)
    if kind in table:
        return table[kind].from_params(params)
    raise ModelFileError(f"unknown estimator {kind!r} in model file")

