"""`report`: one self-contained HTML file of the analyses the data allow (and optionally a
Markdown folder with PNG figures)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import UsageError
from .base import Result


@dataclass(frozen=True)
class ReportCommandOptions:
    """The command's options (report.ReportOptions is what the report builder takes)."""

    logs: tuple[Path, ...]
    output: Path
    analyses: tuple[str, ...] | None = None     # default: all the data allow
    classifier: Path | None = None
    label_from: str | None = None
    diagnose: tuple[str, ...] = ()
    with_effects: tuple[str, ...] = ()
    calibration: Path | None = None
    markdown: Path | None = None
    title: str = ""
    wheel_radius: float | None = None
    wheel_width: float | None = None
    profile: str | None = None
    strict: bool = False
    msg_dir: Path | None = None
    force: bool = False                          # replace an earlier --markdown folder


@dataclass
class ReportResult(Result):
    """``doc``: the output paths and the report's sections; ``messages``: what was written
    and the notes of sections that did not run."""


def run_report(opts: ReportCommandOptions) -> ReportResult:
    from ..report import ReportOptions, build_report, write_html, write_markdown
    from ..report.build import validate

    if opts.output.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"{opts.output}: the report must end in .html")
    ropts = ReportOptions(models=opts.analyses or None, classifier=opts.classifier,
                          diagnose_models=opts.diagnose, with_effects=opts.with_effects,
                          title=opts.title, wheel_radius=opts.wheel_radius,
                          wheel_width=opts.wheel_width, calibration=opts.calibration)
    if opts.label_from is not None:
        from .classify import label_source
        ropts.extra["label_from"] = label_source(opts.label_from)
    validate(ropts)
    from ..io import load_runs
    runs = load_runs(list(opts.logs), opts.profile, opts.msg_dir)
    report = build_report(runs, ropts)
    write_html(report, opts.output)
    if opts.markdown is not None:
        write_markdown(report, opts.markdown, replace=opts.force)
    nfig = sum(len(s.all_figures()) for s in report.sections)
    doc = {"output": str(opts.output), "markdown": str(opts.markdown) if opts.markdown else None,
           **report.to_dict()}
    messages = [f"wrote {opts.output} ({len(report.sections)} sections, {nfig} figures)"
                + (f" and {opts.markdown}/report.md" if opts.markdown else "")]
    messages += [f"  {s.title}: {s.note}" for s in report.sections if s.note and s.status != "ok"]
    return ReportResult(doc=doc, messages=messages)
