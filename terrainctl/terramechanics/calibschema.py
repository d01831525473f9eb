"""The schema of a drawbar calibration file (``fit --model drawbar --calibrate``), checked with
pydantic: strict types (``version: 1.0`` is not 1), finite numbers, a positive wheel, bounded
lists. The checksum beside it detects accidents, not tampering; this check is what keeps an
edited file from reaching the arithmetic."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import (BaseModel, ConfigDict, Field, StrictFloat, StrictInt, StrictStr,
                      ValidationError)

from ..errors import ModelFileError

Num = Annotated[Union[StrictInt, StrictFloat], Field(allow_inf_nan=False, ge=-1e12, le=1e12)]
Pos = Annotated[Union[StrictInt, StrictFloat], Field(allow_inf_nan=False, gt=0, le=1e3)]


class CalibrationDoc(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True)
    format: Literal["terrainctl-drawbar-calibration"]
    version: Annotated[StrictInt, Field(ge=1, le=1)]
    model: Literal["drawbar"]
    form: Annotated[StrictStr, Field(max_length=1000)] = ""
    k1: Num
    k2: Num
    k3: Num
    n_samples: Annotated[StrictInt, Field(ge=1, le=1 << 40)]
    wheel_radius: Pos
    wheel_width: Pos
    residual_sd: Annotated[Num, Field(ge=0)]
    sources: Annotated[list[Annotated[StrictStr, Field(max_length=4096)]], Field(max_length=100_000)] = []
    stderr: dict[Literal["k1", "k2", "k3"], Annotated[Num, Field(ge=0)]] = {}
    sha256: Annotated[StrictStr, Field(pattern=r"^[0-9a-f]{64}$")]


def validate_calibration(doc: Any, where: str) -> None:
    try:
        CalibrationDoc.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        loc = ".".join(str(x) for x in err.get("loc", ())) or "document"
        raise ModelFileError(f"{where}: invalid calibration file: {loc}: "
                             f"{str(err.get('msg', 'invalid')).removeprefix('Value error, ')}") from None
