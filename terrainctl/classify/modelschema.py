"""The full schema of a classifier model file, checked with pydantic before anything is built.

Types are strict (``version: 1.0`` or ``true`` is not the integer 1, a number is never a
string), numbers finite and in range, lists bounded and matrices rectangular, and the arrays of
each estimator agree in shape with each other, with the labels and with the method (a ``tic``
model holds a PNN, an ``svm`` model an SVM, ...). The loaders in estimators.py then only
convert. Extra keys in ``features``, ``tunables``, ``provenance`` and ``params`` are kept (a
later version may add some; the checksum covers them all).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Optional, Union

from pydantic import (BaseModel, ConfigDict, Field, StrictFloat, StrictInt, StrictStr,
                      ValidationError, model_validator)

from ..errors import ModelFileError

MAX_LABELS = 64
MAX_DIM = 100_000          # features per segment
MAX_ROWS = 1_000_000       # training rows / support vectors
MAX_TEXT = 1_000

Version = Annotated[StrictInt, Field(ge=1, le=1)]   # strict: 1.0 and true are not 1
Num = Annotated[Union[StrictInt, StrictFloat], Field(allow_inf_nan=False)]
Pos = Annotated[Union[StrictInt, StrictFloat], Field(allow_inf_nan=False, gt=0)]
Count = Annotated[StrictInt, Field(ge=0, le=MAX_ROWS)]
Text = Annotated[StrictStr, Field(max_length=MAX_TEXT)]
Label = Annotated[StrictStr, Field(min_length=1, max_length=200)]
Vec = Annotated[list[Num], Field(max_length=MAX_DIM)]
Mat = Annotated[list[Vec], Field(max_length=MAX_ROWS)]

# method -> the estimator kinds train() makes for it
ESTIMATORS_OF = {"vibration": ("vibration",), "svm": ("svm",), "logistic": ("logistic",),
                 "ensemble": ("ensemble",), "tic": ("pnn",),
                 "mcr": ("logistic", "mcr-rules")}


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True)


def _cols(m: list[list[Any]], name: str) -> int:
    widths = {len(r) for r in m}
    if len(widths) > 1:
        raise ValueError(f"{name} rows differ in length")
    return widths.pop() if widths else 0


def _need(cond: bool, message: str) -> None:
    if not cond:
        raise ValueError(message)


class PSDFeatures(_Open):
    kind: Literal["logpsd"]
    channels: Annotated[list[Label], Field(min_length=1, max_length=64)]
    segment_s: Pos
    band_hz: Annotated[list[Num], Field(min_length=2, max_length=2)]
    spacing_hz: Pos
    nperseg: Optional[Annotated[StrictInt, Field(ge=8, le=1 << 24)]] = None
    rate_hz: Optional[Pos] = None
    stats_channels: Annotated[list[Label], Field(max_length=64)] = []

    @model_validator(mode="after")
    def _band(self) -> "PSDFeatures":
        _need(0 <= self.band_hz[0] < self.band_hz[1], "band_hz must be [low, high] with 0 <= low < high")
        _need(self.segment_s <= 86_400, "segment_s longer than a day")
        return self


class TransferFunction(_Open):
    num: Annotated[list[Num], Field(min_length=1, max_length=16)]
    den: Annotated[list[Num], Field(min_length=1, max_length=16)]


class VehicleModel(_Open):
    schema_: Literal["terrainctl.vehicle_model"] = Field(alias="schema")
    version: Version
    name: Text
    G1: TransferFunction
    G2: TransferFunction
    G3: TransferFunction
    wheelbase_m: Pos
    track_m: Pos


class TICFeatures(_Open):
    kind: Literal["tic"]
    segment_m: Pos
    window_m: Pos
    n_grid: Annotated[list[Pos], Field(min_length=2, max_length=2)]
    n_points: Annotated[StrictInt, Field(ge=2, le=4096)]
    vertical: Label
    roll: Label
    vehicle_model: VehicleModel

    @model_validator(mode="after")
    def _grid(self) -> "TICFeatures":
        _need(self.n_grid[0] < self.n_grid[1], "n_grid must be [low, high] with low < high")
        return self


class MCRFeatures(_Open):
    kind: Literal["mcr"]
    window_s: Pos
    columns: Annotated[list[Label], Field(max_length=4096)] = []


class _Params(_Open):
    classes: Annotated[list[Label], Field(min_length=1, max_length=MAX_LABELS)]


class Pair(_Open):
    a: Label
    b: Label
    d: Vec
    mean_a: Num
    sd_a: Annotated[Num, Field(ge=0)]
    mean_b: Num
    sd_b: Annotated[Num, Field(ge=0)]


class VibrationParams(_Params):
    estimator: Literal["vibration"]
    p: Annotated[StrictInt, Field(ge=1, le=MAX_DIM)]
    threshold: Num
    mean: Vec
    U: Mat
    S: Vec
    pairs: Annotated[list[Pair], Field(max_length=MAX_LABELS * MAX_LABELS)]

    @model_validator(mode="after")
    def _shapes(self) -> "VibrationParams":
        _need(len(self.U) == len(self.mean) and _cols(self.U, "U") == self.p and len(self.S) == self.p,
              "U must be len(mean) x p and S of length p")
        k = len(self.classes)
        _need(len(self.pairs) == k * (k - 1) // 2, "one pair per two classes")
        for pr in self.pairs:
            _need(pr.a in self.classes and pr.b in self.classes and pr.a != pr.b,
                  "pair classes must be two of the model's classes")
            _need(len(pr.d) == self.p, "pair direction d must have p entries")
        return self


class PNNParams(_Params):
    estimator: Literal["pnn"]
    sigma: Pos
    mu: Vec
    sd: Vec
    train: Mat
    train_y: Annotated[list[Count], Field(max_length=MAX_ROWS)]

    @model_validator(mode="after")
    def _shapes(self) -> "PNNParams":
        n = len(self.mu)
        _need(len(self.sd) == n and _cols(self.train, "train") == n, "mu, sd and train columns must agree")
        _need(len(self.train_y) == len(self.train) > 0, "one class index per training row")
        _need(set(self.train_y) == set(range(len(self.classes))), "train_y must index every class")
        return self


class SVMParams(_Params):
    estimator: Literal["svm"]
    C: Pos
    gamma: Pos
    mu: Vec
    sd: Vec
    support_vectors: Mat
    dual_coef: Mat
    intercept: Vec
    n_support: Annotated[list[Count], Field(max_length=MAX_LABELS)]
    class_weight: Literal["balanced"] | None = None
    covariate_slopes: Annotated[list[Vec], Field(min_length=1, max_length=16)] | None = None

    @model_validator(mode="after")
    def _shapes(self) -> "SVMParams":
        n, k, nsv = len(self.mu), len(self.classes), len(self.support_vectors)
        _need(self.covariate_slopes is None or _cols(self.covariate_slopes, "covariate_slopes") == n,
              "covariate_slopes must be covariates x features")
        _need(len(self.sd) == n and _cols(self.support_vectors, "support_vectors") == n,
              "mu, sd and support vector columns must agree")
        _need(len(self.n_support) == k and sum(self.n_support) == nsv, "n_support must count the support vectors per class")
        _need(len(self.dual_coef) == k - 1 and _cols(self.dual_coef, "dual_coef") == nsv,
              "dual_coef must be (classes - 1) x support vectors")
        _need(len(self.intercept) == k * (k - 1) // 2, "one intercept per two classes")
        return self


class LogisticParams(_Params):
    estimator: Literal["logistic"]
    C: Pos
    mu: Vec
    sd: Vec
    coef: Mat
    intercept: Vec

    @model_validator(mode="after")
    def _shapes(self) -> "LogisticParams":
        n = len(self.mu)
        _need(len(self.sd) == n and len(self.coef) == len(self.classes) and _cols(self.coef, "coef") == n
              and len(self.intercept) == len(self.classes), "coef must be classes x features, one intercept per class")
        return self


class EnsembleParams(_Params):
    estimator: Literal["ensemble"]
    covariates: Annotated[StrictInt, Field(ge=0, le=16)]
    svm: SVMParams
    logistic: LogisticParams

    @model_validator(mode="after")
    def _members(self) -> EnsembleParams:
        _need(self.svm.classes == self.classes == self.logistic.classes, "ensemble members must share the classes")
        _need(len(self.svm.covariate_slopes or []) == self.covariates, "the svm member must hold one slope row per covariate")
        _need(len(self.logistic.mu) == len(self.svm.mu), "ensemble members must read the same features")
        return self


class Rule(_Open):
    kind: Text
    columns: Annotated[list[Label], Field(max_length=64)]
    index: Annotated[list[Count], Field(max_length=64)]
    sign: Num
    threshold: Num
    label: Label


class MCRRulesParams(_Params):
    estimator: Literal["mcr-rules"]
    columns: Annotated[list[Label], Field(max_length=4096)]
    rules: Annotated[list[Rule], Field(max_length=1024)]
    curve_index: Annotated[list[Count], Field(max_length=4096)]
    curve_classes: Annotated[list[Label], Field(max_length=MAX_LABELS)]
    mu: Vec
    sd: Vec
    centroids: Mat

    @model_validator(mode="after")
    def _shapes(self) -> "MCRRulesParams":
        n = len(self.curve_index)
        _need(len(self.mu) == n and len(self.sd) == n and _cols(self.centroids, "centroids") == n
              and len(self.centroids) == len(self.curve_classes), "curve statistics must agree in length")
        _need(all(i < len(self.columns) for i in self.curve_index), "curve_index beyond the columns")
        _need(set(self.curve_classes) <= set(self.classes), "curve classes must be model classes")
        for r in self.rules:
            _need(all(i < len(self.columns) for i in r.index) and r.label in self.classes,
                  "rule refers to an unknown column or label")
        return self


Params = Annotated[Union[VibrationParams, PNNParams, SVMParams, LogisticParams, MCRRulesParams, EnsembleParams],
                   Field(discriminator="estimator")]
Features = Annotated[Union[PSDFeatures, TICFeatures, MCRFeatures], Field(discriminator="kind")]
FEATURE_KIND = {"vibration": "logpsd", "svm": "logpsd", "logistic": "logpsd", "ensemble": "logpsd", "tic": "tic",
                "mcr": "mcr"}


class ClassifierDoc(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    schema_: Literal["terrainctl.classifier"] = Field(alias="schema")
    version: Version
    method: Literal["vibration", "tic", "mcr", "svm", "logistic", "ensemble"]
    labels: Annotated[list[Label], Field(min_length=1, max_length=MAX_LABELS)]
    features: Features
    tunables: dict[str, Any]
    provenance: dict[str, Any]
    params: Params
    sha256: Annotated[StrictStr, Field(pattern=r"^[0-9a-f]{64}$")]

    @model_validator(mode="after")
    def _consistent(self) -> "ClassifierDoc":
        _need(len(set(self.labels)) == len(self.labels), "labels must be distinct")
        _need(self.params.estimator in ESTIMATORS_OF[self.method],
              f"method {self.method} is not made with a {self.params.estimator!r} estimator")
        _need(self.features.kind == FEATURE_KIND[self.method],
              f"method {self.method} does not use {self.features.kind!r} features")
        _need(list(self.params.classes) == list(self.labels), "labels and the estimator's classes differ")
        smooth = self.tunables.get("smooth")
        _need(smooth is None or smooth == "run" or (isinstance(smooth, float) and 0.0 < smooth < 1.0),
              'tunables.smooth must be null, "run" or a probability in (0, 1)')
        return self


def _where(err: dict[str, Any]) -> str:
    loc = []
    for part in err.get("loc", ()):
        if isinstance(part, int):
            loc.append(f"[{part}]")
        elif part in ("VibrationParams", "PNNParams", "SVMParams", "LogisticParams", "MCRRulesParams", "EnsembleParams",
                      "PSDFeatures", "TICFeatures", "MCRFeatures") or "-" in str(part) or part in (
                      "vibration", "pnn", "svm", "logistic", "mcr-rules", "ensemble", "logpsd", "tic", "mcr"):
            continue
        else:
            loc.append(("." if loc else "") + str(part))
    return "".join(loc) or "document"


def validate_classifier(doc: Any, where: str) -> None:
    """Raise ModelFileError naming the first field that breaks the schema."""
    try:
        ClassifierDoc.model_validate(doc)
    except ValidationError as exc:
        errs = exc.errors(include_url=False)
        first = errs[0]
        msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
        more = f" (and {len(errs) - 1} more problem(s))" if len(errs) > 1 else ""
        raise ModelFileError(f"{where}: invalid model file: {_where(first)}: {msg}{more}") from None
