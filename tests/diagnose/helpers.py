"""A tiny synthetic model for testing the generic diagnosis machinery quickly."""

from __future__ import annotations

import numpy as np
import pandas as pd

from terrainctl.diagnose.effects import Effect
from terrainctl.diagnose.model import ModelAdapter, Param, make_dataset


def ar1(rng: np.random.Generator, n: int, sd: float, rho: float) -> np.ndarray:
    e = np.empty(n)
    e[0] = rng.standard_normal() * sd
    s = np.sqrt(1 - rho ** 2) * sd
    for k in range(1, n):
        e[k] = rho * e[k - 1] + s * rng.standard_normal()
    return e


def synthetic_frame(seed: int, quad: float = 0.0, runs: int = 8, n: int = 200,
                    rho: float = 0.8, temp_effect: float = 0.0) -> pd.DataFrame:
    """y = 2 + 3 x (+ quad x^2) (+ temp_effect * temperature) + AR(1) noise, x swept per run."""
    rng = np.random.default_rng(seed)
    parts = []
    for r in range(runs):
        x = np.linspace(0, 1, n) if r % 2 == 0 else np.linspace(1, 0, n)
        x = x + 0.05 * rng.standard_normal(n)
        temp = 20 + 3 * r + 0.5 * rng.standard_normal(n)    # varies between runs mostly
        y = 2 + 3 * x + quad * x ** 2 + temp_effect * (temp - 30) + ar1(rng, n, 0.1, rho)
        parts.append(pd.DataFrame({"t": np.arange(n) * 0.1, "run": f"run{r}", "x": x,
                                   "temperature": temp, "y": y}))
    return pd.concat(parts, ignore_index=True)


class LineAdapter(ModelAdapter):
    name = "soil"          # pretend to be a registered model name so effects validate
    outputs = ("y",)
    primary = "y"
    not_features = ("y",)
    params = (Param("a", 0.0, -10, 10, "-", 1.0), Param("b", 1.0, -10, 10, "-", 1.0))

    def __init__(self, frame: pd.DataFrame) -> None:
        self.frame = frame
        self.context = {}

    def dataset(self, logs=None):
        return make_dataset(self.frame, self.outputs, self.primary)

    def predict(self, theta, data):
        return {"y": theta["a"] + theta["b"] * data["x"].to_numpy(float)}


def line_effects() -> list[Effect]:
    return [
        Effect("quadratic", "soil", "curvature", "y += q x^2", {"q": (0.0, -10.0, 10.0, "-")},
               lambda p, d, b: p["q"] * d["x"].to_numpy(float) ** 2, variables=("x",),
               source="test"),
        Effect("wiggle", "soil", "a sine in x", "y += s sin(20 x)", {"s": (0.0, -5.0, 5.0, "-")},
               lambda p, d, b: p["s"] * np.sin(20 * d["x"].to_numpy(float)), variables=("x",),
               source="test"),
        Effect("temperature", "soil", "run-level temperature", "y += k (T - 30)",
               {"k": (0.0, -1.0, 1.0, "1/K")},
               lambda p, d, b: p["k"] * (d["temperature"].to_numpy(float) - 30), variables=("temperature",),
               source="test"),
        Effect("needs-missing", "soil", "needs a channel that is not there", "y += m v",
               {"m": (0.0, -1.0, 1.0, "-")}, lambda p, d, b: p["m"] * d["voltage"].to_numpy(float),
               variables=("voltage",), source="test"),
    ]
