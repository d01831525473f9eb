"""`diagnose`: compare a model with measurements and name the missing effect (or, with
``selftest``, measure the false-alarm and recovery rates on simulated replicates)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import EXIT_INTERNAL, UsageError
from .base import Notes, Result

MODELS = ("soil", "drawbar", "mcr")


@dataclass(frozen=True)
class DiagnoseOptions:
    logs: tuple[Path, ...] = ()
    model: str = "soil"
    with_: tuple[str, ...] = ()
    effects_file: tuple[Path, ...] = ()
    with_term: tuple[str, ...] = ()
    propose: bool = False
    plot: Path | None = None
    bootstrap: int = 0
    selftest: bool = False
    replicates: int = 5
    seed: int = 0
    soil: str | None = None
    known: str | None = None             # NAME=X,... in soil-table units, as fit's --known
    pressure_sinkage: str | None = None
    wheel_radius: float | None = None
    wheel_width: float | None = None
    torque_constant: float | None = None
    current_offset: float = 0.0
    max_steps: int = 3
    exact_cv: bool = False
    profile: str | None = None
    strict: bool = False
    msg_dir: Path | None = None


@dataclass
class DiagnoseResult(Result):
    """``selftest``: the selftest report (its ``text()`` is the text output) when the options
    asked for one; ``exit_code`` 1 when a selftest rate missed its target."""

    selftest: Any = None
    exit_code: int = 0


def _check(opts: DiagnoseOptions) -> None:
    if opts.model not in MODELS:
        raise UsageError(f"--model must be one of {', '.join(MODELS)}, not {opts.model!r}")
    if opts.bootstrap < 0 or opts.replicates < 1 or opts.max_steps < 1:
        raise UsageError("--bootstrap must be >= 0, --replicates and --max-steps >= 1")


def run_diagnose(opts: DiagnoseOptions, say: Callable[[str], None] | None = None,
                 progress: Callable[[str], None] | None = None) -> DiagnoseResult:
    """``say``: shown each message line as it arises; ``progress``: the engine's (or the
    selftest's) progress lines, for a terminal."""
    _check(opts)
    files = [str(f) for f in opts.effects_file]
    if opts.selftest:
        from ..diagnose.selftest import run_selftest
        rep = run_selftest(opts.model, replicates=opts.replicates, seed=opts.seed,
                           effects_files=files, progress=progress)
        # A rate that missed its target fails the command (docs/diagnose.md, --selftest).
        return DiagnoseResult(doc=rep.to_dict(), selftest=rep,
                              exit_code=0 if rep.passed else EXIT_INTERNAL)
    if not opts.logs:
        raise UsageError("give at least one log (or --selftest)")
    from ..diagnose.expr import parse_term
    for text in opts.with_term:
        parse_term(text)   # syntax errors before the logs are loaded
    from ..diagnose import diagnose
    from ..io import load_runs
    runs = load_runs(list(opts.logs), opts.profile, opts.msg_dir)
    res = diagnose(runs, opts.model, with_=list(opts.with_), effects_files=files,
                   bootstrap=opts.bootstrap, seed=opts.seed, max_steps=opts.max_steps,
                   exact_cv=opts.exact_cv, progress=progress, with_terms=list(opts.with_term),
                   propose=opts.propose, **_model_keywords(opts))
    d = res.to_dict()
    notes = Notes(say)
    if opts.plot is not None:
        from ..diagnose.plots import write_plots
        paths = write_plots(res, opts.plot)
        d["plots"] = [str(p) for p in paths]
        notes(f"wrote {len(paths)} figure(s) to {opts.plot}")
    return DiagnoseResult(doc=d, messages=notes.lines)


def _model_keywords(opts: DiagnoseOptions) -> dict[str, Any]:
    if (opts.known or opts.pressure_sinkage) and opts.model != "soil":
        raise UsageError("--known and --pressure-sinkage apply to --model soil only")
    if opts.model not in ("soil", "drawbar"):
        return {}
    kw: dict[str, Any] = {"soil": opts.soil, "wheel_radius": opts.wheel_radius,
                          "wheel_width": opts.wheel_width}
    if opts.model == "soil":
        from .fit import known_values
        kw["known"] = known_values(opts.pressure_sinkage, opts.known)
    if opts.torque_constant is not None:
        kw.update(torque_constant=opts.torque_constant, current_offset=opts.current_offset)
    return kw


@dataclass(frozen=True)
class EffectsOptions:
    model: str | None = None             # None: every model
    effects_file: tuple[Path, ...] = ()


@dataclass
class EffectsResult(Result):
    """``effects``: the diagnose effect objects (the text listing reads their fields)."""

    effects: Any = None


def run_effects(opts: EffectsOptions) -> EffectsResult:
    from ..diagnose import list_effects
    effs = list_effects(opts.model, [str(f) for f in opts.effects_file])
    return EffectsResult(doc={"effects": [e.to_dict() for e in effs]}, effects=effs)
