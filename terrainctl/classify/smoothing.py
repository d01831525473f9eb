"""Optional temporal smoothing over consecutive segments of one run (an HMM with a sticky
transition model, as the chapter suggests): the terrain stays the same from one segment to the
next with probability ``p_stay`` and otherwise changes to any other terrain uniformly. The
per-segment class probabilities act as emission likelihoods (equal priors); forward-backward
gives the smoothed posteriors. Off by default.

``p_stay = "run"`` (WHOLE_RUN) is the limit P -> 1 for a run known to hold one terrain (each
BorealTC log is driven on one surface): every segment of the run and side gets the normalised
geometric mean of all its segments' probabilities (floored, as the HMM's emissions are), so the
run is labelled once, by all of its evidence. The label is the product's (the HMM's at P -> 1);
the n-th root keeps the scores from becoming certainties on long runs."""

from __future__ import annotations

import numpy as np

WHOLE_RUN = "run"


def parse_smooth(value: object) -> float | str | None:
    """A smoothing setting from the command line or a model file: None (off), a probability
    of staying in (0, 1), or "run"; raises ValueError otherwise."""
    if value is None:
        return None
    if isinstance(value, str) and value.strip().lower() == WHOLE_RUN:
        return WHOLE_RUN
    if isinstance(value, bool):
        raise TypeError(f"not a smoothing setting: {value!r}")
    p = float(value)  # ValueError for other text
    if not 0.0 < p < 1.0:
        raise ValueError(f"probability of staying {p} not in (0, 1)")
    return p


def smooth(prob: np.ndarray, p_stay: float | str, floor: float = 1e-3) -> np.ndarray:
    """Posteriors of one run and side's consecutive segments under ``p_stay`` (see module)."""
    if p_stay == WHOLE_RUN:
        return whole_run_probabilities(prob, floor)
    return smooth_probabilities(prob, float(p_stay), floor)


def whole_run_probabilities(prob: np.ndarray, floor: float = 1e-3) -> np.ndarray:
    """Every row the normalised geometric mean of all rows (computed as a log-mean)."""
    prob = np.asarray(prob, dtype=np.float64)
    if prob.shape[0] == 0:
        return prob
    logp = np.log(np.maximum(prob, floor)).mean(axis=0)
    post = np.exp(logp - logp.max())
    return np.repeat((post / post.sum())[None], prob.shape[0], axis=0)


def transition_matrix(k: int, p_stay: float) -> np.ndarray:
    if k == 1:
        return np.ones((1, 1))
    A = np.full((k, k), (1.0 - p_stay) / (k - 1))
    np.fill_diagonal(A, p_stay)
    return A


def smooth_probabilities(prob: np.ndarray, p_stay: float, floor: float = 1e-3) -> np.ndarray:
    """Forward-backward posteriors for a (n_segments, n_classes) array of probabilities."""
    prob = np.asarray(prob, dtype=np.float64)
    n, k = prob.shape
    if n == 0:
        return prob
    e = np.maximum(prob, floor)
    A = transition_matrix(k, p_stay)
    alpha = np.zeros((n, k))
    alpha[0] = e[0] / e[0].sum()
    for t in range(1, n):
        a = (alpha[t - 1] @ A) * e[t]
        alpha[t] = a / a.sum()
    beta = np.ones((n, k))
    for t in range(n - 2, -1, -1):
        b = A @ (e[t + 1] * beta[t + 1])
        beta[t] = b / b.sum()
    post = alpha * beta
    return post / post.sum(axis=1, keepdims=True)
