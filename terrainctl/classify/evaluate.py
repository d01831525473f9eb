"""Scoring a classifier the way the chapter's Table 3 does: a confusion matrix whose columns are
the returned labels plus "unknown", accuracy over all segments, the unknown rate, and per returned
label the confidence given equal priors,

    conf(L) = (C[L, L] / n_L) / sum_a (C[a, L] / n_a),

i.e. the probability that the terrain really is L when L is returned, if every terrain were
equally likely a priori. Weighted accuracy is Collins & Coyle's: accuracy divided by the share
of test segments that carry a terrain signature (1 when every segment does).

Accuracy over segments lets a terrain with many segments (or one long run) carry the score, so
two guards are reported beside it: balanced accuracy (mean recall over the terrains present)
and, when each segment's run is given, run-balanced accuracy (mean over runs of the share of the
run's segments classified right).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .estimators import UNKNOWN


@dataclass(frozen=True)
class Evaluation:
    labels: list[str]            # rows (actual terrains)
    columns: list[str]           # returned labels: labels + "unknown"
    matrix: list[list[int]]
    accuracy: float
    unknown_rate: float
    per_class: dict[str, dict[str, Any]]
    weighted_accuracy: float
    signature_share: float
    n: int
    balanced_accuracy: float = float("nan")
    run_balanced_accuracy: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"accuracy": self.accuracy, "balanced_accuracy": self.balanced_accuracy,
                "run_balanced_accuracy": self.run_balanced_accuracy, "unknown_rate": self.unknown_rate,
                "weighted_accuracy": self.weighted_accuracy, "signature_share": self.signature_share,
                "n_segments": self.n,
                "confusion": {"labels": self.labels, "columns": self.columns, "matrix": self.matrix},
                "per_class": self.per_class}

    def table(self) -> str:
        w = max(8, *(len(c) for c in self.columns + self.labels)) + 1
        head = "actual \\ classified".ljust(w + 4) + "".join(c.rjust(w) for c in self.columns) + "total".rjust(w)
        rows = [head]
        for lab, row in zip(self.labels, self.matrix):
            rows.append(lab.ljust(w + 4) + "".join(str(v).rjust(w) for v in row) + str(sum(row)).rjust(w))
        return "\n".join(rows)


def evaluate(actual: Sequence[str], predicted: Sequence[str], labels: Sequence[str] | None = None,
             signature: Sequence[bool] | None = None, runs: Sequence[str] | None = None) -> Evaluation:
    actual = [str(a) for a in actual]
    predicted = [str(p) for p in predicted]
    if len(actual) != len(predicted):
        raise ValueError("actual and predicted differ in length")
    labs = list(labels) if labels is not None else sorted(set(actual))
    extra = sorted(set(predicted) - set(labs) - {UNKNOWN})
    cols = labs + extra + [UNKNOWN]
    ri = {lab: i for i, lab in enumerate(labs)}
    ci = {c: i for i, c in enumerate(cols)}
    M = np.zeros((len(labs), len(cols)), dtype=np.int64)
    for a, p in zip(actual, predicted):
        if a in ri:
            M[ri[a], ci.get(p, ci[UNKNOWN])] += 1
    n = int(M.sum())
    correct = int(sum(M[ri[lab], ci[lab]] for lab in labs))
    acc = correct / n if n else float("nan")
    unk = float(M[:, -1].sum() / n) if n else float("nan")
    n_row = M.sum(axis=1)
    rate = M / np.maximum(n_row[:, None], 1)
    per: dict[str, dict[str, Any]] = {}
    for lab in labs:
        i, j = ri[lab], ci[lab]
        returned = int(M[:, j].sum())
        col_rates = float(rate[:, j].sum())
        per[lab] = {
            "n": int(n_row[i]),
            "recall": float(M[i, j] / n_row[i]) if n_row[i] else None,
            "unknown": float(M[i, -1] / n_row[i]) if n_row[i] else None,
            "returned": returned,
            "precision": float(M[i, j] / returned) if returned else None,
            "confidence_equal_priors": float(rate[i, j] / col_rates) if col_rates > 0 else None,
        }
    share = float(np.mean(signature)) if signature is not None and len(signature) else 1.0
    recalls = [v["recall"] for v in per.values() if v["recall"] is not None]
    balanced = float(np.mean(recalls)) if recalls else float("nan")
    run_bal = None
    if runs is not None:
        if len(runs) != len(actual):
            raise ValueError("runs and actual differ in length")
        hit = np.array([a == p for a, p in zip(actual, predicted)], dtype=np.float64)
        run_arr = np.asarray([str(r) for r in runs], dtype=object)
        run_bal = float(np.mean([hit[run_arr == r].mean() for r in dict.fromkeys(run_arr.tolist())])) if n else None
    return Evaluation(labs, cols, M.tolist(), acc, unk, per,
                      acc / share if share > 0 else float("nan"), share, n, balanced, run_bal)


def evaluate_segments(segments: Sequence[dict], model_labels: Sequence[str]) -> Evaluation:
    """Score classified segments (dicts with ``run``, ``label`` and ``truth``, the label from
    ``--label-from``; None where unknown) against the model's classes."""
    scored = [s for s in segments if s["truth"] is not None]
    labels = sorted(set(model_labels) | {s["truth"] for s in scored})
    return evaluate([s["truth"] for s in scored], [s["label"] for s in scored], labels,
                    runs=[s["run"] for s in scored])
