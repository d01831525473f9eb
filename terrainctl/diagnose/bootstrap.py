"""Moving-block bootstrap of the largest robust score statistic over the registry.

Informative only (``diagnose --bootstrap``): the engine's gates decide; this gives the
family-wise null distribution of max |t| however correlated the candidates are.
"""

from __future__ import annotations

import numpy as np

from ..threads import single_thread
from .engine import Candidate, Screen, State
from .model import Dataset
from .stats import run_slices, score_test


def bootstrap_maxt(ds: Dataset, state: State, scr: Screen, B: int, seed: int = 0,
                   block_s: float = 5.0) -> None:
    """Moving-block bootstrap of max |t| over the whole registry (fills Candidate.p_boot).

    Residual blocks (block_s long, within runs) are resampled into each run, the base model's
    Jacobian is projected out again, and every candidate's robust score statistic recomputed:
    the family-wise null distribution of the largest statistic, however correlated the
    candidates are."""
    cands = [c for c in scr.candidates if c.name in scr.G]
    if not cands or B <= 0:
        return
    with single_thread():
        _bootstrap_maxt(ds, state, scr, cands, B, seed, block_s)


def _bootstrap_maxt(ds: Dataset, state: State, scr: Screen, cands: list[Candidate], B: int,
                    seed: int, block_s: float) -> None:
    rng = np.random.default_rng(seed)
    n_out = len(ds.outputs)
    n = ds.n
    Js = state.fit.jac * state.comp.scale[None, :]
    t = ds.frame["t"].to_numpy(float)
    slices = run_slices(ds.run_codes)
    R = state.resid.reshape(n_out, n)
    obs = np.array([abs(c.t_stat) if np.isfinite(c.t_stat) else 0.0 for c in cands])
    maxima = np.empty(B)
    for b in range(B):
        Rb = np.empty_like(R)
        for idx in slices:
            dt = float(np.median(np.diff(t[idx]))) if idx.size > 1 else 1.0
            L = int(max(2, min(idx.size, round(block_s / max(dt, 1e-9)))))
            pos = 0
            while pos < idx.size:
                s0 = int(rng.integers(0, max(1, idx.size - L + 1)))
                take = min(L, idx.size - pos)
                Rb[:, idx[pos:pos + take]] = R[:, idx[s0:s0 + take]]
                pos += take
        rb = Rb.reshape(-1)
        best = 0.0
        for c in cands:
            st = score_test(rb, Js, scr.G[c.name], n_out, ds.run_codes)
            if np.isfinite(st.t):
                best = max(best, abs(st.t))
        maxima[b] = best
    for c, o in zip(cands, obs):
        c.p_boot = float((1 + np.sum(maxima >= o)) / (B + 1))
