"""`terrainctl report`: one self-contained HTML file (and optionally Markdown + PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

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
    from ..commands.report import run_report
    res = run_report(report_options(locals()))
    if json_out:
        emit_json(res)
    for line in res.messages:
        info(line)


def report_options(params: dict[str, Any]) -> Any:
    """ReportCommandOptions from the parsed parameters (by name: the command's, or batch's)."""
    from ..commands.report import ReportCommandOptions
    return ReportCommandOptions(
        logs=tuple(params["logs"]), output=params["output"],
        analyses=tuple(params["model"]) if params.get("model") else None,
        classifier=params.get("classifier"), label_from=params.get("label_from"),
        diagnose=tuple(params.get("diagnose") or ()),
        with_effects=tuple(params.get("with_effects") or ()), calibration=params.get("calibration"),
        markdown=params.get("markdown"), title=params.get("title") or "",
        wheel_radius=params.get("wheel_radius"), wheel_width=params.get("wheel_width"),
        profile=params.get("profile"), strict=bool(params.get("strict")),
        msg_dir=params.get("msg_dir"), force=bool(params.get("force")))
