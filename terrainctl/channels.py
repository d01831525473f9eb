"""The canonical channel table (name, SI unit, description) and unit conversion.

Everything inside terrainctl is SI; conversion happens once, at ingestion (``to_si``)
or at output when a user asks for another unit (``from_si``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from .errors import ProfileError

WHEELS = ("l", "r", "fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class ChannelSpec:
    name: str
    unit: str
    description: str
    kind: str = "numeric"  # "numeric" or "label"


def _build_table() -> dict[str, ChannelSpec]:
    rows: list[ChannelSpec] = [
        ChannelSpec("cmd_speed", "m/s", "commanded linear speed"),
        ChannelSpec("cmd_yaw_rate", "rad/s", "commanded rate of turn"),
        ChannelSpec("odom_speed", "m/s", "linear speed from wheel odometry"),
        ChannelSpec("odom_yaw_rate", "rad/s", "rate of turn from wheel odometry"),
        ChannelSpec("motor_temperature", "degC", "motor (winding or case) temperature"),
        ChannelSpec("battery_voltage", "V", "battery / bus voltage"),
        ChannelSpec("wheel_torque", "N*m", "single-wheel testbed: driving torque"),
        ChannelSpec("normal_load", "N", "single-wheel testbed: vertical load W"),
        ChannelSpec("sinkage", "m", "single-wheel testbed: wheel sinkage z"),
        ChannelSpec("wheel_omega", "rad/s", "single-wheel testbed: wheel angular speed"),
        ChannelSpec("carriage_speed", "m/s", "single-wheel testbed: carriage (forward) speed V"),
        ChannelSpec("drawbar_pull", "N", "single-wheel testbed: measured drawbar pull DP"),
        ChannelSpec("motor_current", "A", "single-wheel testbed: drive motor current"),
        ChannelSpec("terrain", "", "terrain label", kind="label"),
        ChannelSpec("run", "", "run label", kind="label"),
    ]
    for axis in "xyz":
        rows.append(ChannelSpec(f"gyro_{axis}", "rad/s", f"gyro angular rate about {axis}"))
        rows.append(ChannelSpec(f"accel_{axis}", "m/s^2", f"specific force along {axis}"))
    for w in WHEELS:
        rows.append(ChannelSpec(f"wheel_speed_{w}", "m/s", f"wheel/track surface speed, {w}"))
        rows.append(ChannelSpec(f"wheel_omega_{w}", "rad/s", f"wheel angular speed, {w}"))
        rows.append(ChannelSpec(f"motor_current_{w}", "A", f"motor current, {w}"))
    rows.append(ChannelSpec("terrain_l", "", "terrain label under the left side", kind="label"))
    rows.append(ChannelSpec("terrain_r", "", "terrain label under the right side", kind="label"))
    rows.append(ChannelSpec("vertical_velocity", "m/s", "body vertical velocity"))
    rows.append(ChannelSpec("pitch_rate", "rad/s", "body pitch rate (= gyro_y on a level IMU)"))
    rows.append(ChannelSpec("roll_rate", "rad/s", "body roll rate (= gyro_x on a level IMU)"))
    return {r.name: r for r in rows}


CHANNELS: dict[str, ChannelSpec] = _build_table()


def is_canonical(name: str) -> bool:
    return name in CHANNELS


def canonical_unit(name: str) -> str:
    return CHANNELS[name].unit


# Unit conversion: each unit is (SI unit it converts to, factor, offset): si = v * factor + offset.
_UNITS: dict[str, tuple[str, float, float]] = {
    "": ("", 1.0, 0.0),
    "1": ("", 1.0, 0.0),
    "m/s": ("m/s", 1.0, 0.0),
    "mm/s": ("m/s", 1e-3, 0.0),
    "cm/s": ("m/s", 1e-2, 0.0),
    "km/h": ("m/s", 1 / 3.6, 0.0),
    "rad/s": ("rad/s", 1.0, 0.0),
    "deg/s": ("rad/s", math.pi / 180.0, 0.0),
    "rpm": ("rad/s", 2 * math.pi / 60.0, 0.0),
    "m/s^2": ("m/s^2", 1.0, 0.0),
    "g": ("m/s^2", 9.80665, 0.0),
    "mg": ("m/s^2", 9.80665e-3, 0.0),
    "A": ("A", 1.0, 0.0),
    "mA": ("A", 1e-3, 0.0),
    "V": ("V", 1.0, 0.0),
    "mV": ("V", 1e-3, 0.0),
    "N": ("N", 1.0, 0.0),
    "kN": ("N", 1e3, 0.0),
    "N*m": ("N*m", 1.0, 0.0),
    "N·m": ("N*m", 1.0, 0.0),
    "Nm": ("N*m", 1.0, 0.0),
    "mN*m": ("N*m", 1e-3, 0.0),
    "m": ("m", 1.0, 0.0),
    "mm": ("m", 1e-3, 0.0),
    "cm": ("m", 1e-2, 0.0),
    "degC": ("degC", 1.0, 0.0),
    "K": ("degC", 1.0, -273.15),
    "degF": ("degC", 5.0 / 9.0, -32.0 * 5.0 / 9.0),
    "s": ("s", 1.0, 0.0),
    "ms": ("s", 1e-3, 0.0),
    "us": ("s", 1e-6, 0.0),
    "ns": ("s", 1e-9, 0.0),
    "rad": ("rad", 1.0, 0.0),
    "deg": ("rad", math.pi / 180.0, 0.0),
    "Pa": ("Pa", 1.0, 0.0),
    "kPa": ("Pa", 1e3, 0.0),
}

_ALIASES = {"m/s2": "m/s^2", "m/s²": "m/s^2", "°/s": "deg/s", "°C": "degC", "C": "degC",
            "Nm": "N*m", "N.m": "N*m", "N m": "N*m", "rad/sec": "rad/s", "deg/sec": "deg/s"}


def normalize_unit(unit: str) -> str:
    u = (unit or "").strip()
    u = _ALIASES.get(u, u)
    if u not in _UNITS:
        raise ProfileError(f"unknown unit {unit!r}; known: {', '.join(sorted(k for k in _UNITS if k))}")
    return u


def si_unit_of(unit: str) -> str:
    return _UNITS[normalize_unit(unit)][0]


def conversion(unit: str, target: str) -> tuple[float, float]:
    """(factor, offset) with target_value = value * factor + offset; both must share an SI base."""
    u, t = normalize_unit(unit), normalize_unit(target)
    su, fu, ou = _UNITS[u]
    st, ft, ot = _UNITS[t]
    if su != st:
        raise ProfileError(f"cannot convert {unit!r} to {target!r} (different quantities)")
    # value -> si: v*fu + ou ; si -> target: (si - ot)/ft
    return fu / ft, (ou - ot) / ft


def to_canonical(channel: str, unit: str) -> tuple[float, float]:
    """(factor, offset) to convert values in ``unit`` to the canonical unit of ``channel``."""
    if channel not in CHANNELS:
        return conversion(unit, si_unit_of(unit))
    spec = CHANNELS[channel]
    if spec.kind == "label":
        return 1.0, 0.0
    return conversion(unit, spec.unit)


_CHANNEL_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def valid_channel_name(name: str) -> bool:
    return bool(_CHANNEL_NAME.match(name))
