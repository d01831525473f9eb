"""The gates a candidate must pass, as plain data: each model adapter carries its own values.

The values are calibrated per model on independent-simulator campaigns and checked on fresh
draws (docs/diagnose.md, "How the statistics decide"): the models differ in how many samples,
runs and outputs a diagnosis has and in how coloured their residuals are, so one score-test
level does not give every model the same false-alarm rate.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Gates:
    """Thresholds of the three gates (docs/diagnose.md, "How the statistics decide")."""

    alpha: float = 0.05           # gate 1: Holm-adjusted score-test p below this
    # Held-out MSE gain needed. diagnose.md used 1 %; on 15 s testbed runs 1 % let 2 of 20 null
    # replicates through (a 1-2 mm shear-radius change fits errors-in-variables structure of the
    # noisy slip and sinkage), 2.5 % none, while every planted effect gains >= 3 %.
    min_gain: float = 0.025
    fold_share: float = 0.75      # ... and better in at least this share of the active folds
    # ... or in half of them when the held-out gain exceeds 15 %: an effect that acts mainly in a
    # few runs (rate-dependent shear at the slowest and fastest carriage speeds) improves those a
    # lot and leaves the rest at noise level (a 27 % gain in 4 of 7 folds). On 200 independent
    # null campaigns no candidate gained more than 10 % (docs/diagnose.md, independent simulator).
    big_gain: float = 0.15
    fold_share_big: float = 0.5
    min_active_folds: int = 3
    bic: float = -10.0            # gate 3 (secondary): delta BIC below this

    def folds_needed(self, gain: float, active: int) -> int:
        share = self.fold_share_big if gain > self.big_gain else self.fold_share
        return max(self.min_active_folds, math.ceil(share * active))

    def failures(self, p_adj: float, gain: float, active: int, improved: int, dbic: float,
                 what: str = "folds", gain_label: str = "held-out gain") -> list[str]:
        """Why a fitted candidate fails (empty: it passes all three gates)."""
        fails = []
        if not (p_adj < self.alpha):
            fails.append(f"score test p_adj {p_adj:.3g} >= {self.alpha:g}")
        if not (gain > self.min_gain):
            fails.append(f"{gain_label} {100 * gain:.1f} % <= {100 * self.min_gain:.1f} %")
        need = self.folds_needed(gain, active)
        if active < self.min_active_folds or improved < need:
            fails.append(f"better in {improved} of {active} {what} where it acts (need {need})")
        if not (dbic < self.bic):
            fails.append(f"delta BIC {dbic:.1f} >= {self.bic:.0f}")
        return fails

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


DEFAULT_GATES = Gates()
