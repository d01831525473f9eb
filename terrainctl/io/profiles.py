"""Profiles: TOML files that map log fields (CSV columns or ROS topic field paths) to channels.

Format (docs/profiles.md):

    name = "borealtc-husky"
    description = "..."
    [geometry]                      # optional, used by analyses (metres)
    wheel_radius = 0.13
    [[map]]
    source = "wz"                   # CSV column, or "/topic.field.path" (Foxglove style)
    channel = "gyro_z"
    unit = "rad/s"                  # unit of the source; converted to the channel's SI unit
    scale = 1.0                     # optional extra factor (use -1 to flip a sign)
    [[map]]
    type = "sensor_msgs/msg/Imu"    # or: match any topic of this message type ...
    field = "angular_velocity.z"    # ... and read this field path
    channel = "gyro_z"
    [[channel]]                     # optional extra channels with units
    name = "wheel_slip_est"
    unit = ""
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..channels import CHANNELS, normalize_unit, to_canonical, valid_channel_name
from ..errors import ProfileError, TerrainctlError


@dataclass(frozen=True)
class Mapping:
    channel: str
    source: str = ""          # CSV column or "/topic.field.path"
    type: str = ""            # message type to match (alternative to a topic in ``source``)
    field: str = ""           # field path within messages of ``type``
    unit: str = ""
    scale: float = 1.0
    offset: float = 0.0

    @property
    def topic(self) -> str:
        """Topic part of a Foxglove-style source: everything before the first '.'."""
        if self.source.startswith("/"):
            return self.source.split(".", 1)[0]
        return ""

    @property
    def field_path(self) -> str:
        if self.type:
            return self.field
        if self.source.startswith("/"):
            parts = self.source.split(".", 1)
            return parts[1] if len(parts) > 1 else ""
        return self.source

    def factor_offset(self, unit_of_channel: str | None = None) -> tuple[float, float]:
        """(factor, offset): canonical = raw * factor + offset, including scale/offset."""
        f, o = to_canonical(self.channel, self.unit or (unit_of_channel or ""))
        return f * self.scale, o * self.scale + self.offset


@dataclass(frozen=True)
class Profile:
    name: str
    description: str = ""
    maps: tuple[Mapping, ...] = ()
    extra_channels: dict[str, str] = field(default_factory=dict)  # name -> SI unit
    geometry: dict[str, float] = field(default_factory=dict)
    kind: str = ""  # "csv", "ros" or "" (any)
    path: str = ""  # file it came from, "" for built-ins loaded by name
    joint_effort: str = ""  # what JointState effort holds: "current" (A), "torque", "" unknown
    sensors: dict[str, Any] = field(default_factory=dict)  # how sensors report (SENSOR_KEYS)

    def unit_of(self, channel: str) -> str:
        if channel in CHANNELS:
            return CHANNELS[channel].unit
        return self.extra_channels.get(channel, "")


def parse_profile(text: str, origin: str = "<profile>") -> Profile:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{origin}: not valid TOML ({exc})") from None
    return profile_from_dict(data, origin)


def profile_from_dict(data: dict[str, Any], origin: str = "<profile>") -> Profile:
    if not isinstance(data, dict):
        raise ProfileError(f"{origin}: a profile is a TOML table")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ProfileError(f"{origin}: 'name' (text) is required")
    extra: dict[str, str] = {}
    raw_channels = data.get("channel", []) or []
    if not isinstance(raw_channels, list):
        raise ProfileError(f"{origin}: 'channel' must be an array of tables ([[channel]])")
    for ch in raw_channels:
        if not isinstance(ch, dict) or not isinstance(ch.get("name"), str):
            raise ProfileError(f"{origin}: each [[channel]] needs a 'name'")
        cname = ch["name"]
        if not valid_channel_name(cname):
            raise ProfileError(f"{origin}: channel name {cname!r} must be lower_snake_case")
        unit = ch.get("unit", "")
        if not isinstance(unit, str):
            raise ProfileError(f"{origin}: unit of channel {cname!r} must be text")
        extra[cname] = normalize_unit(unit) if unit else ""
    maps: list[Mapping] = []
    raw_maps = data.get("map", []) or []
    if not isinstance(raw_maps, list):
        raise ProfileError(f"{origin}: 'map' must be an array of tables ([[map]])")
    for i, m in enumerate(raw_maps):
        where = f"{origin}: map #{i + 1}"
        if not isinstance(m, dict):
            raise ProfileError(f"{where}: must be a table")
        ch = m.get("channel")
        if not isinstance(ch, str) or not ch:
            raise ProfileError(f"{where}: 'channel' is required")
        if ch not in CHANNELS and ch not in extra:
            raise ProfileError(f"{where}: unknown channel {ch!r} (declare it with [[channel]])")
        source, mtype, fld = m.get("source", ""), m.get("type", ""), m.get("field", "")
        if not all(isinstance(x, str) for x in (source, mtype, fld)):
            raise ProfileError(f"{where}: source/type/field must be text")
        if not source and not (mtype and fld):
            raise ProfileError(f"{where}: give 'source', or 'type' and 'field'")
        unit = m.get("unit", "")
        if not isinstance(unit, str):
            raise ProfileError(f"{where}: 'unit' must be text")
        try:
            scale = float(m.get("scale", 1.0))
            offset = float(m.get("offset", 0.0))
        except (TypeError, ValueError):
            raise ProfileError(f"{where}: 'scale' and 'offset' must be numbers") from None
        mp = Mapping(channel=ch, source=source, type=mtype, field=fld, unit=unit,
                     scale=scale, offset=offset)
        target_unit = CHANNELS[ch].unit if ch in CHANNELS else extra[ch]
        try:
            if CHANNELS.get(ch) is None or CHANNELS[ch].kind != "label":
                if unit:
                    from ..channels import conversion
                    if target_unit:
                        conversion(unit, target_unit)
                    else:
                        normalize_unit(unit)
        except ProfileError as exc:
            raise ProfileError(f"{where}: {exc}") from None
        if mtype or source.startswith("/"):
            from .fieldpath import validate_mappings
            try:
                validate_mappings([mp])
            except ProfileError as exc:
                raise ProfileError(f"{where}: {exc}") from None
        maps.append(mp)
    geometry = data.get("geometry", {}) or {}
    if not isinstance(geometry, dict) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in geometry.values()):
        raise ProfileError(f"{origin}: [geometry] holds numbers only")
    kind = data.get("kind", "") or ""
    if not isinstance(kind, str) or kind not in ("", "csv", "ros"):
        raise ProfileError(f"{origin}: kind must be 'csv' or 'ros'")
    effort = data.get("joint_effort", "") or ""
    if effort not in ("", "current", "torque"):
        raise ProfileError(f"{origin}: joint_effort must be 'current' or 'torque'")
    return Profile(name=name, description=str(data.get("description", "")), maps=tuple(maps),
                   extra_channels=extra, geometry={k: float(v) for k, v in geometry.items()},
                   kind=kind, path=origin, joint_effort=effort,
                   sensors=check_sensors(data.get("sensors", {}) or {}, origin))


def check_sensors(sensors: Any, origin: str, strict: bool = True) -> dict[str, Any]:
    """A profile's or metadata file's ``sensors`` table with its pairing keys validated
    (ProfileError on a mistake). ``strict`` (profiles): no other keys; a metadata file's
    ``sensors`` may also describe placement and keeps its other keys as they are."""
    from ..log import SENSOR_KEYS, parse_delay, parse_noise_sd, parse_window
    if not isinstance(sensors, dict):
        raise ProfileError(f"{origin}: [sensors] must be a table")
    unknown = sorted(set(sensors) - set(SENSOR_KEYS))
    if unknown and strict:
        raise ProfileError(f"{origin}: unknown [sensors] key(s) {', '.join(unknown)} "
                           f"(known: {', '.join(SENSOR_KEYS)})")
    out: dict[str, Any] = {k: sensors[k] for k in unknown}
    try:
        if "current_window" in sensors:
            out["current_window"] = parse_window(sensors["current_window"], f"{origin}: [sensors]")
        if "current_delay" in sensors:
            out["current_delay"] = parse_delay(sensors["current_delay"], f"{origin}: [sensors]")
        if "noise_sd" in sensors:
            out["noise_sd"] = parse_noise_sd(sensors["noise_sd"], f"{origin}: [sensors]")
    except TerrainctlError as exc:
        raise ProfileError(str(exc)) from None
    return out


def builtin_profile_names() -> list[str]:
    files = resources.files("terrainctl.io").joinpath("profiles")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def builtin_profiles() -> list[Profile]:
    return [load_profile(n) for n in builtin_profile_names()]


def load_profile(name_or_path: str) -> Profile:
    """A built-in profile by name, or a TOML file by path."""
    names = builtin_profile_names()
    if name_or_path in names:
        res = resources.files("terrainctl.io").joinpath("profiles", f"{name_or_path}.toml")
        return parse_profile(res.read_text(encoding="utf-8"), origin=name_or_path)
    p = Path(name_or_path)
    if p.is_file():
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ProfileError(f"{p}: cannot read profile ({exc})") from None
        return parse_profile(text, origin=str(p))
    raise ProfileError(f"unknown profile {name_or_path!r}: not a file and not one of {', '.join(names)}")
