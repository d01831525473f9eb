"""`terrainctl fit --model mcr|soil|drawbar`: one command, one options object, per-model runners.

The per-model runners live in fit_mcr.py and fit_terra.py; they receive the loaded runs and a
FitOptions and do their own printing/writing through cli.common.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from ..io import load_runs
from .app import app
from .common import JSON_OPT, MSG_DIR_OPT, PROFILE_OPT, handle_errors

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


@app.command("fit")
@handle_errors
def fit_cmd(
    logs: list[Path] = typer.Argument(..., help="Logs to fit (CSV files sharing a run number form one run)."),
    model: str = typer.Option(..., "--model", "-m", help="mcr | soil | drawbar"),
    profile: Optional[str] = PROFILE_OPT,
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
    calibrate: Optional[Path] = typer.Option(None, "--calibrate", help="drawbar: fit K1..K3 on these logs and save the calibration JSON here."),
    calibration: Optional[Path] = typer.Option(None, "--calibration", help="drawbar: apply a saved calibration JSON."),
    slip_min: float = typer.Option(0.0, "--slip-min", help="Keep samples with slip >= this."),
    slip_max: float = typer.Option(0.95, "--slip-max", help="Keep samples with slip <= this."),
    side: str = typer.Option("both", "--side", help="mcr: which motor current(s): both | l | r"),
) -> None:
    """Fit a model to logs: MCR curves (mcr), soil c and phi (soil), drawbar pull (drawbar)."""
    if model not in MODELS:
        raise UsageError(f"--model must be one of {', '.join(MODELS)}, not {model!r}")
    if method not in ("linearized", "wong-reece"):
        raise UsageError("--method must be linearized or wong-reece")
    if theta_m not in ("half", "c1c2"):
        raise UsageError("--theta-m must be half or c1c2")
    opts = FitOptions(model=model, json=json_out, plot_dir=plot, features_out=features,
                      method=method, theta_m=theta_m, c1=c1, c2=c2, shear_k=shear_k,
                      window=window, ridge=ridge, wheel_radius=wheel_radius,
                      wheel_width=wheel_width, torque_constant=torque_constant,
                      current_offset=current_offset, calibrate=calibrate,
                      calibration=calibration, slip_min=slip_min, slip_max=slip_max, side=side)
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
