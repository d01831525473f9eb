"""`terrainctl fit --model mcr|soil|drawbar`: one command, one options object, per-model runners.

The per-model runners live in fit_mcr.py and fit_terra.py; they receive the loaded runs and a
FitOptions and do their own printing/writing through cli.common.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from ..io import load_runs
from .app import app
from .common import JSON_OPT, MSG_DIR_OPT, PROFILE_OPT, handle_errors
from .common import STRICT_OPT

MODELS = ("mcr", "soil", "drawbar")


@dataclass
class FitOptions:
    model: str
    json: bool = False
    plot_dir: Optional[Path] = None
    features_out: Optional[Path] = None
    method: str = "wong-reece"
    theta_m: str = "half"             # "half" (theta1/2) or "c1c2" ((c1 + c2 i) theta1)
    c1: float = 0.43
    c2: float = 0.32
    shear_k: float = 0.025            # m
    window: int = 30
    ridge: float = 0.0
    wheel_radius: Optional[float] = None
    wheel_width: Optional[float] = None
    torque_constant: Optional[float] = None   # N*m/A for torque from motor_current
    current_offset: float = 0.0               # A (no-load current)
    calibrate: Optional[Path] = None
    calibration: Optional[Path] = None
    slip_min: float = 0.0
    slip_max: float = 0.95
    side: str = "both"
    # soil wong-reece: parameters known from other tests, in the soil table's units
    # (terramechanics.estimate.KNOWN_UNITS); the fit holds them fixed.
    known: dict[str, float] = field(default_factory=dict)


@app.command("fit")
@handle_errors
def fit_cmd(
    logs: list[Path] = typer.Argument(..., help="Logs to fit (CSV files sharing a run number form one run)."),
    model: str = typer.Option(..., "--model", "-m", help="mcr | soil | drawbar"),
    profile: Optional[str] = PROFILE_OPT,
    strict: bool = STRICT_OPT,
    msg_dir: Optional[Path] = MSG_DIR_OPT,
    json_out: bool = JSON_OPT,
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write figures (PNG) into this folder."),
    features: Optional[Path] = typer.Option(None, "--features", help="mcr: write the per-segment feature table (.parquet or .csv)."),
    method: str = typer.Option("wong-reece", "--method", help="soil: linearized | wong-reece"),
    theta_m: str = typer.Option("half", "--theta-m", help="soil linearized: half (theta1/2) | c1c2 ((c1 + c2 i) theta1)"),
    c1: float = typer.Option(0.43, "--c1", help="theta_m coefficient c1 (linearized, --theta-m c1c2)"),
    c2: float = typer.Option(0.32, "--c2", help="theta_m coefficient c2 (linearized, --theta-m c1c2)"),
    shear_k: float = typer.Option(0.025, "--shear-k", help="soil linearized: shear modulus k (m)"),
    window: int = typer.Option(30, "--window", help="soil linearized: samples per running estimate"),
    ridge: float = typer.Option(0.0, "--ridge", help="soil linearized: ridge strength on scaled columns (0 = least squares)"),
    wheel_radius: Optional[float] = typer.Option(None, "--wheel-radius", help="Wheel radius r (m); default from the profile/sidecar."),
    wheel_width: Optional[float] = typer.Option(None, "--wheel-width", help="Wheel width b (m); default from the profile/sidecar."),
    torque_constant: Optional[float] = typer.Option(None, "--torque-constant", help="Torque from motor_current: T = kt (I - I0), kt in N*m/A."),
    current_offset: float = typer.Option(0.0, "--current-offset", help="I0 (A) for --torque-constant."),
    calibrate: Optional[Path] = typer.Option(None, "--save-calibration", help="drawbar: fit K1..K3 on these logs and save the calibration JSON here (was --calibrate)."),
    calibration: Optional[Path] = typer.Option(None, "--calibration", help="drawbar: apply a saved calibration JSON."),
    slip_min: float = typer.Option(0.0, "--slip-min", help="Keep samples with slip >= this."),
    slip_max: float = typer.Option(0.95, "--slip-max", help="Keep samples with slip <= this."),
    side: str = typer.Option("both", "--side", help="mcr: which motor current(s): both | l | r"),
    known: Optional[str] = typer.Option(None, "--known", help="soil wong-reece: hold known parameters fixed, e.g. n=0.79,k_c=102,k_phi=5301 (soil-table units: n, k_c kN/m^(n+1) with k_phi kN/m^(n+2), k m, c1, c2; not c, phi)."),
    pressure_sinkage: Optional[str] = typer.Option(None, "--pressure-sinkage", help="soil wong-reece: hold n, k_c, k_phi fixed at this soil-table entry (e.g. lete_sand); --known entries override it."),
) -> None:
    """Fit MCR curves, soil c and phi, or drawbar pull to logs. Models: MCR curves (mcr), soil c and phi (soil), drawbar pull (drawbar)."""
    if model not in MODELS:
        raise UsageError(f"--model must be one of {', '.join(MODELS)}, not {model!r}")
    if method not in ("linearized", "wong-reece"):
        raise UsageError("--method must be linearized or wong-reece")
    if theta_m not in ("half", "c1c2"):
        raise UsageError("--theta-m must be half or c1c2")
    known_values = _known_option(pressure_sinkage, known)
    if known_values and not (model == "soil" and method == "wong-reece"):
        raise UsageError("--known and --pressure-sinkage apply to --model soil --method wong-reece only")
    opts = FitOptions(model=model, json=json_out, plot_dir=plot, features_out=features,
                      method=method, theta_m=theta_m, c1=c1, c2=c2, shear_k=shear_k,
                      window=window, ridge=ridge, wheel_radius=wheel_radius,
                      wheel_width=wheel_width, torque_constant=torque_constant,
                      current_offset=current_offset, calibrate=calibrate,
                      calibration=calibration, slip_min=slip_min, slip_max=slip_max, side=side,
                      known=known_values)
    runs = load_runs(logs, profile, msg_dir)
    if model == "mcr":
        from .fit_mcr import run_fit_mcr
        run_fit_mcr(runs, opts)
    elif model == "soil":
        from .fit_terra import run_fit_soil
        run_fit_soil(runs, opts)
    else:
        from .fit_terra import run_fit_drawbar
        run_fit_drawbar(runs, opts)


def _known_option(pressure_sinkage: Optional[str], known: Optional[str]) -> dict[str, float]:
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
