"""CSV logs: reading (one or several files = one run) and writing.

Written CSV files are "sparse-wide": a time column ``t`` (s) holding the union of all
channels' stamps, one column per channel, and empty cells where a channel has no sample. So
channels at different rates round-trip exactly (each keeps its native stamps).
"""

from __future__ import annotations

import csv
import io
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..channels import CHANNELS
from ..errors import InputError
from ..formatting import value_text
from ..log import Log
from .atomic import atomic_path
from .damage import damaged
from .profiles import Mapping, Profile

TIME_COLUMNS_S = ("t", "time", "__time", "time_s", "timestamp")
TIME_COLUMNS_NS = ("%time",)
# Beyond this magnitude a value's square overflows float64: no physical channel gets there,
# it is damage (a "1e308" cell), and keeping it would only turn statistics into inf.
MAX_MAGNITUDE = 1e150
_NAN_TOKENS = ("", "nan", "-nan", "na", "n/a", "null", "none")


def read_header(path: Path) -> list[str]:
    try:
        with path.open("r", encoding="utf-8-sig", newline="") as f:
            line = f.readline()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read as text ({exc})") from None
    if not line.strip():
        raise InputError(f"{path}: empty CSV (no header)")
    return [h.strip() for h in next(csv.reader([line], delimiter=_sniff_delimiter(line)))]


def _sniff_delimiter(line: str) -> str:
    counts = {d: line.count(d) for d in (",", "\t", ";")}
    return max(counts, key=counts.get)


def _time_seconds(df: pd.DataFrame, path: Path) -> tuple[np.ndarray, str]:
    cols = list(df.columns)
    for c in TIME_COLUMNS_NS:
        if c in cols:
            return _numeric(df[c], path, c) * 1e-9, c
    for c in TIME_COLUMNS_S:
        if c in cols:
            return _numeric(df[c], path, c), c
    raise InputError(f"{path}: no time column (expected one of "
                     f"{', '.join(TIME_COLUMNS_S + TIME_COLUMNS_NS)})")


def _numeric(col: pd.Series, path: Path, name: str) -> np.ndarray:
    if pd.api.types.is_numeric_dtype(col):
        return col.to_numpy(dtype=np.float64)
    text = col.astype(str).str.strip()
    conv = pd.to_numeric(text.where(text != "", None), errors="coerce")
    # Blank cells and spelled-out NaNs are missing values, anything else unparsable is an error.
    missing = col.isna() | text.str.lower().isin(_NAN_TOKENS)
    bad = conv.isna() & ~missing
    if bad.any():
        row = int(np.argmax(bad.to_numpy())) + 2  # 1-based, after the header line
        raise InputError(f"{path}: non-numeric value {str(col[bad].iloc[0])!r} in column "
                         f"{name!r} at line {row}")
    return conv.to_numpy(dtype=np.float64)


def _check_time(t: np.ndarray, path: Path, name: str) -> None:
    if t.size == 0:
        raise InputError(f"{path}: no data rows")
    if not np.all(np.isfinite(t)):
        row = int(np.argmax(~np.isfinite(t))) + 2
        raise InputError(f"{path}: missing or non-finite time in column {name!r} at line {row}")
    dt = np.diff(t)
    if np.any(dt < 0):
        row = int(np.argmax(dt < 0)) + 3
        raise InputError(f"{path}: time goes backwards in column {name!r} at line {row}")
    if np.any(dt == 0):
        row = int(np.argmax(dt == 0)) + 3
        raise InputError(f"{path}: duplicate timestamp {value_text(t[row - 2])} in column {name!r} at line {row}")


def _mappings_for(columns: list[str], profile: Profile) -> list[Mapping]:
    if profile.maps:
        return [m for m in profile.maps if not m.type and not m.source.startswith("/")
                and m.source in columns]
    # Canonical CSV: columns named like channels (canonical or declared extra channels).
    known = set(CHANNELS) | set(profile.extra_channels)
    return [Mapping(channel=c, source=c) for c in columns if c in known]


