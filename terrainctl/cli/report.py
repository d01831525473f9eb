"""`terrainctl report`: one self-contained HTML file (and optionally Markdown + PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from ..io import load_runs
from .app import app
from .common import JSON_OPT, MSG_DIR_OPT, PROFILE_OPT, emit_json, handle_errors, info
from .common import STRICT_OPT


@app.command("report")
@handle_errors
def report_cmd(
    logs: list[Path] = typer.Argument(..., help="Logs to report on (CSV files sharing a run number form one run)."),
    output: Path = typer.Option(..., "--output", "-o", help="HTML file to write (figures embedded; written atomically)."),
    model: Optional[list[str]] = typer.Option(None, "--analyses", "-a", help="Only these analyses: mcr | soil | drawbar | classify | diagnose (repeatable; default: all the data allow)."),
    classifier: Optional[Path] = typer.Option(None, "--classifier", help="Model file from `terrainctl train`: adds the classification section."),
    label_from: Optional[str] = typer.Option(None, "--label-from", help="Classification: truth labels for the confusion matrix from terrain (channel), sidecar or dirname (the parent folder, as in BorealTC); default: the terrain channel or sidecar when present."),
    diagnose: Optional[list[str]] = typer.Option(None, "--diagnose", help="Add the diagnose section for this model: mcr | soil | drawbar (repeatable)."),
    with_effects: Optional[list[str]] = typer.Option(None, "--with", help="Diagnose: add this effect and show before/after (repeatable)."),
    calibration: Optional[Path] = typer.Option(None, "--calibration", help="Drawbar K1..K3 file (from `fit --model drawbar --save-calibration`); default: calibrate on these logs, in-sample."),
    markdown: Optional[Path] = typer.Option(None, "--markdown", help="Also write DIR/report.md and DIR/img/*.png."),
    title: str = typer.Option("", "--title", help="Report title (default: from the run names)."),
    wheel_radius: Optional[float] = typer.Option(None, "--wheel-radius", help="Wheel radius r (m) for soil/drawbar; default from the profile/sidecar."),
    wheel_width: Optional[float] = typer.Option(None, "--wheel-width", help="Wheel width b (m) for soil/drawbar; default from the profile/sidecar."),
    profile: Optional[str] = PROFILE_OPT,
    strict: bool = STRICT_OPT,
    msg_dir: Optional[Path] = MSG_DIR_OPT,
    json_out: bool = JSON_OPT,
    force: bool = typer.Option(False, "--force", help="Replace an earlier --markdown report folder."),
) -> None:
    """Write an HTML report of the analyses the data allow. Data overview, MCR curves, c and phi, drawbar pull, classification, diagnose."""
    from ..report import ReportOptions, build_report, write_html, write_markdown
    from ..report.build import validate

    if output.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"{output}: the report must end in .html")
    opts = ReportOptions(models=tuple(model) if model else None, classifier=classifier,
                         diagnose_models=tuple(diagnose or ()), with_effects=tuple(with_effects or ()),
                         title=title, wheel_radius=wheel_radius, wheel_width=wheel_width,
                         calibration=calibration)
    if label_from is not None:
        from .classify import _label_source
        opts.extra["label_from"] = _label_source(label_from)
    validate(opts)
    runs = load_runs(logs, profile, msg_dir)
    report = build_report(runs, opts)
    write_html(report, output)
    if markdown is not None:
        write_markdown(report, markdown, replace=force)
    nfig = sum(len(s.all_figures()) for s in report.sections)
    if json_out:
        emit_json({"output": str(output), "markdown": str(markdown) if markdown else None,
                   **report.to_dict()})
    info(f"wrote {output} ({len(report.sections)} sections, {nfig} figures)"
         + (f" and {markdown}/report.md" if markdown else ""))
    for s in report.sections:
        if s.note and s.status != "ok":
            info(f"  {s.title}: {s.note}")
