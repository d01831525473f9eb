"""Simulated vibration data sets shared by the classifier tests (fixed seeds)."""

from __future__ import annotations

import numpy as np
import pytest

from terrainctl.simulate.vibration import simulate_vibration

TABLE3_TERRAINS = ("gravel", "mars1", "sand")
TIC_TERRAINS = ("sand", "grass", "gravel", "asphalt")


def table3_runs(n_runs: int = 8, duration: float = 60.0, seed0: int = 1000):
    """Runs of the three Table 3 terrains at speeds spread over 0.1-0.4 m/s (the chapter's data
    spanned a range of speeds, slips and loads)."""
    rng = np.random.default_rng(seed0)
    runs = []
    for k, terrain in enumerate(TABLE3_TERRAINS):
        for r in range(n_runs):
            speed = float(rng.uniform(0.1, 0.4))
            log, _ = simulate_vibration([terrain], speed=speed, duration=duration, seed=seed0 + 100 * k + r)
            log.run = f"{terrain}-{r}"
            runs.append(log)
    return runs


@pytest.fixture(scope="session")
def table3_data():
    return table3_runs()
