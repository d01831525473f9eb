"""The ``ensemble`` estimator: an RBF SVM and a multinomial logistic regression fitted on the
same log-PSD features, combined by the normalised geometric mean of their class probabilities
(a product of experts: a terrain must be likely under both). With speed correction the SVM
removes the features' within-terrain dependence on log track speed (its ``covariates``) and
the logistic regression reads the features as they are, so the two members err differently:
on BorealTC the SVM moves less with speed and the balanced logistic regression holds the
minority terrains (docs/classify.md, third pass)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ModelFileError
from .estimators import LogisticClassifier, SVMClassifier, _check_fit

FLOOR = 1e-3  # as the smoothing's emission floor: one member's near-zero does not veto alone


class EnsembleClassifier:
    method = "ensemble"

    def __init__(self, svm_c: float = 10.0, logistic_c: float = 0.1, class_weight: str | None = None,
                 covariates: int = 0) -> None:
        self.svm_c = svm_c
        self.logistic_c = logistic_c
        self.class_weight = class_weight
        self.covariates = int(covariates)

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"svm_c": self.svm_c, "logistic_c": self.logistic_c, "class_weight": self.class_weight,
                "covariates": self.covariates}

    def _plain(self, X: np.ndarray) -> np.ndarray:
        """The features without the covariate columns (what the logistic member reads)."""
        X = np.asarray(X, dtype=np.float64)
        return X if self.covariates == 0 else X[:, :-self.covariates]

    def fit(self, X: np.ndarray, y: Sequence[str]) -> EnsembleClassifier:
        X, y, _ = _check_fit(X, y)
        self.svm_ = SVMClassifier(C=self.svm_c, class_weight=self.class_weight, covariates=self.covariates).fit(X, y)
        self.logistic_ = LogisticClassifier(C=self.logistic_c, class_weight=self.class_weight).fit(self._plain(X), y)
        return self._check()

    def _check(self) -> EnsembleClassifier:
        if list(self.svm_.classes_) != list(self.logistic_.classes_):
            raise ModelFileError("ensemble members have different classes")
        if self.logistic_.mu_.size + self.covariates != self.svm_.mu_.size + self.svm_.covariates:
            raise ModelFileError("ensemble members read different features")
        self.classes_ = list(self.svm_.classes_)
        self.mu_ = self.logistic_.mu_  # the width check: mu_ plus the covariates
        return self

    def probabilities(self, X: np.ndarray) -> np.ndarray:
        log_p = 0.5 * (np.log(np.maximum(self.svm_.probabilities(X), FLOOR))
                       + np.log(np.maximum(self.logistic_.probabilities(self._plain(X)), FLOOR)))
        p = np.exp(log_p - log_p.max(axis=1, keepdims=True))
        return p / p.sum(axis=1, keepdims=True)

    def scores(self, X: np.ndarray) -> np.ndarray:
        return self.probabilities(X)

    def predict(self, X: np.ndarray) -> list[str]:
        return [self.classes_[k] for k in np.argmax(self.probabilities(X), axis=1)]

    def to_params(self) -> dict[str, Any]:
        """Fitted parameters as plain data: each member's own parameters."""
        return {"classes": self.classes_, "covariates": self.covariates,
                "svm": {"estimator": "svm", **self.svm_.to_params()},
                "logistic": {"estimator": "logistic", **self.logistic_.to_params()}}

    @classmethod
    def from_params(cls, d: dict[str, Any]) -> EnsembleClassifier:
        try:
            svm = SVMClassifier.from_params({k: v for k, v in d["svm"].items() if k != "estimator"})
            lr = LogisticClassifier.from_params({k: v for k, v in d["logistic"].items() if k != "estimator"})
            m = cls(svm.C, lr.C, svm.class_weight, int(d["covariates"]))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ModelFileError(f"ensemble model parameters incomplete ({exc})") from None
        if svm.covariates != m.covariates or [str(c) for c in d["classes"]] != list(svm.classes_):
            raise ModelFileError("ensemble model: members and classes do not match")
        m.svm_, m.logistic_ = svm, lr
        return m._check()
