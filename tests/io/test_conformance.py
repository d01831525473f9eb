"""The public MCAP conformance suite (../shared/data/mcap-conformance, 468 files): every file
is read, and lists topic `example` with the message count mcap's StreamReader finds."""

from __future__ import annotations

import json

import pytest

from terrainctl.io import load_log
from terrainctl.io.summary import summarize


@pytest.fixture(scope="module")
def expected(mcap_conformance_dir):
    return json.loads((mcap_conformance_dir / "expected.json").read_text())


def test_every_conformance_file_lists_its_topics_and_counts(expected, mcap_conformance_dir):
    CONFORMANCE = mcap_conformance_dir
    assert len(expected) == 468
    wrong = {}
    for name, want in expected.items():
        s = summarize(load_log([CONFORMANCE / name]))  # raises (exit 3) on refusal
        got = {t["topic"]: t["count"] for t in s["topics"]}
        encodings = sorted({t["encoding"] for t in s["topics"]})
        if got != want["topics"] or encodings != sorted(want["encodings"]):
            wrong[name] = (got, encodings)
    assert not wrong, f"{len(wrong)} files differ, e.g. {next(iter(wrong.items()))}"


def test_a_conformance_file_through_the_cli(expected, mcap_conformance_dir):
    from typer.testing import CliRunner

    from terrainctl.cli.main import app
    name = "TenMessages-ch-chx-mx-pad-rch-rsh-st-sum.mcap"
    if name not in expected:
        name = next(iter(expected))
    r = CliRunner().invoke(app, ["info", str(mcap_conformance_dir / name), "--json"])
    assert r.exit_code == 0, r.stderr
    t = json.loads(r.stdout)["topics"]
    assert [(x["topic"], x["count"], x["decoded"]) for x in t] == [("example", 10, False)]
