"""Vehicle vibration transfer-function models (Collins & Coyle 2008, methods.md section 4).

A model maps the four wheel-profile displacements X1..X4 (m) to body vertical velocity (m/s),
pitch rate and roll rate (rad/s):

    [Ydot; w_pitch; w_roll] = [G1 G1 G1 G1; G2 G2 -G2 -G2; G3 -G3 -G3 G3] [X1; X2; X3; X4]

Wheel order (the paper's Fig 6, read off the signs): X1 front-left, X2 front-right,
X3 rear-right, X4 rear-left. So X1 and X4 share the left side, X1 and X2 the front axle.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelFileError
from ..formatting import value_text

VEHICLE_SCHEMA = "terrainctl.vehicle_model"
VEHICLE_VERSION = 1


@dataclass(frozen=True)
class TransferFunction:
    num: tuple[float, ...]  # polynomial in s, highest power first
    den: tuple[float, ...]

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        s = 2j * np.pi * np.asarray(f_hz, dtype=np.float64)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def discrete(self, fs: float) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear (Tustin) discretisation at sample rate fs."""
        from scipy import signal  # lazy: keeps `terrainctl --help` fast
        return signal.bilinear(self.num, self.den, fs)

    def to_dict(self) -> dict[str, Any]:
        return {"num": list(self.num), "den": list(self.den)}


@dataclass(frozen=True)
class VehicleModel:
    name: str
    g1: TransferFunction  # wheel displacement -> vertical velocity
    g2: TransferFunction  # -> pitch rate
    g3: TransferFunction  # -> roll rate
    wheelbase_m: float
    track_m: float
    notes: str = ""
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"schema": VEHICLE_SCHEMA, "version": VEHICLE_VERSION, "name": self.name,
                "G1": self.g1.to_dict(), "G2": self.g2.to_dict(), "G3": self.g3.to_dict(),
                "wheelbase_m": self.wheelbase_m, "track_m": self.track_m, "notes": self.notes}

    def fingerprint(self) -> str:
        d = self.to_dict()
        d.pop("notes", None)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def perturbed(self, level: float, rng: np.random.Generator) -> "VehicleModel":
        """Random relative error of up to ``level`` on every coefficient (the paper's model-error
        study: 0-15 % costs little, 40 % makes classification very hard)."""
        def jitter(tf: TransferFunction) -> TransferFunction:
            n = np.asarray(tf.num) * (1 + rng.uniform(-level, level, len(tf.num)))
            d = np.asarray(tf.den) * (1 + rng.uniform(-level, level, len(tf.den)))
            return TransferFunction(tuple(map(float, n)), tuple(map(float, d)))
        return VehicleModel(f"{self.name}+error{level:g}", jitter(self.g1), jitter(self.g2),
                            jitter(self.g3), self.wheelbase_m, self.track_m, self.notes)


def pioneer3at() -> VehicleModel:
    """The Pioneer 3-AT model exactly as methods.md section 4 states the paper's Eq 12.

    Its G1 denominator constant (3600) is a tenth of 4k = 36000 implied by the structure
    G1 = (c s^2 + k s)/(m s^2 + 4 c s + 4 k) with c = 100, k = 9000 (G2 and G3 are consistent
    with their structure); see ``pioneer3at_4k`` for the self-consistent variant."""
    return VehicleModel(
        "pioneer3at",
        TransferFunction((100.0, 9000.0, 0.0), (12.0, 400.0, 3600.0)),
        TransferFunction((14.0, 1260.0, 0.0), (0.12, 7.84, 704.6)),
        TransferFunction((20.0, 1800.0, 0.0), (0.2, 16.0, 1440.0)),
        wheelbase_m=0.28, track_m=0.40,
        notes="Collins & Coyle 2008 Eq 12 as in methods.md; L2 = 0.14 m, L1 = 0.20 m from G2, G3")


def pioneer3at_4k() -> VehicleModel:
    base = pioneer3at()
    return VehicleModel("pioneer3at-4k", TransferFunction((100.0, 9000.0, 0.0), (12.0, 400.0, 36000.0)),
                        base.g2, base.g3, base.wheelbase_m, base.track_m,
                        notes="Eq 12 with the G1 denominator constant 4k = 36000")


