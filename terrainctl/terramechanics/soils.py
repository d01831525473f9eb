"""Soil and wheel parameters (SI) and the soil tables of methods.md section 2.4.

Table units are converted here once: k_c kN/m^(n+1) -> N/m^(n+1), k_phi kN/m^(n+2) -> N/m^(n+2),
c kPa -> Pa, phi deg -> rad. The shear modulus k (m) comes from the Shibly/Iagnemma set where it
gives one, otherwise from the guidance values (loose sand 0.025, firm sandy soil 0.01, compacted
clay 0.006, snow 0.025-0.05).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

from ..errors import UsageError

# Unit weight of dry soil is ~15-17 kN/m^3; it only enters bulldozing, so one default suffices.
DEFAULT_GAMMA = 15_000.0


@dataclass(frozen=True)
class Soil:
    """Bekker pressure-sinkage (n, k_c, k_phi) and Mohr–Coulomb/Janosi shear (c, phi, k)."""

    n: float          # sinkage exponent (-)
    k_c: float        # cohesive modulus, N/m^(n+1)
    k_phi: float      # frictional modulus, N/m^(n+2)
    c: float          # cohesion, Pa
    phi: float        # internal friction angle, rad
    k: float          # shear deformation modulus, m
    gamma: float = DEFAULT_GAMMA   # unit weight, N/m^3
    name: str = ""

    def with_(self, **changes: Any) -> "Soil":
        return replace(self, **changes)

    @property
    def phi_deg(self) -> float:
        return math.degrees(self.phi)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["c_kpa"] = self.c / 1e3
        d["phi_deg"] = self.phi_deg
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Soil":
        keys = ("n", "k_c", "k_phi", "c", "phi", "k", "gamma", "name")
        return cls(**{k: d[k] for k in keys if k in d})


@dataclass(frozen=True)
class Wheel:
    radius: float   # m
    width: float    # m

    def to_dict(self) -> dict[str, float]:
        return {"radius": self.radius, "width": self.width}


def _table(name: str, n: float, k_c_kn: float, k_phi_kn: float, c_kpa: float, phi_deg: float,
           k_m: float) -> Soil:
    return Soil(n=n, k_c=k_c_kn * 1e3, k_phi=k_phi_kn * 1e3, c=c_kpa * 1e3,
                phi=math.radians(phi_deg), k=k_m, name=name)


SOILS: dict[str, Soil] = {
    # Shibly/Iagnemma set (with its shear modulus k): the chapter's soils.
    "dry_sand": _table("dry_sand", 1.1, 0.9, 1523.4, 1.0, 30.0, 0.025),
    "sandy_loam": _table("sandy_loam", 0.7, 5.3, 1515.0, 1.7, 29.0, 0.025),
    "clayey_soil": _table("clayey_soil", 0.5, 13.2, 692.2, 4.14, 13.0, 0.01),
    # Wong, Theory of Ground Vehicles, Table 2.3, k from the guidance values.
    "dry_sand_lll": _table("dry_sand_lll", 1.1, 0.99, 1528.43, 1.04, 28.0, 0.025),
    "sandy_loam_lll": _table("sandy_loam_lll", 0.7, 5.27, 1515.04, 1.72, 29.0, 0.025),
    "sandy_loam_michigan": _table("sandy_loam_michigan", 0.9, 52.53, 1127.97, 4.83, 20.0, 0.01),
    "clayey_soil_thailand": _table("clayey_soil_thailand", 0.5, 13.19, 692.15, 4.14, 13.0, 0.01),
    "heavy_clay_wes": _table("heavy_clay_wes", 0.13, 12.70, 1555.95, 68.95, 34.0, 0.006),
    "lean_clay_wes": _table("lean_clay_wes", 0.2, 16.43, 1724.69, 68.95, 20.0, 0.006),
    "lete_sand": _table("lete_sand", 0.79, 102.0, 5301.0, 1.3, 31.1, 0.025),
    "snow_us": _table("snow_us", 1.6, 4.37, 196.72, 1.03, 19.7, 0.04),
    "snow_sweden": _table("snow_sweden", 1.44, 10.55, 66.08, 6.0, 20.7, 0.04),
    # Lunar nominal regolith (phi 30-40 deg, nominal 35).
    "lunar_nominal": _table("lunar_nominal", 1.0, 1.4, 820.0, 0.17, 35.0, 0.018),
}


def get_soil(name_or_soil: "str | Soil") -> Soil:
    if isinstance(name_or_soil, Soil):
        return name_or_soil
    key = str(name_or_soil).strip().lower().replace("-", "_").replace(" ", "_")
    if key not in SOILS:
        raise UsageError(f"unknown soil {name_or_soil!r}; choose one of {', '.join(SOILS)}")
    return SOILS[key]
