"""Shared fixtures: paths to the real data beside the project (skip when absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("TERRAINCTL_SHARED", ROOT.parent / "shared"))
BOREALTC = SHARED / "data" / "borealtc"

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def borealtc_dir() -> Path:
    if not BOREALTC.is_dir():
        pytest.skip("BorealTC data not present (../shared/data/borealtc)")
    return BOREALTC


@pytest.fixture(scope="session")
def mcap_conformance_dir() -> Path:
    d = SHARED / "data" / "mcap-conformance"
    if not (d / "expected.json").is_file():
        pytest.skip("MCAP conformance data not present (../shared/data/mcap-conformance)")
    return d
