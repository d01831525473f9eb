"""`terrainctl simulate vfr|fsp|spiral`: skid-steer robot manoeuvres for MCR analysis."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Optional

import typer

from ..errors import UsageError
from ..simulate.robot import EFFECTS, ROBOTS, TERRAINS, simulate_robot
from .app import simulate_app
from .common import handle_errors
from .simulate_common import EFFECT_OPT, FORCE_OPT, FORMAT_OPT, OUTPUT_OPT, SEED_OPT, parse_effects, write_simulated


def _effect_help() -> str:
    parts = []
    for name, params in EFFECTS.items():
        parts.append(name + ":" + ",".join(f"{k}={'robot default' if v is None else f'{v:g}'}"
                                           for k, v in params.items()))
    return "; ".join(parts)


def parse_speeds(values: list[str] | None) -> list[float] | None:
    """--speed 0.1 --speed 0.2 or --speed 0.1,0.2,0.4 -> [0.1, 0.2, 0.4] (m/s)."""
    if not values:
        return None
    out: list[float] = []
    for v in values:
        for part in filter(None, (p.strip() for p in v.split(","))):
            try:
                out.append(float(part))
            except ValueError:
                raise UsageError(f"--speed: {part!r} is not a number (m/s)") from None
    return out or None


DESCRIPTIONS = {
    "vfr": "VFR: straight line with a sinusoidal rate-of-turn command. Constant speed, the command's "
           "period shrinks, T = T0 - k dt (Ojeda et al. Eq 4).",
    "fsp": "FSP: fast spiral path with the rate of turn stepped up. Short holds, left then right.",
    "spiral": "Proof-of-concept spiral: rate raised every 5 s. At 0.2 m/s (P2AT default).",
}


def _make(manoeuvre: str) -> Callable:
    help_text = (DESCRIPTIONS[manoeuvre] + "\n\nChannels: cmd_speed, cmd_yaw_rate, gyro_x/y/z, "
                 "accel_x/y/z, wheel_speed_l/r, odom_yaw_rate, motor_current_l/r, "
                 "motor_temperature, battery_voltage, terrain. Effects (defaults): "
                 + _effect_help() + ".")

    @simulate_app.command(manoeuvre, help=help_text)
    @handle_errors
    def cmd(
        robot: str = typer.Option("p2at", "--robot", help=f"Robot parameter set: {', '.join(ROBOTS)}."),
        terrain: str = typer.Option("grass", "--terrain", "-t", help=f"Terrain: {', '.join(TERRAINS)}."),
        speed: Optional[list[str]] = typer.Option(None, "--speed", "-s",
            help="Linear speed, m/s; repeat or comma-separate for speed groups (default: robot's)."),
        duration: Optional[float] = typer.Option(None, "--duration", "-d",
            help="Total duration, s: the manoeuvre repeats to fill it (default: one per speed)."),
        amplitude: float = typer.Option(45.0, "--amplitude", "-a",
            help="Rate-of-turn amplitude (VFR) or top rate (FSP/spiral), deg/s."),
        rate: float = typer.Option(100.0, "--rate", help="IMU sample rate, Hz."),
        t0: float = typer.Option(2.0, "--t0", help="VFR: initial period T0, s."),
        period_step: float = typer.Option(0.1, "--period-step", help="VFR: period step dt, s (T = T0 - k dt)."),
        period_min: float = typer.Option(0.4, "--period-min", help="VFR: shortest period, s."),
        hold: Optional[float] = typer.Option(None, "--hold", help="FSP/spiral: hold per rate, s (0.5 / 5)."),
        steps: Optional[int] = typer.Option(None, "--steps", help="FSP/spiral: number of rate steps (15)."),
        fmt: str = FORMAT_OPT,
        output: Path = OUTPUT_OPT,
        force: bool = FORCE_OPT,
        seed: int = SEED_OPT,
        effect: Optional[list[str]] = EFFECT_OPT,
    ) -> None:
        log, truth = simulate_robot(manoeuvre, robot=robot, terrain=terrain,
                                    speed=parse_speeds(speed), duration=duration, seed=seed,
                                    effects=parse_effects(effect), rate_hz=rate,
                                    amplitude=amplitude * math.pi / 180.0, vfr_t0=t0,
                                    vfr_dt=period_step, vfr_t_min=period_min, hold_s=hold,
                                    steps=steps)
        write_simulated(log, truth, output, fmt, force)

    cmd.__name__ = f"simulate_{manoeuvre}_cmd"
    return cmd


simulate_vfr_cmd = _make("vfr")
simulate_fsp_cmd = _make("fsp")
simulate_spiral_cmd = _make("spiral")
