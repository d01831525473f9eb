"""Cross-validation that agrees with itself (issue 11 item 4), on the real BorealTC sandy-loam
runs where the one-step fold update disagreed with the refit (-568 % against +55 % for
speed-dependence), and runs that cannot serve are left out with a note instead of exit 5."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.diagnose import diagnose
from terrainctl.io import load_runs


@pytest.fixture(scope="module")
def sandy_loam_runs(borealtc_dir):
    return load_runs(sorted((borealtc_dir / "SANDY_LOAM").glob("*.csv")))


def test_one_step_cv_agrees_with_exact_cv(sandy_loam_runs):
    fast = diagnose(sandy_loam_runs, "mcr", max_steps=1)
    exact = diagnose(sandy_loam_runs, "mcr", max_steps=1, exact_cv=True)
    assert fast.verdict == exact.verdict and fast.effect == exact.effect == "speed-dependence"
    gains = {c.name: c.heldout_gain for c in exact.candidates if np.isfinite(c.heldout_gain)}
    for c in fast.candidates:
        if c.name in gains:
            assert abs(c.heldout_gain - gains[c.name]) < 0.02, (c.name, c.heldout_gain, gains[c.name])
    # the run without turning (00) is left out with a note; the other six are diagnosed
    assert fast.data["n_runs"] == 6
    assert any(n.startswith("left out SANDY_LOAM/00") for n in fast.data["notes"])


def test_with_speed_dependence_lowers_the_error(sandy_loam_runs):
    res = diagnose(sandy_loam_runs, "mcr", with_=["speed-dependence"], max_steps=1)
    assert res.after["heldout_rmse"] < 0.8 * res.baseline["heldout_rmse"]
    assert res.data["context"]["speed_ref"] > 0.02
