"""The answers a simulator wrote beside its logs (``<log>.truth.json``), read for scoring only.

Analyses never call these: the truth rows that ``fit`` and ``report`` print beside an estimate
come from here, so that what reads the answer sheet stays in one place.
"""

from __future__ import annotations

from typing import Any

from ..log import Log


def common_truth_soil(runs: list[Log]) -> dict[str, Any] | None:
    """The simulated soil when every run has the same one in its truth sidecar, else None."""
    truths = [(log.meta.get("truth") or {}).get("soil") for log in runs]
    if truths and all(t is not None for t in truths) and all(t == truths[0] for t in truths):
        return truths[0]
    return None


def truth_soils(runs: list[Log]) -> dict[str, dict]:
    """Each simulated soil (by name) with its c1, c2, for the report's truth rows."""
    out = {}
    for log in runs:
        truth = log.meta.get("truth") or {}
        soil = truth.get("soil")
        if isinstance(soil, dict) and "c_kpa" in soil and "phi_deg" in soil:
            out[str(truth.get("soil_name") or soil.get("name") or log.label)] = {
                **soil, "c1": truth.get("c1"), "c2": truth.get("c2")}
    return out
