"""Estimators with fit/predict and plain-data parameters (lists of numbers, no pickles).

- ``PairwiseVoting``: Brooks & Iagnemma (chapter section 4.1): PCA by SVD, one Fisher linear
  discriminant per pair of terrains, Mahalanobis distances, conservative voting with "unknown".
- ``PNN``: probabilistic neural network (Parzen Gaussian density per class, equal priors), the
  classifier of Collins & Coyle's Terrain Input Classification.
- ``SVMClassifier``: scikit-learn SVC (RBF) trained, then stored as support vectors, dual
  coefficients, intercepts and gamma and evaluated in numpy (one-vs-one, libsvm's layout).
- ``LogisticClassifier``: scikit-learn multinomial logistic regression (standardised inputs),
  stored as coefficients.

``get_params`` returns the constructor parameters (as scikit-learn's does); ``to_params`` /
``from_params`` the fitted arrays as plain data.

Every estimator's ``scores`` are per-class numbers, larger = more likely; ``probabilities``
turns them into a distribution (used by the optional temporal smoothing).
"""

from __future__ import annotations

from itertools import combinations
from typing import Any, Sequence

import numpy as np
from scipy.special import logsumexp, softmax

from ..errors import ModelFileError, NotEnoughDataError

UNKNOWN = "unknown"


