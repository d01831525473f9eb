"""`terrainctl fit --model mcr|soil|drawbar`: options -> commands/fit.py -> text or JSON.

The work (per-model runners) is in commands/fit*.py; the text printers in fit_text.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from .app import app
from .common import JSON_OPT, MSG_DIR_OPT, PROFILE_OPT, emit_json, handle_errors, info
from .common import STRICT_OPT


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
    from ..commands.fit import run_fit
    res = run_fit(fit_options(locals()), say=info)
    if json_out:
        emit_json(res)
        return
    from .fit_text import print_drawbar, print_mcr, print_soil
    if model == "mcr":
        print_mcr(res.mcr)
    elif model == "soil":
        print_soil(res.doc, method, theta_m)
    else:
        print_drawbar(res.doc)


def fit_options(params: dict[str, Any]) -> Any:
    """FitOptions from the parsed parameters (by name: the command's, or batch's parse)."""
    from ..commands.fit import FitOptions, known_values
    names = ("model", "profile", "strict", "msg_dir", "plot", "features", "method", "theta_m",
             "c1", "c2", "shear_k", "window", "ridge", "wheel_radius", "wheel_width",
             "torque_constant", "current_offset", "calibrate", "calibration", "slip_min",
             "slip_max", "side")
    return FitOptions(logs=tuple(params["logs"]), **{n: params[n] for n in names},
                      known=known_values(params.get("pressure_sinkage"), params.get("known")))
