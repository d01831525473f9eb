"""Copies of the shipped sample logs in a fresh folder per test (inputs a test may try to hurt)."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"
RUNNER = CliRunner()


def run(*args: object):
    """The CLI in-process; every argument as text (Paths included)."""
    return RUNNER.invoke(app, [str(a) for a in args])


def digest(path: Path) -> str:
    if path.is_dir():
        h = hashlib.sha256()
        for p in sorted(path.rglob("*")):
            h.update(str(p.relative_to(path)).encode())
            if p.is_file():
                h.update(p.read_bytes())
        return h.hexdigest()
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def robot_csv(tmp_path: Path) -> Path:
    p = tmp_path / "in.csv"
    shutil.copy(SAMPLES / "vfr_grass.csv", p)
    return p


@pytest.fixture
def testbed_csv(tmp_path: Path) -> Path:
    p = tmp_path / "tb.csv"
    shutil.copy(SAMPLES / "testbed_dry_sand.csv", p)
    return p


@pytest.fixture
def vibration_csv(tmp_path: Path) -> Path:
    p = tmp_path / "vib-2.csv"
    shutil.copy(SAMPLES / "vibration_split.csv", p)
    shutil.copy(SAMPLES / "vibration_split.csv.truth.json", tmp_path / "vib-2.csv.truth.json")
    return p


@pytest.fixture
def keep_folder(tmp_path: Path) -> Path:
    """A user's folder with a file in it: it must survive every command aimed at it."""
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep\n")
    return d


@pytest.fixture(scope="session")
def fuzz_bases(tmp_path_factory) -> dict[str, Path]:
    """Small real files of every format and model files of every method (see fuzz.py)."""
    from .fuzz import make_bases
    return make_bases(tmp_path_factory.mktemp("bases"))
