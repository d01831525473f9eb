"""Gyro-rate signal helpers shared by the phase detectors: noise floor, message-gap pieces,
hysteresis sign state, and the drifting gyro bias estimated from quiet stretches."""

from __future__ import annotations

import numpy as np

from ..errors import NotEnoughDataError

# Gyro biases of MEMS/FOG gyros on ground robots stay below this (rad/s, ~2 deg/s); a quiet
# stretch with a larger mean is a slow constant turn, not bias.
MAX_BIAS = 0.035


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or x.size < n:
        return x.astype(np.float64, copy=True)
    c = np.cumsum(np.concatenate(([0.0], x)))
    half = n // 2
    lo = np.clip(np.arange(x.size) - half, 0, x.size)
    hi = np.clip(np.arange(x.size) + half + 1, 0, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def white_noise_std(x: np.ndarray) -> float:
    """Noise std from second differences (a smooth signal hardly contributes; robust MAD)."""
    if x.size < 5:
        return float("nan")
    d2 = x[2:] - 2.0 * x[1:-1] + x[:-2]
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return 1.4826 * mad / np.sqrt(6.0)


def gap_free_pieces(t: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [a, b) without message gaps (a step > 5 median periods is a gap)."""
    if t.size < 2:
        return [(0, t.size)]
    dt = np.diff(t)
    cut = np.flatnonzero(dt > 5.0 * np.median(dt)) + 1
    edges = np.concatenate(([0], cut, [t.size]))
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def hysteresis_state(x: np.ndarray, h: float) -> np.ndarray:
    s = np.zeros(x.size, dtype=np.int8)
    s[x > h] = 1
    s[x < -h] = -1
    idx = np.where(s != 0, np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)
    return s[idx]


def zero_command_mask(t: np.ndarray, cmd_t: np.ndarray | None,
                       cmd: np.ndarray | None) -> np.ndarray | None:
    """True where the last rate command before t is exactly zero (driving straight or still)."""
    if cmd_t is None or cmd is None or len(cmd_t) < 2:
        return None
    j = np.searchsorted(np.asarray(cmd_t, float), t, side="right") - 1
    out = np.zeros(t.size, dtype=bool)
    ok = j >= 0
    out[ok] = np.asarray(cmd, float)[j[ok]] == 0.0
    return out


def estimate_bias(t: np.ndarray, rate: np.ndarray, noise: float, block_s: float = 0.5,
                  zero_cmd: np.ndarray | None = None) -> tuple[np.ndarray, list[str]]:
    """Gyro bias at each sample, from quiet stretches (std at the noise floor, mean near zero).

    A constant-rate turn is also quiet, so only blocks whose mean is within MAX_BIAS of zero
    count, and when the command is logged only blocks commanded straight (``zero_cmd``).
    Blocks are binned per minute and interpolated, which follows a slowly drifting bias.
    """
    notes: list[str] = []
    centers, means = [], []
    for a, b in gap_free_pieces(t):
        if b - a < 4:
            continue
        fs = 1.0 / float(np.median(np.diff(t[a:b])))
        n = max(4, int(round(block_s * fs)))
        m = (b - a) // n
        if m == 0:
            continue
        blk = rate[a:a + m * n].reshape(m, n)
        tb = t[a:a + m * n].reshape(m, n).mean(axis=1)
        mu = blk.mean(axis=1)
        sd = blk.std(axis=1)
        quiet = (sd < 1.6 * noise + 1e-4) & (np.abs(mu) < MAX_BIAS)
        if zero_cmd is not None:
            quiet &= zero_cmd[a:a + m * n].reshape(m, n).all(axis=1)
        centers.append(tb[quiet])
        means.append(mu[quiet])
    c = np.concatenate(centers) if centers else np.zeros(0)
    mu = np.concatenate(means) if means else np.zeros(0)
    if c.size == 0:
        notes.append("no quiet stretch near zero rate to estimate the gyro bias; assumed 0")
        return np.zeros_like(rate), notes
    if c.size < 20 or (c[-1] - c[0]) < 120.0:
        return np.full_like(rate, float(np.median(mu))), notes
    bins = np.floor((c - c[0]) / 60.0).astype(int)
    bc = np.array([np.median(c[bins == k]) for k in np.unique(bins)])
    bm = np.array([np.median(mu[bins == k]) for k in np.unique(bins)])
    return np.interp(t, bc, bm), notes


def debiased_rate(t: np.ndarray, rate: np.ndarray, cmd_t: np.ndarray | None,
                   cmd: np.ndarray | None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, list[str]]:
    """Finite gyro samples with the (time-varying) bias removed, as both detectors need them.

    Returns (t, debiased rate, bias at t, white-noise std, bias notes).
    """
    t = np.asarray(t, dtype=np.float64)
    rate = np.asarray(rate, dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(rate)
    t, rate = t[ok], rate[ok]
    if t.size < 10:
        raise NotEnoughDataError(f"only {t.size} gyro samples; cannot find turning phases")
    noise = white_noise_std(rate)
    bias_t, notes = estimate_bias(t, rate, noise, zero_cmd=zero_command_mask(t, cmd_t, cmd))
    return t, rate - bias_t, bias_t, noise, notes
