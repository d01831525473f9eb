"""Assemble a report: which sections the data allow, each computed by its domain library.

A section whose analysis raises a TerrainctlError (missing channel, too little data, a bad
model file) becomes a short note saying why; the rest of the report is still built.
"""

from __future__ import annotations

import datetime as _dt
import importlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .. import __version__
from ..errors import TerrainctlError, UsageError
from ..log import Log, count_runs
from .model import NOTE, SKIPPED, Report, Section
from .overview import overview_section

ANALYSES = ("mcr", "soil", "drawbar", "classify", "diagnose")
TITLES = {
    "mcr": "MCR curves: motor current vs rate of turn",
    "soil": "Soil parameters c and phi",
    "drawbar": "Drawbar pull: predicted vs measured",
    "classify": "Terrain classification",
    "diagnose": "Model vs measurement: diagnose",
}
# Modules holding ``build(runs, options) -> Section`` and ``applicable(runs) -> str | None``.
_MODULES = {
    "mcr": "terrainctl.report.mcr",
    "soil": "terrainctl.report.soil",
    "drawbar": "terrainctl.report.drawbar",
    "classify": "terrainctl.report.classify",
    "diagnose": "terrainctl.report.diagnose",
}


@dataclass
class ReportOptions:
    """``models`` None means every analysis the data allow; otherwise exactly those."""

    models: tuple[str, ...] | None = None
    classifier: Path | None = None
    diagnose_models: tuple[str, ...] = ()
    with_effects: tuple[str, ...] = ()
    title: str = ""
    wheel_radius: float | None = None
    wheel_width: float | None = None
    calibration: Path | None = None   # drawbar K1..K3 file from `fit --model drawbar --save-calibration`
    extra: dict = field(default_factory=dict)


def validate(opts: ReportOptions) -> None:
    if opts.models is not None:
        bad = [m for m in opts.models if m not in ANALYSES]
        if bad:
            raise UsageError(f"--analyses {bad[0]!r}: choose from {', '.join(ANALYSES)}")
        if "classify" in opts.models and opts.classifier is None:
            raise UsageError("--analyses classify needs --classifier MODEL.json")
        if "diagnose" in opts.models and not opts.diagnose_models:
            raise UsageError("--analyses diagnose needs --diagnose mcr|soil|drawbar")
    bad = [m for m in opts.diagnose_models if m not in ("mcr", "soil", "drawbar")]
    if bad:
        raise UsageError(f"--diagnose {bad[0]!r}: choose from mcr, soil, drawbar")
    if opts.with_effects and not opts.diagnose_models:
        raise UsageError("--with needs --diagnose MODEL")
    for name, path in (("--classifier", opts.classifier), ("--calibration", opts.calibration)):
        if path is not None and not Path(path).is_file():
            raise UsageError(f"{name} {path}: no such file")


def _wanted(kind: str, opts: ReportOptions) -> tuple[bool, bool]:
    """(include, explicitly requested)."""
    if kind == "classify":
        explicit = opts.classifier is not None or (opts.models is not None and kind in opts.models)
        return explicit, explicit
    if kind == "diagnose":
        explicit = bool(opts.diagnose_models) or (opts.models is not None and kind in opts.models)
        return explicit, explicit
    if opts.models is None:
        return True, False
    return kind in opts.models, kind in opts.models


def guarded(key: str, title: str, fn: Callable[[], Section]) -> Section:
    try:
        return fn()
    except TerrainctlError as exc:
        return Section(key=key, title=title, status=NOTE, note=f"Not computed: {exc}")
    except Exception as exc:  # noqa: BLE001 - one broken analysis must not sink the report
        if os.environ.get("TERRAINCTL_DEBUG"):
            raise
        detail = str(exc).splitlines()[0] if str(exc) else ""
        return Section(key=key, title=title, status=NOTE,
                       note=f"Not computed: internal error in this analysis "
                            f"({type(exc).__name__}: {detail}).")


def build_report(runs: list[Log], opts: ReportOptions | None = None) -> Report:
    opts = opts or ReportOptions()
    validate(opts)
    if not runs:
        raise UsageError("no input log given")
    sections = [guarded("overview", "Data overview", lambda: overview_section(runs))]
    for kind in ANALYSES:
        include, explicit = _wanted(kind, opts)
        if not include:
            continue
        title = TITLES[kind]
        try:
            mod = importlib.import_module(_MODULES[kind])
        except ImportError as exc:
            sections.append(Section(key=kind, title=title, status=NOTE if explicit else SKIPPED,
                                    note=f"analysis not available in this installation ({exc})"))
            continue
        reason = mod.applicable(runs, opts)
        if reason and not explicit:
            sections.append(Section(key=kind, title=title, status=SKIPPED, note=reason))
            continue
        sections.append(guarded(kind, title, lambda m=mod: m.build(runs, opts)))
    title = opts.title or ("terrainctl report: " + ", ".join(r.label for r in runs[:3])
                           + (f" and {len(runs) - 3} more" if len(runs) > 3 else ""))
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return Report(title=title, inputs=[list(r.paths) for r in runs], sections=sections,
                  generated=now, version=__version__, n_runs=count_runs(runs))
