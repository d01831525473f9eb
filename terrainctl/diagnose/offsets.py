"""Per-run offsets of the primary output: the last candidate of the term library.

Each run's own constant (a load cell re-zeroed between runs, a run-level condition no channel
records) cannot be judged by leave-one-run-out: a held-out run's offset is unknown. So this
candidate gets the same three gates in the form that can judge it:

- the engine's HAC score test of the run indicators conditional on the model's Jacobian
  (within-run HAC, never the cluster form: a cluster covariance over R runs cannot test R - 1
  restrictions), Bonferroni over the whole library plus this candidate;
- held-out gain by **within-run blocks**: each run is cut into ``BLOCKS`` blocks; a block's
  offset is estimated from the rest of its run with ``gap`` samples dropped on each side (the
  residual's correlation length, so the AR noise next to the block does not leak in), and the
  block's squared error with and without it is compared; the same gain threshold and fold vote
  as the engine (folds = blocks where the offset moves the output by ACTIVE_RMS noise sd);
- delta BIC of the per-run means.

It is tested after the channel terms, on the model they leave, and never refitted into it
(its held-out figures would need the within-run folds the rest of the model is not scored by).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .engine import ACTIVE_RMS, State
from .gates import DEFAULT_GATES, Gates
from .model import Dataset
from .stats import lag1_autocorr, run_slices, score_test

BLOCKS = 4          # held-out blocks per run
MIN_RUNS = 3


@dataclass
class Offsets:
    output: str
    unit: str
    runs: list[str]
    values: list[float]           # each run's mean residual (the fitted offset), output units
    p_raw: float
    p_adj: float
    heldout_gain: float
    delta_bic: float
    folds_active: int
    folds_improved_active: int
    gap: int
    passes: bool
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def line(self) -> str:
        sd = float(np.std(self.values)) if self.values else float("nan")
        return (f"per-run offsets of {self.output} (spread sd {sd:.3g} {self.unit} over "
                f"{len(self.runs)} runs): within-run held-out gain {100 * self.heldout_gain:+.1f} %, "
                f"p_adj {self.p_adj:.2g}, dBIC {self.delta_bic:.1f}, folds "
                f"{self.folds_improved_active}/{self.folds_active}: "
                + ("PASSES" if self.passes else self.reason))


def screen_offsets(ds: Dataset, state: State, n_tests: int, unit: str = "",
                   gates: Gates = DEFAULT_GATES) -> Offsets | None:
    """The per-run offset candidate on ``state``'s primary residual (None: fewer than
    MIN_RUNS runs)."""
    slices = run_slices(ds.run_codes)
    if len(slices) < MIN_RUNS:
        return None
    n, n_out = ds.n, len(ds.outputs)
    k_out = ds.outputs.index(ds.primary)
    w = state.weights[ds.primary]
    rw = state.resid[k_out * n:(k_out + 1) * n]          # weighted primary residual
    G = np.zeros((n_out * n, len(slices)))
    for j, idx in enumerate(slices):
        G[k_out * n + idx, j] = w
    Js = state.fit.jac * state.comp.scale[None, :]
    st = score_test(state.resid, Js, G, n_out, ds.run_codes, between_threshold=2.0)
    p_raw = st.p if st.kind != "not-testable" and math.isfinite(st.p) else float("nan")
    p_adj = min(1.0, p_raw * max(1, n_tests)) if math.isfinite(p_raw) else float("nan")
    rho = max(0.0, lag1_autocorr(rw, ds.run_codes))
    gap = math.ceil(3.0 / max(1.0 - rho, 1e-3))     # ~3 correlation lengths
    sse0 = sse1 = 0.0
    active = improved = 0
    for idx in slices:
        edges = np.linspace(0, idx.size, BLOCKS + 1).astype(int)
        for b in range(BLOCKS):
            lo, hi = edges[b], edges[b + 1]
            train = np.r_[idx[:max(0, lo - gap)], idx[min(idx.size, hi + gap):]]
            if hi <= lo or train.size == 0:
                continue
            off = float(rw[train].mean())
            e = rw[idx[lo:hi]]
            s0, s1 = float(e @ e), float((e - off) @ (e - off))
            sse0 += s0
            sse1 += s1
            if abs(off) > ACTIVE_RMS:
                active += 1
                improved += int(s1 < s0)
    gain = 1.0 - sse1 / sse0 if sse0 > 0 else float("nan")
    means = [float(rw[idx].mean()) for idx in slices]
    rss0 = max(state.fit.rss, 1e-300)
    rss1 = max(rss0 - sum(idx.size * m * m for idx, m in zip(slices, means)), 1e-300)
    n_obs = state.resid.size
    dbic = float(n_obs * math.log(rss1 / rss0) + len(slices) * math.log(n_obs))
    fails = gates.failures(p_adj, gain, active, improved, dbic, what="blocks",
                           gain_label="within-run held-out gain")
    labels = [str(ds.frame["run"].iloc[idx[0]]) for idx in slices]
    return Offsets(ds.primary, unit, labels, [m / w for m in means], p_raw, p_adj, gain, dbic,
                   active, improved, gap, not fails,
                   "passes all three gates" if not fails else "; ".join(fails))
