"""Options and output shared by every `terrainctl simulate <scenario>` command."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import UsageError
from ..io import WRITE_FORMATS, log_metadata, write_log
from ..log import Log
from .common import info

FORMAT_OPT = typer.Option("csv", "--format", "-f", help="csv | mcap | mcap-json | bag | ros2")
OUTPUT_OPT = typer.Option(..., "--output", "-o", help="Output log path (a folder for ros2).")
FORCE_OPT = typer.Option(False, "--force", help="Replace a ROS 2 bag folder written earlier at --output.")
SEED_OPT = typer.Option(0, "--seed", help="Random seed (same seed, same bytes).")
EFFECT_OPT = typer.Option(None, "--effect", "-e",
                          help="Physical/sensor effect NAME[:param=value,...]; repeatable.")


def parse_effect(spec: str) -> tuple[str, dict[str, float]]:
    """'bulldozing:scale=1.5,gamma=15000' -> ('bulldozing', {'scale': 1.5, 'gamma': 15000.0})."""
    name, _, rest = spec.partition(":")
    name = name.strip()
    if not name:
        raise UsageError(f"--effect {spec!r}: empty effect name")
    params: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, val = item.partition("=")
        if not eq:
            raise UsageError(f"--effect {spec!r}: expected param=value, got {item!r}")
        try:
            params[key.strip()] = float(val)
        except ValueError:
            raise UsageError(f"--effect {spec!r}: {key.strip()} must be a number, got {val!r}") from None
    return name, params


def parse_effects(specs: list[str] | None) -> list[tuple[str, dict[str, float]]]:
    return [parse_effect(s) for s in (specs or [])]


def write_simulated(log: Log, truth: dict, output: Path, fmt: str, force: bool = False) -> None:
    if fmt not in WRITE_FORMATS:
        raise UsageError(f"--format must be one of {', '.join(WRITE_FORMATS)}")
    from ..io.ros_write import rounded_log
    # Owner-knowable facts (geometry, vehicle) go to <log>.meta.json, the answers to
    # <log>.truth.json: a real log comes with the first, never the second.
    write_log(rounded_log(log), output, fmt, truth=truth, metadata=log_metadata(log),
              replace_folder=force)
    info(f"wrote {output} ({fmt}, {log.duration_s:.1f} s, {len(log.channels)} channels), "
         f"{output.name}.meta.json and {output.name}.truth.json")
