"""Job records -> one table (Parquet): a row per log, the result's scalars as columns.

Nested result objects are flattened with dotted names (``result.fits.exponential.i_max``);
lists stay whole as JSON text, and the full result is kept in ``result_json``, so nothing is
lost and heterogeneous results (different commands, failures) share one schema.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from ..io.atomic import atomic_path

BASE_COLUMNS = ("log", "command", "status", "exit_code", "error", "duration_s", "output",
                "inputs", "result_json")


def _flatten(prefix: str, obj: Any, out: dict[str, Any]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}.{k}", v, out)
    elif isinstance(obj, list):
        out[prefix] = json.dumps(obj, allow_nan=False)
    elif isinstance(obj, float) and not math.isfinite(obj):
        out[prefix] = None
    else:
        out[prefix] = obj


def records_frame(records: list[dict[str, Any]]) -> pd.DataFrame:
    rows = []
    for rec in records:
        row = {k: rec.get(k) for k in ("log", "command", "status", "exit_code", "error",
                                       "duration_s", "output")}
        row["inputs"] = json.dumps(rec.get("inputs", []))
        res = rec.get("result")
        row["result_json"] = None if res is None else json.dumps(res, allow_nan=False)
        if res is not None:
            flat: dict[str, Any] = {}
            _flatten("result", res, flat)
            row.update(flat)
        rows.append(row)
    df = pd.DataFrame(rows, columns=None)
    for col in BASE_COLUMNS:
        if col not in df.columns:
            df[col] = None
    # A column mixing numbers with text (e.g. null vs "n/a") cannot be typed; keep it as text.
    for col in df.columns:
        if df[col].dtype == object:
            kinds = {type(v) for v in df[col] if v is not None and not (isinstance(v, float) and math.isnan(v))}
            if len(kinds) > 1 and not kinds <= {int, float}:
                df[col] = df[col].map(lambda v: None if v is None else str(v))
    ordered = list(BASE_COLUMNS) + sorted(c for c in df.columns if c not in BASE_COLUMNS)
    return df[ordered].sort_values("log", kind="stable").reset_index(drop=True)


def write_table(records: list[dict[str, Any]], path: str | Path) -> pd.DataFrame:
    df = records_frame(records)
    with atomic_path(path) as tmp:
        df.to_parquet(tmp, index=False)
    return df
