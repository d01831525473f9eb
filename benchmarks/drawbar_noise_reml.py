"""A candidate sensor-noise estimator for the drawbar fit, measured and not adopted
(benchmarks/drawbar_noise_sd.py --method reml; figures in docs/diagnose.md): restricted
maximum likelihood of AR(1) noise about a per-segment spline smoother.

Each run, cut at the steps of its slip programme, is a smooth part (cubic B-splines in time,
knots every second, a hinge at the sweep's reversal) plus AR(1) noise; REML with one rho for
all channels gives each channel's sd, putting back the part of the coloured noise the smoother
absorbs. The wheel's response to the load's jitter is held by per-run columns W and W x/W.
Measured on 12 nulls of the rates family: T/DP ratio over the realised one 1.108 [1.02, 1.23]
(the second differences: 1.089 [0.97, 1.24] on 40), 1.8 s CPU per log: no better, and slower
than a diagnosis. The residual signal the smoother leaves on T (the torque's sharp rise at low
slip) is up to 0.15-0.34 of the torque noise sd, which is the bias left.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from terrainctl.diagnose.drawbar_eiv import MAD_TO_SD

KNOT_SPACING_S = 1.0      # s, cubic B-spline knots of the per-segment smoother
STEP_MADS = 8.0           # a slip jump this many robust sds of its first differences is a step
RHO_LO, RHO_HI = -0.3, 0.98      # the AR(1) coefficients REML searches
CHANNEL_ORDER = ("DP", "T", "z", "W")


def _mad_sd(d: np.ndarray) -> float:
    return float(MAD_TO_SD * np.median(np.abs(d - np.median(d)))) if d.size else 0.0


def _segments(frame: pd.DataFrame, codes: np.ndarray) -> list[np.ndarray]:
    """Sample indices of each run cut at the steps of its slip programme (jumps of more than
    STEP_MADS robust sds of the run's first differences: a smoother must not straddle them)."""
    slip = frame["slip"].to_numpy(float) if "slip" in frame else None
    out = []
    for c in np.unique(codes):
        idx = np.nonzero(codes == c)[0]
        cuts: list[int] = []
        if slip is not None and idx.size > 4:
            d = np.diff(slip[idx])
            sd = _mad_sd(d)
            if sd > 0:
                cuts = list(np.nonzero(np.abs(d - np.median(d)) > STEP_MADS * sd)[0] + 1)
        out.extend(p for p in np.split(idx, cuts) if p.size >= 6)
    return out


def _basis(t: np.ndarray, slip: np.ndarray | None) -> np.ndarray:
    """The smooth part of a segment: cubic B-splines in time with knots every KNOT_SPACING_S
    (a straight line when the segment is shorter), plus a hinge at an interior extreme of the
    slip (a sweep's reversal is a kink no cubic spline follows)."""
    from scipy.interpolate import BSpline
    t0, t1 = float(t[0]), float(t[-1])
    if t1 - t0 < KNOT_SPACING_S or t.size < 12:
        return np.column_stack([np.ones_like(t), t - t0])
    n_int = max(round((t1 - t0) / KNOT_SPACING_S), 1)
    knots = np.concatenate([[t0] * 3, np.linspace(t0, t1, n_int + 1), [t1] * 3])
    X = np.nan_to_num(BSpline.design_matrix(np.clip(t, t0, t1), knots, 3).toarray())
    if slip is not None:
        j = int(np.argmax(np.abs(slip - 0.5 * (slip[0] + slip[-1]))))
        if t.size // 10 <= j <= t.size - 1 - t.size // 10:
            X = np.column_stack([X, np.maximum(t - t[j], 0.0)])
    return X


def _whiten(v: np.ndarray, starts: np.ndarray, rho: float) -> np.ndarray:
    """R(rho)^(-1/2) v for AR(1) correlation within segments (rows: samples)."""
    u = np.empty_like(v)
    u[1:] = (v[1:] - rho * v[:-1]) / np.sqrt(1.0 - rho * rho)
    u[starts] = v[starts]
    return u


def _reml_sds(Y: np.ndarray, designs: list[np.ndarray], starts: np.ndarray) -> np.ndarray:
    """Marginal sds of AR(1) noise in the columns of Y, each about the span of its design, by
    restricted maximum likelihood with one rho for all (each s^2 profiled: Q/(N - p); rho on a
    grid, then golden-section refined). One rho: the ratios of the sds, all the fit uses, then
    hardly move with an error in rho, which on 100-sample runs of rho 0.9 is large."""
    N = Y.shape[0]

    def loglik(rho: float) -> tuple[float, np.ndarray]:
        ll, s2s = -0.5 * Y.shape[1] * (N - starts.size) * np.log(1 - rho * rho), []
        for y, X in zip(Y.T, designs):
            q, r = np.linalg.qr(_whiten(X, starts, rho))
            yw = _whiten(y, starts, rho)
            s2 = max(float(yw @ yw - np.sum((q.T @ yw) ** 2)), 1e-300) / (N - X.shape[1])
            ll -= 0.5 * ((N - X.shape[1]) * np.log(s2)
                         + 2.0 * float(np.sum(np.log(np.maximum(np.abs(np.diag(r)), 1e-150)))))
            s2s.append(s2)
        return ll, np.sqrt(np.array(s2s))

    grid = np.linspace(RHO_LO, RHO_HI, 14)
    k = int(np.argmax([loglik(float(g))[0] for g in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    g = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(8):
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        if loglik(a)[0] > loglik(b)[0]:
            hi = b
        else:
            lo = a
    return loglik(0.5 * (lo + hi))[1]


def _block_diagonal(blocks: list[np.ndarray]) -> np.ndarray:
    X = np.zeros((sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)))
    row = col = 0
    for b in blocks:
        X[row:row + b.shape[0], col:col + b.shape[1]] = b
        row, col = row + b.shape[0], col + b.shape[1]
    return X


def noise_sds(frame: pd.DataFrame, codes: np.ndarray) -> dict[str, float]:
    """Sensor noise sd of DP, T, z and W, unbiased under AR(1) noise and blind to steps.

    Each run, cut at the steps of its slip programme (_segments), is described by a smooth
    part (_basis: splines in time, one coefficient set per segment) and AR(1) sensor noise;
    rho and the noise variance of each channel come from the restricted likelihood of that
    model (REML, _reml_sds), which puts back the part of coloured noise the smooth part absorbs
    (for rho 0.9 most of it: a second difference keeps only 0.42 s^2 of it). The load jitters
    and the wheel's true response to it is in DP, T and z, no sensor noise: their models also
    hold, run by run, W and W x/W (x, W their smooth parts: a response growing with the
    level); W's holds the other three channels, which see its jitter through their own,
    independent noise. Without a slip channel the runs are not cut."""
    t = frame["t"].to_numpy(float)
    slip = frame["slip"].to_numpy(float) if "slip" in frame else None
    segs = _segments(frame, codes)
    if not segs:
        return {c: 0.0 for c in CHANNEL_ORDER}
    order = np.concatenate(segs)
    X = _block_diagonal([_basis(t[i], None if slip is None else slip[i]) for i in segs])
    starts = np.cumsum([0] + [i.size for i in segs[:-1]])
    Y = frame.loc[:, list(CHANNEL_ORDER)].to_numpy(float)[order]
    q, _ = np.linalg.qr(X)
    level = q @ (q.T @ Y)
    w_level = np.where(level[:, 3] != 0, level[:, 3], 1.0)
    in_run = [(codes[order] == r)[:, None] for r in np.unique(codes)]
    designs = []
    for j in range(4):
        extra = (np.delete(Y, 3, axis=1) if j == 3
                 else np.column_stack([Y[:, 3], Y[:, 3] * level[:, j] / w_level]))
        designs.append(np.column_stack([X, *(extra * m for m in in_run)]))
    return dict(zip(CHANNEL_ORDER, (float(v) for v in _reml_sds(Y, designs, starts))))
