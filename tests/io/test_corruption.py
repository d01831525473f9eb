"""Truncated and bit-flipped MCAP / bag files: a clean exit 3 or a clean partial read with a
warning, never a crash or a traceback; the input is left untouched."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app

from io_helpers import full_log, write_fixture

KINDS = ["mcap", "mcap-json", "bag", "bag-lz4", "ros2-db3"]
FULL_N = 400


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    d = tmp_path_factory.mktemp("orig")
    log = full_log(n=FULL_N)
    return {k: write_fixture(log, d / k if (d / k).mkdir() is None else d, k) for k in KINDS}


def _mcap_readable(path) -> int:
    """Messages mcap's own StreamReader reads before the damage (0 for non-MCAP)."""
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    n = 0
    with path.open("rb") as f:
        try:
            for rec in StreamReader(f).records:
                n += isinstance(rec, Message)
        except (McapError, struct.error, ValueError):
            pass
    return n


def _check(path, damaged_note):
    before = path.read_bytes()
    r = CliRunner().invoke(app, ["info", str(path), "--json"])
    assert "Traceback" not in r.stderr, damaged_note
    assert r.exit_code in (0, 3), f"{damaged_note}: exit {r.exit_code}: {r.stderr}"
    assert path.read_bytes() == before
    if r.exit_code == 3 and path.suffix == ".mcap":
        # Issue 12: a file with readable messages is recovered, not refused.
        assert _mcap_readable(path) == 0, f"{damaged_note}: exit 3 with readable messages"
    if r.exit_code == 3:
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("terrainctl: error: ") and path.name in lines[0]
        return None
    return json.loads(r.stdout)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("frac", [0.0, 0.05, 0.5, 0.97, 0.999])
def test_truncated(kind, frac, originals, tmp_path):
    data = originals[kind].read_bytes()
    p = tmp_path / originals[kind].name
    p.write_bytes(data[: max(1, int(len(data) * frac))])
    s = _check(p, f"{kind} truncated at {frac}")
    if s is not None:
        n = s["channels"].get("gyro_z", {}).get("n", 0)
        assert n <= FULL_N
        if n < FULL_N:
            assert s["warnings"], f"{kind} at {frac}: partial read ({n} samples) without a warning"


@pytest.mark.parametrize("kind", KINDS)
def test_bit_flips(kind, originals, tmp_path):
    data = originals[kind].read_bytes()
    rng = np.random.default_rng(42)
    for k, pos in enumerate(rng.integers(0, len(data), 12)):
        bad = bytearray(data)
        bad[pos] ^= 1 << int(rng.integers(0, 8))
        p = tmp_path / f"flip{k}_{originals[kind].name}"
        p.write_bytes(bytes(bad))
        _check(p, f"{kind} bit flip at {pos}")


@pytest.mark.parametrize("kind", ["mcap", "bag"])
def test_zeroed_block(kind, originals, tmp_path):
    data = bytearray(originals[kind].read_bytes())
    mid = len(data) // 2
    data[mid: mid + 512] = bytes(512)
    p = tmp_path / originals[kind].name
    p.write_bytes(bytes(data))
    _check(p, f"{kind} zeroed block")
