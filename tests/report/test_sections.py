"""Analysis sections on simulated logs: each shows its library's numbers, with captioned
figures; a failing analysis becomes a note and the rest of the report is still built."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.io import load_log, load_runs, write_log
from terrainctl.report import NOTE, OK, ReportOptions, build_report, to_html

runner = CliRunner()


def _section(report, key):
    found = [s for s in report.sections if s.key == key]
    assert len(found) == 1, [s.key for s in report.sections]
    return found[0]


def _table(section, first_column):
    for t in section.tables:
        if t.columns and t.columns[0] == first_column:
            return t
    raise AssertionError(f"no table starting with {first_column!r} in {section.key}")


@pytest.fixture(scope="module")
def vfr_logs(tmp_path_factory) -> list[Path]:
    sim = pytest.importorskip("terrainctl.simulate.robot")
    d = tmp_path_factory.mktemp("vfr")
    out = []
    for seed, terrain in enumerate(("grass", "sand")):
        log, truth = sim.simulate_robot(manoeuvre="vfr", terrain=terrain, seed=seed)
        p = d / f"vfr_{terrain}.csv"
        write_log(log, p, "csv", truth=truth)
        out.append(p)
    return out


@pytest.fixture(scope="module")
def testbed_log(tmp_path_factory) -> Path:
    sim = pytest.importorskip("terrainctl.simulate.testbed")
    d = tmp_path_factory.mktemp("testbed")
    log, truth = sim.simulate_testbed(soil="dry_sand", loads=(30.0, 60.0, 90.0), duration=12.0,
                                      seed=3)
    p = d / "testbed.csv"
    write_log(log, p, "csv", truth=truth)
    return p


def test_mcr_section_shows_the_library_fit(vfr_logs):
    from terrainctl.mcr.analysis import analyze_mcr
    runs = load_runs(vfr_logs)
    report = build_report(runs, ReportOptions(models=("mcr",)))
    sec = _section(report, "mcr")
    assert sec.status == OK, sec.note
    expected = analyze_mcr(load_runs(vfr_logs)).to_dict()
    pooled = _table(sec, "data").rows[0]
    assert pooled[0] == "pooled"
    assert pooled[2].startswith(format(expected["fits"]["exponential"]["i_max"], ".3g"))
    per_terrain = {r[0]: r for r in _table(sec, "terrain").rows}
    assert set(per_terrain) == {"grass", "sand"}
    # The paper's sand signature (slip at low and high frequency) is carried to the report.
    assert "sand signature" in per_terrain["sand"][-1]
    assert "sand signature" not in per_terrain["grass"][-1]
    names = [f.name for f in sec.figures]
    assert names[:3] == ["mcr_curves", "mcr_noise", "mcr_slip"]
    assert all(f.caption for f in sec.figures)


def test_soil_and_drawbar_sections(testbed_log):
    runs = [load_log([testbed_log])]
    report = build_report(runs, ReportOptions(models=("soil", "drawbar")))
    soil = _section(report, "soil")
    assert soil.status == OK, soil.note
    rows = {r[0].split(" (")[0]: r for r in _table(soil, "estimator").rows}
    wr = next(v for k, v in rows.items() if k.startswith("full Wong"))
    truth = next(v for k, v in rows.items() if k.startswith("truth"))
    assert float(truth[1]) == pytest.approx(1.0) and float(truth[3]) == pytest.approx(30.0)
    # The full estimator removes the linearization's bias (issue 5: c 15 %, phi 1.5 deg).
    assert float(wr[1]) == pytest.approx(1.0, rel=0.15)
    assert abs(float(wr[3]) - 30.0) < 1.5
    assert [f.name for f in soil.figures] == ["soil_running_estimate", "soil_fit_vs_slip"]

    dbar = _section(report, "drawbar")
    assert dbar.status == OK, dbar.note
    err = {r[0].split(":")[0]: r for r in _table(dbar, "prediction").rows}
    # In-sample corrected form: mean error ~0 and below the uncorrected first-order error.
    assert abs(float(err["corrected"][1])) < 0.01
    assert float(err["corrected"][3]) < float(err["first order"][3])
    assert [f.name for f in dbar.figures] == ["drawbar_vs_slip"]


def test_classification_section_with_confusion_matrix(tmp_path):
    pytest.importorskip("terrainctl.simulate.vibration")
    logs = []
    for seed in (1, 2, 3):
        p = tmp_path / f"vib{seed}.csv"
        res = runner.invoke(app, ["simulate", "vibration", "-t", "sand,gravel,asphalt",
                                  "--duration", "15", "--seed", str(seed), "-o", str(p)])
        assert res.exit_code == 0, res.stderr
        logs.append(p)
    model = tmp_path / "model.json"
    res = runner.invoke(app, ["train", "--method", "vibration", str(logs[0]), str(logs[1]),
                              "-o", str(model)])
    assert res.exit_code == 0, res.stderr
    out = tmp_path / "cls.html"
    res = runner.invoke(app, ["report", str(logs[2]), "-o", str(out), "--classifier", str(model),
                              "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    sec = next(s for s in doc["sections"] if s["key"] == "classify")
    assert sec["status"] == "ok"
    assert [f["name"] for f in sec["figures"]] == ["classify_timeline", "classify_confusion"]
    html = out.read_text()
    # Confusion matrix with the "unknown" column; its rows add up to the classified segments.
    m = re.search(r"<th>actual \\ classified</th>(.*?)</thead><tbody>(.*?)</tbody>", html)
    assert m and "<th>unknown</th>" in m.group(1)
    totals = [int(x) for x in re.findall(r"<td>(\d+)</td></tr>", m.group(2))]
    assert sum(totals) == 15  # 15 one-second segments


def test_bad_model_file_is_a_note_not_a_crash(robot_csv, tmp_path):
    bad = tmp_path / "model.json"
    bad.write_text(json.dumps({"format": "something else"}))
    out = tmp_path / "r.html"
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(out), "--classifier", str(bad),
                              "--json"])
    assert res.exit_code == 0, res.stderr
    sec = next(s for s in json.loads(res.stdout)["sections"] if s["key"] == "classify")
    assert sec["status"] == "note" and sec["note"].startswith("Not computed:")
    assert out.exists()


def test_internal_error_in_one_analysis_is_contained(robot_csv, monkeypatch):
    import terrainctl.report.mcr as mcr_section

    def broken(runs, opts):
        raise RuntimeError("boom")

    monkeypatch.setattr(mcr_section, "build", broken)
    monkeypatch.delenv("TERRAINCTL_DEBUG", raising=False)
    report = build_report(load_runs([robot_csv]), ReportOptions(models=("mcr",)))
    sec = _section(report, "mcr")
    assert sec.status == NOTE and "RuntimeError: boom" in sec.note
    assert _section(report, "overview").status == OK
    assert 'class="note"' in to_html(report)


def test_diagnose_section_with_before_after(vfr_logs):
    pytest.importorskip("terrainctl.diagnose.api")
    runs = load_runs(vfr_logs)
    opts = ReportOptions(models=("diagnose",), diagnose_models=("mcr",),
                         with_effects=("temperature-torque",))
    report = build_report(runs, opts)
    sec = _section(report, "diagnose")
    assert sec.status == OK, sec.note
    sub = sec.subsections[0]
    assert sub.status == OK, sub.note
    assert sub.paragraphs[0].startswith("Verdict: ")
    metrics = _table(sub, "metric")
    assert metrics.columns == ["metric", "baseline", "with temperature-torque"]
    rows = {r[0]: r for r in metrics.rows}
    # The after model nests the baseline: its in-sample RMSE cannot be larger.
    assert float(rows["RMSE (A)"][2]) <= float(rows["RMSE (A)"][1]) * (1 + 1e-6)
    shifts = _table(sub, "parameter")
    assert any(r[0].startswith("temperature-torque.") for r in shifts.rows)
    assert [f.name for f in sub.figures][:1] == ["diagnose_mcr_overlay"]
    assert all(f.caption for f in sub.figures)


def test_with_needs_diagnose(robot_csv, tmp_path):
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(tmp_path / "r.html"),
                              "--with", "viscous"])
    assert res.exit_code == 2 and "--diagnose" in res.stderr
