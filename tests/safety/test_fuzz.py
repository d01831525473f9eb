"""Mutation fuzzing (issue 13, "done when"): every input format and model/calibration file,
in-process; no traceback, no exit 1, no hang, inputs unchanged, no folder or input replaced."""

from __future__ import annotations

import json

import pytest

from .fuzz import fuzz


@pytest.fixture
def bases(fuzz_bases):
    return fuzz_bases


def _check(tally) -> None:
    report = json.dumps(tally.to_dict(), indent=1)
    assert tally.problems() == 0, report
    assert tally.tracebacks == tally.exit_1 == tally.hangs == 0, report


def test_fuzz_quick(bases, tmp_path):
    """A few cases of every format on every run of the default suite."""
    tally = fuzz(88, tmp_path, seed=7, bases=bases)
    _check(tally)
    assert tally.cases == 88 and len(tally.by_format) == 11


@pytest.mark.slow
def test_fuzz_10000_cases(bases, tmp_path):
    """>= 10,000 cases (measured counts in docs/cli.md)."""
    tally = fuzz(10_000, tmp_path, seed=1, limit_s=20.0, bases=bases)
    print(json.dumps(tally.to_dict(), indent=1))
    _check(tally)
    assert tally.cases == 10_000
    assert min(tally.by_format.values()) >= 900
