"""`terrainctl simulate vibration`: a four-wheel vehicle over synthetic terrain profiles."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from ..simulate.vibration import TERRAINS, simulate_vibration
from .app import simulate_app
from .common import handle_errors
from .simulate_common import EFFECT_OPT, FORCE_OPT, FORMAT_OPT, OUTPUT_OPT, SEED_OPT, parse_effects, write_simulated

EFFECTS = {"noise": ("level",), "model-error": ("level",)}


def _split(values: Optional[list[str]]) -> Optional[list[str]]:
    if not values:
        return None
    return [t.strip() for v in values for t in v.split(",") if t.strip()]


@simulate_app.command("vibration")
@handle_errors
def simulate_vibration_cmd(
    terrain: Optional[list[str]] = typer.Option(None, "--terrain", "-t",
        help=f"Terrain sequence along the path (repeat or comma-separate; equal time shares): {', '.join(TERRAINS)}."),
    left: Optional[list[str]] = typer.Option(None, "--left", help="Terrain sequence under the left wheels (default --terrain)."),
    right: Optional[list[str]] = typer.Option(None, "--right", help="Terrain sequence under the right wheels (default --terrain)."),
    speed: float = typer.Option(0.3, "--speed", help="Forward speed, m/s."),
    duration: float = typer.Option(60.0, "--duration", help="Duration, s."),
    rate: float = typer.Option(100.0, "--rate", help="Sample rate of the IMU-like signals, Hz."),
    vehicle_model: Optional[str] = typer.Option(None, "--vehicle-model",
        help="Transfer-function model: pioneer3at (default), pioneer3at-4k, or a JSON file of num/den coefficients."),
    fmt: str = FORMAT_OPT,
    output: Path = OUTPUT_OPT,
    force: bool = FORCE_OPT,
    seed: int = SEED_OPT,
    effect: Optional[list[str]] = EFFECT_OPT,
) -> None:
    """Vehicle vibration over terrain profiles. Through the 3-DOF model (Collins & Coyle 2008).

    Effects: noise:level=K (scale the sensor noise, 0 = none), model-error:level=E (drive the
    simulation with coefficients perturbed by up to E, e.g. 0.15)."""
    noise_level, model_error = 1.0, 0.0
    for name, params in parse_effects(effect):
        if name not in EFFECTS:
            raise UsageError(f"unknown effect {name!r} for the vibration scenario; choose from {', '.join(EFFECTS)}")
        bad = set(params) - set(EFFECTS[name])
        if bad:
            raise UsageError(f"effect {name}: unknown parameter(s) {', '.join(sorted(bad))}")
        if name == "noise":
            noise_level = params.get("level", 1.0)
        else:
            model_error = params.get("level", 0.15)
    if noise_level < 0 or not 0 <= model_error < 1:
        raise UsageError("noise level must be >= 0 and model-error level in [0, 1)")
    log, truth = simulate_vibration(terrains=_split(terrain), left=_split(left), right=_split(right),
                                    speed=speed, duration=duration, seed=seed, rate_hz=rate,
                                    model=vehicle_model, noise_level=noise_level, model_error=model_error)
    truth["effects"] = [{"name": n, **p} for n, p in parse_effects(effect)]
    write_simulated(log, truth, output, fmt, force)
