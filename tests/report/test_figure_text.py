"""Figures: no text cut off at the figure's edge, no tick labels running together (matplotlib's
drawn extents against the figure's box), the cubic visible over the exponential, captions
written from the data shown."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

from terrainctl.io import load_runs
from terrainctl.report import ReportOptions, build_report
from terrainctl.report import figures as F

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
SECTIONS = ("overview", "mcr", "mcr_figures", "soil", "drawbar", "classify", "diagnose")


@pytest.fixture
def drawn(monkeypatch):
    """(name, problems, figure) of every figure the report sections render."""
    seen: list[tuple[str, list[str], object]] = []

    def checked(fig, name, caption, alt=""):
        block = F.render(fig, name, caption, alt)
        seen.append((name, F.text_problems(fig), fig))
        return block

    for mod in SECTIONS:
        m = importlib.import_module(f"terrainctl.report.{mod}")
        if hasattr(m, "render"):
            monkeypatch.setattr(m, "render", checked)
    return seen


def _report(paths, **opts):
    return build_report(load_runs([str(SAMPLES / p) for p in paths]), ReportOptions(**opts))


@pytest.mark.slow
def test_report_figures_have_no_clipped_or_colliding_text(drawn, tmp_path):
    _report(["vfr_grass.csv", "vfr_sand.mcap"])
    _report(["testbed_bulldozing.csv"], diagnose_models=("soil",))
    model = tmp_path / "vib.json"
    _train_vibration_model(model)
    _report(["vibration_mixed.mcap"], classifier=model)
    names = {n for n, _, _ in drawn}
    assert {"mcr_curves", "soil_fit_vs_slip", "drawbar_vs_slip", "diagnose_soil_binned",
            "classify_confusion"} <= names, names
    bad = {n: p for n, p, _ in drawn if p}
    assert not bad, bad


def _train_vibration_model(path: Path) -> None:
    from typer.testing import CliRunner

    from terrainctl.cli.main import app
    r = CliRunner().invoke(app, ["train", "--method", "vibration", str(SAMPLES / "vibration_mixed.mcap"),
                                 "--label-from", "terrain", "-o", str(path)])
    assert r.exit_code == 0, r.output


def test_detector_sees_cut_off_text_and_crowded_ticks():
    fig, axes = F.new_figure(3.0, 2.0)
    ax = axes[0, 0]
    im = ax.imshow(np.eye(3), aspect="auto")
    cb = fig.colorbar(im, ax=ax, shrink=0.5)
    cb.set_label("a colour-bar label far longer than the bar it labels (-)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    assert any("cut off" in p for p in F.text_problems(fig))

    fig, axes = F.new_figure(2.4, 2.0)
    ax = axes[0, 0]
    x = np.linspace(0.04955, 0.05045, 20)
    ax.plot(x, x)
    ax.set_xticks(np.linspace(0.0496, 0.0504, 9))
    ax.set_xlabel("carriage speed V (m/s)")
    ax.set_ylabel("residual DP (N)")
    assert any("x tick labels overlap" in p for p in F.text_problems(fig))
    F.render(fig, "crowded", "a caption")       # thins the ticks
    assert F.text_problems(fig) == []
    assert len(ax.get_xticks()) < 9


def test_mcr_figures_cubic_visible_captions_from_data_no_clipped_text(drawn):
    grass = _report(["vfr_grass.csv"], models=("mcr",))
    fig = next(f for n, _, f in drawn if n == "mcr_curves")
    lines = fig.axes[0].get_lines()
    exp = [ln for ln in lines if "exponential" in ln.get_label() and len(ln.get_xdata())]
    cubic = [ln for ln in lines if "cubic" in ln.get_label()]
    assert exp and cubic
    for e, c in zip(exp, cubic):
        assert c.get_zorder() > e.get_zorder()
        assert e.get_alpha() < 1 and e.get_linewidth() > 2 * c.get_linewidth()
        assert c.get_linestyle() not in ("-", "solid")
    both = _report(["vfr_grass.csv", "vfr_sand.mcap"], models=("mcr",))
    bad = {n: p for n, p, _ in drawn if p}
    assert not bad, bad
    cap = {f.name: f.caption for s in grass.sections for f in s.all_figures()}
    assert "grass" in cap["mcr_curves"] and "sand" not in cap["mcr_curves"]
    assert "sand" not in cap["mcr_slip"]
    cap2 = {f.name: f.caption for s in both.sections for f in s.all_figures()}
    assert "sand slips at low and high frequency" in cap2["mcr_slip"]
    assert "noisiest" in cap2["mcr_noise"]
