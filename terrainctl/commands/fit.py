"""`fit --model mcr|soil|drawbar`: one options object, per-model runners (fit_mcr.py,
fit_terra.py), one result."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import UsageError
from .base import Notes, Result

MODELS = ("mcr", "soil", "drawbar")


@dataclass(frozen=True)
class FitOptions:
    logs: tuple[Path, ...]
    model: str
    profile: str | None = None
    strict: bool = False
    msg_dir: Path | None = None
    plot: Path | None = None            # figures folder
    features: Path | None = None        # mcr: per-segment feature table
    method: str = "wong-reece"
    theta_m: str = "half"             # "half" (theta1/2) or "c1c2" ((c1 + c2 i) theta1)
    c1: float = 0.43
    c2: float = 0.32
    shear_k: float = 0.025            # m
    window: int = 30
    ridge: float = 0.0
    wheel_radius: float | None = None
    wheel_width: float | None = None
    torque_constant: float | None = None   # N*m/A for torque from motor_current
    current_offset: float = 0.0               # A (no-load current)
    calibrate: Path | None = None       # drawbar: save the fitted calibration here
    calibration: Path | None = None     # drawbar: apply this saved calibration
    slip_min: float = 0.0
    slip_max: float = 0.95
    side: str = "both"
    # soil wong-reece: parameters known from other tests, in the soil table's units
    # (terramechanics.estimate.KNOWN_UNITS); the fit holds them fixed.
    known: dict[str, float] = field(default_factory=dict)


@dataclass
class FitResult(Result):
    """``mcr``: the MCR analysis (mcr.analysis.McrResult) the text printer reads; None for
    soil and drawbar, whose printers read ``doc``."""

    mcr: Any = None


def known_values(pressure_sinkage: str | None, known: str | None) -> dict[str, float]:
    """--pressure-sinkage SOIL and --known NAME=VALUE,... as one mapping in soil-table units
    (names and ranges are checked by terramechanics.estimate.known_parameters)."""
    from ..terramechanics.estimate import KNOWN_UNITS
    from ..terramechanics.soils import get_soil

    out: dict[str, float] = {}
    if pressure_sinkage is not None:
        soil = get_soil(pressure_sinkage)
        out.update(n=soil.n, k_c=soil.k_c / KNOWN_UNITS["k_c"][1], k_phi=soil.k_phi / KNOWN_UNITS["k_phi"][1])
    for item in filter(None, (part.strip() for part in (known or "").split(","))):
        name, _, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not math.isfinite(number):
            raise UsageError(f"--known takes NAME=NUMBER items separated by commas, not {item!r}")
        out[name.strip()] = number
    return out


def check_fit_options(opts: FitOptions) -> None:
    if opts.model not in MODELS:
        raise UsageError(f"--model must be one of {', '.join(MODELS)}, not {opts.model!r}")
    if opts.method not in ("linearized", "wong-reece"):
        raise UsageError("--method must be linearized or wong-reece")
    if opts.theta_m not in ("half", "c1c2"):
        raise UsageError("--theta-m must be half or c1c2")
    if opts.known and not (opts.model == "soil" and opts.method == "wong-reece"):
        raise UsageError("--known and --pressure-sinkage apply to --model soil --method wong-reece only")


def run_fit(opts: FitOptions, say: Callable[[str], None] | None = None) -> FitResult:
    """``say``: shown each message line as it arises (they are in the result either way)."""
    check_fit_options(opts)
    notes = Notes(say)
    from ..io import load_runs
    runs = load_runs(list(opts.logs), opts.profile, opts.msg_dir)
    if opts.model == "mcr":
        from .fit_mcr import run_fit_mcr
        return run_fit_mcr(runs, opts, notes)
    from .fit_terra import run_fit_drawbar, run_fit_soil
    return (run_fit_soil if opts.model == "soil" else run_fit_drawbar)(runs, opts, notes)
