"""Optional temporal smoothing over consecutive segments of one run (an HMM with a sticky
transition model, as the chapter suggests): the terrain stays the same from one segment to the
next with probability ``p_stay`` and otherwise changes to any other terrain uniformly. The
per-segment class probabilities act as emission likelihoods (equal priors); forward-backward
gives the smoothed posteriors. Off by default."""

from __future__ import annotations

import numpy as np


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