def read_csv_run(paths: list[Path], profile: Profile) -> Log:
    """Several CSV files sharing one time base form one run."""
    log = Log(channels={}, format="csv", paths=[str(p) for p in paths], time_base="csv:time")
    time_cols = []
    for path in paths:
        header = read_header(path)
        if len(set(header)) != len(header):
            dup = sorted({h for h in header if header.count(h) > 1})
            raise InputError(f"{path}: duplicate column name(s) {', '.join(dup)}")
        try:
            with warnings.catch_warnings():
                # Rows longer than the header: pandas would shift them into an index or drop
                # cells with only a warning; that is malformed input.
                warnings.simplefilter("error", pd.errors.ParserWarning)
                df = pd.read_csv(path, sep=_sniff_delimiter(",".join(header)), dtype=str,
                                 keep_default_na=False, skipinitialspace=True,
                                 encoding="utf-8-sig", index_col=False)
        except (pd.errors.ParserError, pd.errors.ParserWarning, UnicodeDecodeError,
                ValueError) as exc:
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise InputError(f"{path}: malformed CSV ({msg})") from None
        df.columns = [c.strip() for c in df.columns]
        t, tname = _time_seconds(df, path)
        _check_time(t, path, tname)
        log.warnings.extend(_row_damage(path, _sniff_delimiter(",".join(header)), len(header)))
        time_cols.append(tname)
        maps = _mappings_for(list(df.columns), profile)
        mapped = {m.source for m in maps}
        unmapped = [c for c in df.columns if c not in mapped and c != tname]
        if unmapped:
            log.warnings.append(f"{path.name}: columns not mapped to channels: {', '.join(unmapped)}")
        for m in maps:
            if m.channel in log.channels:
                log.warnings.append(f"{path.name}: channel {m.channel} already read from "
                                    f"{log.channels[m.channel].source}; column {m.source} ignored")
                continue
            raw = df[m.source]
            spec = CHANNELS.get(m.channel)
            if spec is not None and spec.kind == "label":
                vals = raw.astype(str).str.strip().to_numpy(dtype=object)
                keep = vals != ""
                if keep.any():
                    log.add(m.channel, t[keep], vals[keep], unit="", source=f"{path.name}:{m.source}")
                continue
            v = _numeric(raw.replace("", np.nan) if raw.dtype == object else raw, path, m.source)
            bad = np.isinf(v) | (np.abs(np.nan_to_num(v)) > MAX_MAGNITUDE)
            if bad.any():
                row = int(np.argmax(bad)) + 2
                log.warnings.append(damaged(
                    f"{path.name}: {int(bad.sum())} non-finite or out-of-range value(s) in "
                    f"{m.source} (first at line {row}: {str(raw.iloc[row - 2]).strip()!r}) dropped"))
                v = np.where(bad, np.nan, v)
            keep = np.isfinite(v)
            ndrop = int((~keep).sum())
            if ndrop and ndrop < v.size and not _sparse_layout(df, tname):
                log.warnings.append(f"{path.name}: {ndrop} empty/NaN value(s) in {m.source} dropped")
            if not keep.any():
                log.warnings.append(f"{path.name}: column {m.source} holds no numeric values")
                continue
            f, o = m.factor_offset(profile.unit_of(m.channel))
            log.add(m.channel, t[keep], v[keep] * f + o, unit=profile.unit_of(m.channel),
                    source=f"{path.name}:{m.source}")
    log.time_base = f"csv:{time_cols[0]}" if len(set(time_cols)) == 1 else "csv:" + "/".join(time_cols)
    return log


def _row_damage(path: Path, sep: str, ncols: int) -> list[str]:
    """Warnings (or, strict, an error) for rows with fewer cells than the header and for a
    last line without its newline: the marks of a truncated or damaged file."""
    data = path.read_bytes()
    out = []
    if data and not data.endswith((b"\n", b"\r")):
        out.append(damaged(f"{path.name}: the last line has no newline; the file may be "
                           "truncated (its last row may be cut short)"))
    if b'"' in data:
        with path.open("r", encoding="utf-8-sig", newline="") as f:
            widths = np.array([len(r) for r in csv.reader(f, delimiter=sep) if r], dtype=np.int64)
    else:
        arr = np.frombuffer(data, dtype=np.uint8)
        ends = np.flatnonzero(arr == 10)
        if not data.endswith(b"\n"):
            ends = np.append(ends, arr.size)
        starts = np.concatenate([[0], ends[:-1] + 1])
        seps = np.concatenate([[0], np.cumsum(arr == ord(sep))])
        widths = seps[ends] - seps[starts] + 1
        lengths = ends - starts - (arr[np.maximum(ends - 1, 0)] == 13)
        widths = widths[lengths > 0]
    short = np.flatnonzero(widths[1:] < ncols)
    if short.size:
        out.append(damaged(f"{path.name}: {short.size} row(s) with fewer cells than the header "
                           f"(first at data row {int(short[0]) + 1}); their missing cells are empty"))
    return out


def _sparse_layout(df: pd.DataFrame, tname: str) -> bool:
    """A file written by terrainctl (sparse-wide): blanks there are absent samples, not NaNs."""
    return tname == "t"


def write_csv(log: Log, path: str | Path, channels: list[str] | None = None) -> None:
    names = channels or sorted(log.channels)
    t_all = np.unique(np.concatenate([log.channels[n].t for n in names])) if names else np.array([])
    # Stamps at full precision (epoch seconds need 19 digits); values at 10 significant digits.
    cols: dict[str, object] = {"t": np.char.mod("%.9f", t_all)}
    for n in names:
        c = log.channels[n]
        idx = np.searchsorted(t_all, c.t)
        if c.is_label:
            col = np.full(t_all.shape, "", dtype=object)
            col[idx] = c.v
        else:
            col = np.full(t_all.shape, np.nan)
            col[idx] = c.v
        cols[n] = col
    df = pd.DataFrame(cols)
    buf = io.StringIO()
    df.to_csv(buf, index=False, na_rep="", float_format="%.10g")
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")
