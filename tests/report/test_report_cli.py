"""`terrainctl report`: self-contained HTML, captions and units, sections per data, atomic."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app
from terrainctl.report.figures import new_figure, render, unlabelled_axes

runner = CliRunner()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _images(html: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)]


def _sections(html: str) -> dict[str, str]:
    return dict(re.findall(r'<section id="([^"]+)" data-status="([^"]+)"', html))


def test_html_is_self_contained_with_captioned_images(robot_csv, tmp_path):
    out = tmp_path / "r.html"
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(out), "--json"])
    assert res.exit_code == 0, res.stderr
    html = out.read_text()
    imgs = _images(html)
    assert len(imgs) >= 2 and all(b.startswith(PNG_MAGIC) for b in imgs)
    # Every image sits in a figure with a numbered caption; nothing is fetched from outside.
    assert html.count("<figcaption><b>Figure ") == len(imgs) == html.count("<img ")
    assert not re.search(r'(src|href)="(http|//|file:)', html)
    assert "<script" not in html
    doc = json.loads(res.stdout)
    assert doc["output"] == str(out)
    assert doc["figures"] == len(imgs)
    assert _sections(html)["overview"] == "ok"
    # The gap planted in the motor currents is reported in the overview, once for both channels.
    assert "gap of 1.2 s in the data at t = 1.9 s (motor_current_l, motor_current_r; not interpolated)" in html


def test_sections_follow_the_data(plain_csv, tmp_path):
    out = tmp_path / "plain.html"
    res = runner.invoke(app, ["report", str(plain_csv), "-o", str(out)])
    assert res.exit_code == 0, res.stderr
    html = out.read_text()
    secs = _sections(html)
    assert secs.get("overview") == "ok"
    # No analysis applies to an accelerometer-only log: they are listed as not included.
    for key in ("mcr", "soil", "drawbar"):
        assert key not in secs
    assert 'id="not-shown"' in html


def test_requested_section_that_cannot_run_is_a_note(plain_csv, tmp_path):
    out = tmp_path / "note.html"
    res = runner.invoke(app, ["report", str(plain_csv), "-o", str(out), "--model", "mcr", "--json"])
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    mcr = [s for s in doc["sections"] if s["key"] == "mcr"]
    assert len(mcr) == 1 and mcr[0]["status"] == "note" and mcr[0]["note"]
    assert 'class="note"' in out.read_text()


def test_no_file_on_failure(tmp_path):
    out = tmp_path / "r.html"
    res = runner.invoke(app, ["report", str(tmp_path / "missing.csv"), "-o", str(out)])
    assert res.exit_code == 3
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary left behind either
    assert "Traceback" not in res.stderr


def test_failure_keeps_an_earlier_report(robot_csv, tmp_path):
    out = tmp_path / "r.html"
    out.write_text("earlier")
    bad = tmp_path / "bad.csv"
    bad.write_text("")
    res = runner.invoke(app, ["report", str(bad), "-o", str(out)])
    assert res.exit_code == 3
    assert out.read_text() == "earlier"


def test_usage_errors(robot_csv, tmp_path):
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(tmp_path / "r.pdf")])
    assert res.exit_code == 2
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(tmp_path / "r.html"),
                              "--model", "classify"])
    assert res.exit_code == 2 and "--classifier" in res.stderr
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(tmp_path / "r.html"),
                              "--model", "nonsense"])
    assert res.exit_code == 2
    assert not (tmp_path / "r.html").exists()


def test_markdown_with_png_files(robot_csv, tmp_path):
    md = tmp_path / "md"
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(tmp_path / "r.html"),
                              "--markdown", str(md)])
    assert res.exit_code == 0, res.stderr
    text = (md / "report.md").read_text()
    refs = re.findall(r"!\[[^\]]*\]\((img/[^)]+\.png)\)", text)
    assert refs and all((md / r).read_bytes().startswith(PNG_MAGIC) for r in refs)
    assert text.count("**Figure ") == len(refs)
    # A folder with other files in it is not replaced.
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    res = runner.invoke(app, ["report", str(robot_csv), "-o", str(tmp_path / "r2.html"),
                              "--markdown", str(other)])
    assert res.exit_code == 2 and (other / "keep.txt").exists()


def test_several_runs_in_one_report(tmp_path, make_robot_log):
    logs = [make_robot_log(tmp_path / f"run{i}.csv", seed=i) for i in range(3)]
    out = tmp_path / "r.html"
    res = runner.invoke(app, ["report", *map(str, logs), "-o", str(out), "--title", "Three runs"])
    assert res.exit_code == 0, res.stderr
    html = out.read_text()
    secs = _sections(html)
    assert [k for k in secs if k.startswith("overview-")] == ["overview-0", "overview-1", "overview-2"]
    assert "<title>Three runs</title>" in html


def test_figure_rules_are_enforced():
    fig, axes = new_figure()
    axes[0, 0].plot([0, 1], [0, 1])
    axes[0, 0].set_xlabel("rate of turn")
    axes[0, 0].set_ylabel("current (A)")
    assert unlabelled_axes(fig) == ["axes 0: x label 'rate of turn' has no unit"]
    with pytest.raises(ValueError):
        render(fig, "f", "a caption")
    axes[0, 0].set_xlabel("rate of turn (rad/s)")
    with pytest.raises(ValueError):
        render(fig, "f", "  ")
    block = render(fig, "f", "Current against rate.")
    assert block.png.startswith(PNG_MAGIC)
