"""No analysis reads the answers (issue 11 item 1): delete every truth sidecar and every fit,
diagnose and classify output stays the same apart from the scores (the truth rows).

The simulator writes the owner-knowable metadata (wheel radius and width, track width, vehicle)
to <log>.meta.json, which a user can also write by hand for a real log; <log>.truth.json holds
the answers and is read only by scoring."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app

runner = CliRunner()
SCORE_KEYS = ("truth",)   # what scoring adds to an output; everything else must not change


def _run(args: list[str]) -> dict:
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for k in SCORE_KEYS:
        d.pop(k, None)
    return d


def _strip_paths(d, root: str):
    if isinstance(d, dict):
        return {k: _strip_paths(v, root) for k, v in d.items()}
    if isinstance(d, list):
        return [_strip_paths(v, root) for v in d]
    return d.replace(root, "<dir>") if isinstance(d, str) else d


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("notruth")
    for args in (["simulate", "testbed", "--soil", "sandy_loam", "--duration", "6", "--seed", "5",
                  "-w", "30", "-w", "60", "-w", "90", "-w", "120", "-o", str(d / "tb.csv")],
                 ["simulate", "vfr", "-t", "sand", "--seed", "2", "-o", str(d / "vfr.csv")],
                 ["simulate", "vibration", "-t", "sand,gravel", "--duration", "16", "--seed", "8",
                  "-o", str(d / "vib.csv")]):
        r = runner.invoke(app, args)
        assert r.exit_code == 0, r.output
    return d


def _outputs(d: Path) -> dict[str, dict]:
    tb, vfr, vib = str(d / "tb.csv"), str(d / "vfr.csv"), str(d / "vib.csv")
    out = {
        "fit soil": _run(["fit", "--model", "soil", "--method", "wong-reece", tb, "--json"]),
        "fit mcr": _run(["fit", "--model", "mcr", vfr, "--json"]),
        "diagnose soil": _run(["diagnose", tb, "--model", "soil", "--max-steps", "1", "--json"]),
    }
    model = d / "vib-model.json"
    r = runner.invoke(app, ["train", "--method", "vibration", vib, "--label-from", "terrain",
                            "-o", str(model)])
    assert r.exit_code == 0, r.output
    out["classify"] = _run(["classify", vib, "--model", str(model), "--json"])
    return _strip_paths(out, str(d))


def test_outputs_do_not_change_without_truth_files(logs, tmp_path):
    with_truth = _outputs(logs)
    sidecars = sorted(logs.glob("*.truth.json"))
    assert len(sidecars) == 3 and len(list(logs.glob("*.meta.json"))) == 3
    for p in sidecars:
        p.unlink()
    without = _outputs(logs)
    for name in with_truth:
        assert without[name] == with_truth[name], name


def test_metadata_file_written_by_hand_gives_the_geometry(logs, tmp_path):
    # A "real" log: the simulator's channels, no sidecar, geometry from a hand-written file.
    real = tmp_path / "real.csv"
    shutil.copy(logs / "tb.csv", real)
    r = runner.invoke(app, ["fit", "--model", "soil", "--method", "wong-reece", str(real), "--json"])
    assert r.exit_code == 2 and "meta.json" in r.output      # geometry unknown: says where
    (tmp_path / "real.csv.meta.json").write_text(json.dumps(
        {"geometry": {"wheel_radius": 0.1, "wheel_width": 0.1}, "vehicle": "lab testbed"}))
    a = _run(["fit", "--model", "soil", "--method", "wong-reece", str(real), "--json"])
    b = _run(["fit", "--model", "soil", "--method", "wong-reece", str(real), "--json",
              "--wheel-radius", "0.1", "--wheel-width", "0.1"])
    assert a["c_kpa"] == b["c_kpa"] and a["wheel"] == {"radius": 0.1, "width": 0.1}


def test_bad_metadata_file_is_a_clear_input_error(logs, tmp_path):
    real = tmp_path / "bad.csv"
    shutil.copy(logs / "tb.csv", real)
    (tmp_path / "bad.csv.meta.json").write_text(json.dumps({"geometry": {"wheel_radius": -1}}))
    r = runner.invoke(app, ["fit", "--model", "soil", "--method", "wong-reece", str(real)])
    assert r.exit_code == 3 and "positive" in r.output
