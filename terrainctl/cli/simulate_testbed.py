"""`terrainctl simulate testbed`: a driven rigid wheel on a single-wheel testbed (Wong–Reece)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..simulate.testbed import DEFAULT_LOADS, EFFECT_DEFAULTS, simulate_testbed
from ..terramechanics.soils import SOILS
from .app import simulate_app
from .common import handle_errors
from .simulate_common import EFFECT_OPT, FORCE_OPT, FORMAT_OPT, OUTPUT_OPT, SEED_OPT, parse_effects, write_simulated


def _effect_help() -> str:
    parts = [f"{n}:" + ",".join(f"{k}={v:g}" for k, v in p.items()) for n, p in EFFECT_DEFAULTS.items()]
    return "; ".join(parts) + "; noise:level=1"


HELP = ("Single-wheel testbed runs through the Wong–Reece model. Slip sweeps at load steps.\n\n"
        "Channels: normal_load, wheel_torque, sinkage, wheel_omega, carriage_speed, drawbar_pull, "
        "motor_current, motor_temperature, run (one run per --load). Effects (defaults shown): "
        + _effect_help() + ".")


@simulate_app.command("testbed", help=HELP)
@handle_errors
def simulate_testbed_cmd(
    soil: str = typer.Option("dry_sand", "--soil", help=f"Soil: {', '.join(SOILS)}."),
    load: Optional[list[float]] = typer.Option(None, "--load", "-w",
        help="Normal load of a run, N (repeat for several runs; default 20 35 50 65 80 95 110 125)."),
    slip_min: float = typer.Option(0.05, "--slip-min", help="Lowest imposed slip of each sweep."),
    slip_max: float = typer.Option(0.7, "--slip-max", help="Highest imposed slip of each sweep."),
    duration: float = typer.Option(30.0, "--duration", help="Duration of each run (one load), s."),
    rate: float = typer.Option(10.0, "--rate", help="Sample rate, Hz (5-20)."),
    wheel_radius: float = typer.Option(0.1, "--wheel-radius", help="Wheel radius r, m."),
    wheel_width: float = typer.Option(0.1, "--wheel-width", help="Wheel width b, m."),
    speed: float = typer.Option(0.05, "--speed", help="Carriage speed V, m/s."),
    sweep: str = typer.Option("triangle", "--sweep", help="Slip sweep per run: triangle | steps."),
    c1: float = typer.Option(0.30, "--c1", help="Truth theta_m coefficient c1 (theta_m = (c1 + c2 i) theta1)."),
    c2: float = typer.Option(0.20, "--c2", help="Truth theta_m coefficient c2."),
    fmt: str = FORMAT_OPT,
    output: Path = OUTPUT_OPT,
    force: bool = FORCE_OPT,
    seed: int = SEED_OPT,
    effect: Optional[list[str]] = EFFECT_OPT,
) -> None:
    """Single-wheel testbed runs through the Wong–Reece model (help text in HELP)."""
    log, truth = simulate_testbed(soil=soil, loads=tuple(load) if load else DEFAULT_LOADS,
                                  slip_range=(slip_min, slip_max), seed=seed,
                                  effects=parse_effects(effect), rate_hz=rate, duration=duration,
                                  wheel_radius=wheel_radius, wheel_width=wheel_width,
                                  carriage_speed=speed, c1=c1, c2=c2, sweep=sweep)
    write_simulated(log, truth, output, fmt, force)