def _arr(x: Any, name: str, ndim: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelFileError(f"model parameter {name} is not numeric") from None
    if ndim is not None and a.ndim != ndim:
        raise ModelFileError(f"model parameter {name} must be {ndim}-D, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelFileError(f"model parameter {name} holds non-finite values")
    return a


def _check_fit(X: np.ndarray, y: Sequence[str]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray([str(v) for v in y], dtype=object)
    if X.ndim != 2 or X.shape[0] != y.size:
        raise ValueError("X must be (n_samples, n_features) with one label per row")
    classes = sorted(set(y.tolist()))
    if len(classes) < 2:
        raise NotEnoughDataError(f"training needs at least two terrains, got {classes}")
    return X, y, classes


class PairwiseVoting:
    method = "vibration"

    def __init__(self, p: int | None = None, variance: float = 0.9, p_max: int = 15,
                 threshold: float = 1.0) -> None:
        self.p = p
        self.variance = variance
        self.p_max = p_max
        self.threshold = threshold

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"p": self.p, "variance": self.variance, "p_max": self.p_max, "threshold": self.threshold}

    def fit(self, X: np.ndarray, y: Sequence[str]) -> "PairwiseVoting":
        X, y, classes = _check_fit(X, y)
        self.classes_ = classes
        self.mean_ = X.mean(axis=0)
        Yh = (X - self.mean_).T  # frequencies x segments, the chapter's layout
        U, S = left_singular(Yh)
        rank = int(np.sum(S > S[0] * 1e-10)) if S.size else 0
        if self.p is not None:
            p = min(int(self.p), rank)
        else:
            frac = np.cumsum(S ** 2) / np.sum(S ** 2)
            p = min(int(np.searchsorted(frac, self.variance) + 1), self.p_max, rank)
        p = max(p, 1)
        self.p_ = p
        self.U_ = U[:, :p]
        self.S_ = S[:p]
        W = self.project(X)
        self.pairs_: list[dict[str, Any]] = []
        for a, b in combinations(classes, 2):
            Wa, Wb = W[y == a], W[y == b]
            wa, wb = Wa.mean(axis=0), Wb.mean(axis=0)
            Wh = np.hstack([(Wa - wa).T / np.sqrt(len(Wa)), (Wb - wb).T / np.sqrt(len(Wb))])
            Ub, Sb = left_singular(Wh)
            keep = Sb > Sb[0] * 1e-8
            Ub, Sb = Ub[:, keep], Sb[keep]
            d = Ub @ ((Ub.T @ (wa - wb)) / Sb ** 2)  # U_b S_b^-1 S_b^-1 U_b^T (w_a - w_b)
            da, db = Wa @ d, Wb @ d
            self.pairs_.append({"a": a, "b": b, "d": d, "mean_a": float(da.mean()),
                                "sd_a": float(max(da.std(), 1e-12)), "mean_b": float(db.mean()),
                                "sd_b": float(max(db.std(), 1e-12))})
        return self._pack()

    def project(self, X: np.ndarray) -> np.ndarray:
        """W = S^-1 U^T y for each row y (after subtracting the training mean)."""
        return ((np.asarray(X, dtype=np.float64) - self.mean_) @ self.U_) / self.S_

    def _pack(self) -> "PairwiseVoting":
        """The pairs' discriminants and statistics as arrays (set by fit and from_params)."""
        idx = {c: i for i, c in enumerate(self.classes_)}
        pr = self.pairs_
        self.packed_ = (np.stack([p["d"] for p in pr], axis=1),
                        np.array([[p["mean_a"], p["mean_b"]] for p in pr]).T,
                        np.array([[p["sd_a"], p["sd_b"]] for p in pr]).T,
                        np.array([idx[p["a"]] for p in pr]), np.array([idx[p["b"]] for p in pr]))
        return self

    def votes(self, X: np.ndarray) -> np.ndarray:
        """(n, n_classes, 3): positive, negative and "unknown" votes of each class."""
        D, mean, sd, ia, ib = self.packed_
        dy = self.project(X) @ D                      # (n, n_pairs): d(y) of every pair
        ma = np.abs(dy - mean[0]) / sd[0]             # Mahalanobis distance to class a
        mb = np.abs(dy - mean[1]) / sd[1]
        unk = np.abs(ma - mb) < self.threshold
        a_wins = ~unk & (ma < mb)
        b_wins = ~unk & ~a_wins
        k = len(self.classes_)
        out = np.zeros((dy.shape[0], k, 3), dtype=np.int64)
        for j in range(D.shape[1]):
            out[:, ia[j], 0] += a_wins[:, j]
            out[:, ib[j], 1] += a_wins[:, j]
            out[:, ib[j], 0] += b_wins[:, j]
            out[:, ia[j], 1] += b_wins[:, j]
            out[:, ia[j], 2] += unk[:, j]
            out[:, ib[j], 2] += unk[:, j]
        return out

    def scores(self, X: np.ndarray) -> np.ndarray:
        v = self.votes(X)
        return (v[..., 0] - v[..., 1]).astype(np.float64)

    def probabilities(self, X: np.ndarray) -> np.ndarray:
        return softmax(self.scores(X), axis=1)

    def predict(self, X: np.ndarray) -> list[str]:
        return self.decide(self.votes(X))

    def decide(self, v: np.ndarray) -> list[str]:
        """A terrain is returned only if it has (a) more positive votes than any other class,
        (b) no negative vote, (c) more positive than "unknown" votes; else "unknown"."""
        labels = []
        for row in v:
            pos, neg, unk = row[:, 0], row[:, 1], row[:, 2]
            k = int(np.argmax(pos))
            others = np.delete(pos, k)
            ok = (others.size == 0 or pos[k] > others.max()) and neg[k] == 0 and pos[k] > unk[k]
            labels.append(self.classes_[k] if ok else UNKNOWN)
        return labels

    def to_params(self) -> dict[str, Any]:
        """Fitted parameters as plain data (the model file's ``params``)."""
        return {"classes": self.classes_, "p": self.p_, "threshold": self.threshold,
                "mean": self.mean_.tolist(), "U": self.U_.tolist(), "S": self.S_.tolist(),
                "pairs": [{**pr, "d": pr["d"].tolist()} for pr in self.pairs_]}

    @classmethod
    def from_params(cls, d: dict[str, Any]) -> "PairwiseVoting":
        try:
            m = cls(p=int(d["p"]), threshold=float(d["threshold"]))
            m.classes_ = [str(c) for c in d["classes"]]
            m.p_ = int(d["p"])
            m.mean_ = _arr(d["mean"], "mean", 1)
            m.U_ = _arr(d["U"], "U", 2)
            m.S_ = _arr(d["S"], "S", 1)
            m.pairs_ = []
            for pr in d["pairs"]:
                m.pairs_.append({"a": str(pr["a"]), "b": str(pr["b"]), "d": _arr(pr["d"], "d", 1),
                                 **{k: float(pr[k]) for k in ("mean_a", "sd_a", "mean_b", "sd_b")}})
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"vibration model parameters incomplete ({exc})") from None
        if m.U_.shape != (m.mean_.size, m.p_) or m.S_.size != m.p_:
            raise ModelFileError("vibration model: PCA matrices do not match the feature size")
        if len(m.pairs_) != len(m.classes_) * (len(m.classes_) - 1) // 2:
            raise ModelFileError("vibration model: wrong number of pairwise discriminants")
        if any(pr["d"].size != m.p_ for pr in m.pairs_) or \
                any(pr["a"] not in m.classes_ or pr["b"] not in m.classes_ for pr in m.pairs_):
            raise ModelFileError("vibration model: a discriminant does not match the classes or components")
        return m._pack()


def left_singular(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """U and S of the thin SVD A = U S V^T, from the eigen-decomposition of A A^T.

    Equivalent for PCA and the Fisher discriminant, and robust in run time: LAPACK's divide-
    and-conquer SVD was seen taking seconds on some real log-PSD matrices that eigh handles in
    milliseconds."""
    if A.shape[0] > 4 * A.shape[1]:
        from scipy.linalg import svd
        U, S, _ = svd(A, full_matrices=False, lapack_driver="gesvd")
        return U, S
    w, V = np.linalg.eigh(A @ A.T)
    order = np.argsort(w)[::-1]
    w = np.maximum(w[order], 0.0)
    return V[:, order], np.sqrt(w)


class _Standardised:
    def _fit_scaler(self, X: np.ndarray) -> np.ndarray:
        self.mu_ = X.mean(axis=0)
        self.sd_ = X.std(axis=0)
        self.sd_[self.sd_ < 1e-12] = 1.0
        return (X - self.mu_) / self.sd_

    def _scale(self, X: np.ndarray) -> np.ndarray:
        return (np.asarray(X, dtype=np.float64) - self.mu_) / self.sd_


class PNN(_Standardised):
    """Parzen-window density per class with a Gaussian kernel of width ``sigma`` (in units of
    the standardised features divided by sqrt(dim)); equal priors; the highest density wins.
    ``sigma=None`` picks it from a grid by leave-one-out accuracy on the training set."""

    method = "pnn"
    SIGMA_GRID = (0.1, 0.15, 0.2, 0.3, 0.45, 0.7, 1.0)

    def __init__(self, sigma: float | None = None) -> None:
        self.sigma = sigma

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"sigma": self.sigma}

    def fit(self, X: np.ndarray, y: Sequence[str]) -> "PNN":
        X, y, classes = _check_fit(X, y)
        self.classes_ = classes
        Z = self._fit_scaler(X)
        self.train_ = Z
        self.train_y_ = np.array([classes.index(v) for v in y], dtype=np.int64)
        self.sigma_ = float(self.sigma) if self.sigma else self._select_sigma(Z)
        return self._index_classes()

    def _select_sigma(self, Z: np.ndarray) -> float:
        sub = Z if Z.shape[0] <= 1500 else Z[np.linspace(0, Z.shape[0] - 1, 1500).astype(int)]
        ysub = self.train_y_ if Z.shape[0] <= 1500 else self.train_y_[np.linspace(0, Z.shape[0] - 1, 1500).astype(int)]
        d2 = _sqdist(sub, sub) / Z.shape[1]
        np.fill_diagonal(d2, np.inf)
        best, best_acc = self.SIGMA_GRID[0], -1.0
        for s in self.SIGMA_GRID:
            logk = -d2 / (2 * s * s)
            dens = np.stack([logsumexp(logk[:, ysub == c], axis=1) - np.log(max(1, np.sum(ysub == c)))
                             for c in range(len(self.classes_))], axis=1)
            acc = float(np.mean(np.argmax(dens, axis=1) == ysub))
            if acc > best_acc + 1e-9:
                best, best_acc = s, acc
        return float(best)

    def _index_classes(self) -> "PNN":
        """Training rows sorted by class, their squared norms and each class's slice (set by
        fit and from_params, so prediction never changes the object)."""
        order = np.argsort(self.train_y_, kind="stable")
        self.train_, self.train_y_ = self.train_[order], self.train_y_[order]
        self.sq_ = (self.train_ * self.train_).sum(1)
        edges = np.searchsorted(self.train_y_, np.arange(len(self.classes_) + 1))
        self.slices_ = [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
        return self

    def log_density(self, X: np.ndarray) -> np.ndarray:
        slices = self.slices_
        Z = self._scale(X)
        d2 = np.maximum((Z * Z).sum(1)[:, None] + self.sq_[None, :] - 2 * Z @ self.train_.T, 0.0)
        logk = d2 * (-1.0 / (2 * self.sigma_ ** 2 * self.train_.shape[1]))
        out = np.empty((Z.shape[0], len(slices)))
        for c, sl in enumerate(slices):
            block = logk[:, sl]
            m = block.max(axis=1, keepdims=True)
            out[:, c] = (m[:, 0] + np.log(np.exp(block - m).sum(axis=1))) - np.log(sl.stop - sl.start)
        return out

    def scores(self, X: np.ndarray) -> np.ndarray:
        return self.probabilities(X)

    def probabilities(self, X: np.ndarray) -> np.ndarray:
        return softmax(self.log_density(X), axis=1)

    def predict(self, X: np.ndarray) -> list[str]:
        return [self.classes_[k] for k in np.argmax(self.log_density(X), axis=1)]

    def to_params(self) -> dict[str, Any]:
        """Fitted parameters as plain data (the model file's ``params``)."""
        return {"classes": self.classes_, "sigma": self.sigma_, "mu": self.mu_.tolist(),
                "sd": self.sd_.tolist(), "train": self.train_.tolist(), "train_y": self.train_y_.tolist()}

    @classmethod
    def from_params(cls, d: dict[str, Any]) -> "PNN":
        try:
            m = cls(sigma=float(d["sigma"]))
            m.classes_ = [str(c) for c in d["classes"]]
            m.sigma_ = float(d["sigma"])
            m.mu_, m.sd_ = _arr(d["mu"], "mu", 1), _arr(d["sd"], "sd", 1)
            m.train_ = _arr(d["train"], "train", 2)
            m.train_y_ = np.asarray(d["train_y"], dtype=np.int64)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"PNN model parameters incomplete ({exc})") from None
        if m.train_.shape[1] != m.mu_.size or m.train_y_.size != m.train_.shape[0] or \
                set(np.unique(m.train_y_)) != set(range(len(m.classes_))) or m.sigma_ <= 0:
            raise ModelFileError("PNN model: inconsistent training set")
        return m._index_classes()


def _sqdist(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.maximum((A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2 * A @ B.T, 0.0)


def within_class_slopes(X: np.ndarray, V: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n_cov, n_feat) pooled within-class least-squares slopes of every column of X on the
    covariates V: each class keeps its own mean (so the terrain's level is not what is fitted,
    as in an analysis of covariance) and all classes share the slope of the feature on V."""
    Xc, Vc = X.copy(), V.copy()
    for c in np.unique(y):
        m = y == c
        Xc[m] -= Xc[m].mean(axis=0)
        Vc[m] -= Vc[m].mean(axis=0)
    if not np.any(np.abs(Vc) > 1e-12):  # no covariate varies within any class: nothing to fit
        return np.zeros((V.shape[1], X.shape[1]))
    return np.linalg.lstsq(Vc, Xc, rcond=None)[0]


class SVMClassifier(_Standardised):
    """``covariates`` > 0: the last columns of X are covariates (the log track speed of speed
    correction), not features: fit learns each feature's within-class slope on them
    (within_class_slopes) and the SVM sees the features minus slope times covariate, in fit and
    in prediction alike. ``class_weight="balanced"`` weights each terrain's errors by the
    inverse of its segment count (training only; prediction is unchanged)."""

    method = "svm"

    def __init__(self, C: float = 10.0, gamma: float | str = "scale", class_weight: str | None = None,
                 covariates: int = 0) -> None:
        self.C = C
        self.gamma = gamma
        self.class_weight = class_weight
        self.covariates = int(covariates)

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"C": self.C, "gamma": self.gamma, "class_weight": self.class_weight, "covariates": self.covariates}

    def _corrected(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        k = self.covariates
        return X if k == 0 else X[:, :-k] - X[:, -k:] @ self.slopes_

    def fit(self, X: np.ndarray, y: Sequence[str]) -> "SVMClassifier":
        from sklearn.svm import SVC
        X, y, classes = _check_fit(X, y)
        k = self.covariates
        self.slopes_ = within_class_slopes(X[:, :-k], X[:, -k:], y) if k else np.zeros((0, X.shape[1]))
        Z = self._fit_scaler(self._corrected(X))
        svc = SVC(C=self.C, kernel="rbf", gamma=self.gamma, decision_function_shape="ovo",
                  class_weight=self.class_weight)
        svc.fit(Z, y.astype(str))
        self.classes_ = [str(c) for c in svc.classes_]
        self.sv_ = svc.support_vectors_.copy()
        self.dual_ = svc.dual_coef_.copy()
        self.intercept_ = svc.intercept_.copy()
        if len(self.classes_) == 2:
            # scikit-learn flips the sign of a binary SVC (positive = second class); store
            # libsvm's convention (positive = first class of the pair) like the multi-class case.
            self.dual_ = -self.dual_
            self.intercept_ = -self.intercept_
        self.n_support_ = svc.n_support_.astype(np.int64).copy()
        self.gamma_ = float(svc._gamma)
        return self

    def decision(self, X: np.ndarray) -> np.ndarray:
        """One-vs-one decision values in libsvm's pair order (0,1), (0,2), ..., (1,2), ..."""
        Z = self._scale(self._corrected(X))
        K = np.exp(-self.gamma_ * _sqdist(Z, self.sv_))
        starts = np.concatenate([[0], np.cumsum(self.n_support_)])
        k = len(self.classes_)
        out = np.zeros((Z.shape[0], k * (k - 1) // 2))
        p = 0
        for i in range(k):
            for j in range(i + 1, k):
                si = slice(starts[i], starts[i + 1])
                sj = slice(starts[j], starts[j + 1])
                out[:, p] = K[:, si] @ self.dual_[j - 1, si] + K[:, sj] @ self.dual_[i, sj] + self.intercept_[p]
                p += 1
        return out

    def scores(self, X: np.ndarray) -> np.ndarray:
        dec = self.decision(X)
        k = len(self.classes_)
        votes = np.zeros((dec.shape[0], k))
        p = 0
        for i in range(k):
            for j in range(i + 1, k):
                votes[:, i] += dec[:, p] > 0
                votes[:, j] += dec[:, p] <= 0
                p += 1
        return votes / max(1, k - 1)

    def probabilities(self, X: np.ndarray) -> np.ndarray:
        return softmax(4.0 * self.scores(X), axis=1)

    def predict(self, X: np.ndarray) -> list[str]:
        return [self.classes_[k] for k in np.argmax(self.scores(X), axis=1)]

    def to_params(self) -> dict[str, Any]:
        """Fitted parameters as plain data (the model file's ``params``)."""
        return {"classes": self.classes_, "C": self.C, "gamma": self.gamma_, "mu": self.mu_.tolist(),
                "sd": self.sd_.tolist(), "support_vectors": self.sv_.tolist(),
                "dual_coef": self.dual_.tolist(), "intercept": self.intercept_.tolist(),
                "n_support": self.n_support_.tolist(),
                # written only when used, so model files without them are unchanged
                **({"class_weight": self.class_weight} if self.class_weight else {}),
                **({"covariate_slopes": self.slopes_.tolist()} if self.covariates else {})}

    @classmethod
    def from_params(cls, d: dict[str, Any]) -> "SVMClassifier":
        try:
            slopes = _arr(d["covariate_slopes"], "covariate_slopes", 2) if "covariate_slopes" in d else None
            m = cls(C=float(d["C"]), gamma=float(d["gamma"]), class_weight=d.get("class_weight"),
                    covariates=0 if slopes is None else slopes.shape[0])
            m.slopes_ = np.zeros((0, len(d["mu"]))) if slopes is None else slopes
            m.classes_ = [str(c) for c in d["classes"]]
            m.gamma_ = float(d["gamma"])
            m.mu_, m.sd_ = _arr(d["mu"], "mu", 1), _arr(d["sd"], "sd", 1)
            m.sv_ = _arr(d["support_vectors"], "support_vectors", 2)
            m.dual_ = _arr(d["dual_coef"], "dual_coef", 2)
            m.intercept_ = _arr(d["intercept"], "intercept", 1)
            m.n_support_ = np.asarray(d["n_support"], dtype=np.int64)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"SVM model parameters incomplete ({exc})") from None
        k = len(m.classes_)
        if m.n_support_.size != k or m.n_support_.sum() != m.sv_.shape[0] or \
                m.dual_.shape != (k - 1, m.sv_.shape[0]) or m.intercept_.size != k * (k - 1) // 2 \
                or m.sv_.shape[1] != m.mu_.size or m.slopes_.shape[1] != m.mu_.size:
            raise ModelFileError("SVM model: support vectors, coefficients and classes do not match")
        return m


class LogisticClassifier(_Standardised):
    method = "logistic"

    def __init__(self, C: float = 1.0, class_weight: str | None = None) -> None:
        self.C = C
        self.class_weight = class_weight

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"C": self.C, "class_weight": self.class_weight}

    def fit(self, X: np.ndarray, y: Sequence[str]) -> "LogisticClassifier":
        from sklearn.linear_model import LogisticRegression
        X, y, classes = _check_fit(X, y)
        Z = self._fit_scaler(X)
        lr = LogisticRegression(C=self.C, max_iter=2000, class_weight=self.class_weight)
        lr.fit(Z, y.astype(str))
        self.classes_ = [str(c) for c in lr.classes_]
        coef, icpt = lr.coef_, lr.intercept_
        if coef.shape[0] == 1:  # binary: sklearn keeps one row for the second class
            coef = np.vstack([-coef / 2, coef / 2])
            icpt = np.array([-icpt[0] / 2, icpt[0] / 2])
        self.coef_, self.icpt_ = coef, icpt
        return self

    def scores(self, X: np.ndarray) -> np.ndarray:
        return self.probabilities(X)

    def probabilities(self, X: np.ndarray) -> np.ndarray:
        return softmax(self._scale(X) @ self.coef_.T + self.icpt_, axis=1)

    def predict(self, X: np.ndarray) -> list[str]:
        return [self.classes_[k] for k in np.argmax(self.probabilities(X), axis=1)]

    def to_params(self) -> dict[str, Any]:
        """Fitted parameters as plain data (the model file's ``params``)."""
        return {"classes": self.classes_, "C": self.C, "mu": self.mu_.tolist(), "sd": self.sd_.tolist(),
                "coef": self.coef_.tolist(), "intercept": self.icpt_.tolist()}

    @classmethod
    def from_params(cls, d: dict[str, Any]) -> "LogisticClassifier":
        try:
            m = cls(C=float(d["C"]))
            m.classes_ = [str(c) for c in d["classes"]]
            m.mu_, m.sd_ = _arr(d["mu"], "mu", 1), _arr(d["sd"], "sd", 1)
            m.coef_, m.icpt_ = _arr(d["coef"], "coef", 2), _arr(d["intercept"], "intercept", 1)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"logistic model parameters incomplete ({exc})") from None
        if m.coef_.shape != (len(m.classes_), m.mu_.size) or m.icpt_.size != len(m.classes_):
            raise ModelFileError("logistic model: coefficients do not match classes/features")
        return m


ESTIMATORS = {"vibration": PairwiseVoting, "pnn": PNN, "svm": SVMClassifier, "logistic": LogisticClassifier}