def husky() -> VehicleModel:
    """Clearpath Husky A200, identified by terrainctl.vibration.sysid from the 14 straight
    drives of the BorealTC development runs (`terrainctl identify-vehicle ... --mass 70
    --track 0.555 --wheelbase 0.6`): vertical mode 9.33 Hz, damping ratio 0.48; roll 17.97 Hz,
    0.39. Coefficients rounded to four significant digits; a slow test re-identifies them."""
    return VehicleModel(
        "husky",
        TransferFunction((989.3, 60190.0, 0.0), (70.0, 3957.0, 240800.0)),
        TransferFunction((123.4, 18060.0, 0.0), (1.699, 148.1, 21670.0)),
        TransferFunction((114.2, 16700.0, 0.0), (1.454, 126.7, 18540.0)),
        wheelbase_m=0.6, track_m=0.555,
        notes="identified from BorealTC straight drives: vertical 9.33 Hz / 0.48, roll 17.97 Hz / 0.39; "
              "m 70 kg (dataset), track 0.555 m (manufacturer), wheelbase 0.6 m (dataset); G2 not identified")


BUILTIN_MODELS = {"pioneer3at": pioneer3at, "pioneer3at-4k": pioneer3at_4k, "husky": husky}


def _tf(d: Any, key: str, where: str) -> TransferFunction:
    try:
        num = tuple(float(x) for x in d[key]["num"])
        den = tuple(float(x) for x in d[key]["den"])
    except (KeyError, TypeError, ValueError):
        raise ModelFileError(f"{where}: {key} needs numeric 'num' and 'den' lists") from None
    if not den or not any(den) or len(num) > len(den):
        raise ModelFileError(f"{where}: {key} must be proper with a nonzero denominator")
    if not all(np.isfinite(num + den)):
        raise ModelFileError(f"{where}: {key} has non-finite coefficients")
    return TransferFunction(num, den)


def model_from_dict(d: Any, where: str = "<model>") -> VehicleModel:
    if not isinstance(d, dict):
        raise ModelFileError(f"{where}: not a JSON object")
    if d.get("schema", VEHICLE_SCHEMA) != VEHICLE_SCHEMA:
        raise ModelFileError(f"{where}: schema {value_text(d.get('schema'))} is not {VEHICLE_SCHEMA!r}")
    if int(d.get("version", VEHICLE_VERSION)) != VEHICLE_VERSION:
        raise ModelFileError(f"{where}: unsupported vehicle model version {value_text(d.get('version'))}")
    try:
        wb = float(d.get("wheelbase_m", 0.28))
        tr = float(d.get("track_m", 0.40))
    except (TypeError, ValueError):
        raise ModelFileError(f"{where}: wheelbase_m/track_m must be numbers") from None
    return VehicleModel(str(d.get("name", Path(where).stem)), _tf(d, "G1", where), _tf(d, "G2", where),
                        _tf(d, "G3", where), wb, tr, str(d.get("notes", "")))


def load_vehicle_model(spec: str | Path | dict | VehicleModel | None) -> VehicleModel:
    """A built-in name, a JSON file of numerator/denominator coefficients, a dict, or a model."""
    if spec is None:
        return pioneer3at()
    if isinstance(spec, VehicleModel):
        return spec
    if isinstance(spec, dict):
        return model_from_dict(spec)
    if str(spec) in BUILTIN_MODELS:
        return BUILTIN_MODELS[str(spec)]()
    p = Path(spec)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelFileError(f"{p}: cannot read vehicle model ({exc})") from None
    return model_from_dict(d, str(p))


def virtual_input_spectra(model: VehicleModel, f_hz: np.ndarray, vz_spec: np.ndarray,
                          roll_spec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right virtual inputs from Eq 17: [X1; X2] = [2G1 2G1; 2G3 -2G3]^-1 [Ydot; w_roll].

    Closed form of the 2x2 inverse: X1 = (Ydot/G1 + w_roll/G3)/4, X2 = (Ydot/G1 - w_roll/G3)/4.
    Bins where G1 or G3 vanish (DC) come back as NaN."""
    g1 = model.g1.response(f_hz)
    g3 = model.g3.response(f_hz)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = vz_spec / g1
        b = roll_spec / g3
    left = (a + b) / 4.0
    right = (a - b) / 4.0
    bad = (np.abs(g1) < 1e-12) | (np.abs(g3) < 1e-12)
    left = np.where(bad, np.nan, left)
    right = np.where(bad, np.nan, right)
    return left, right
