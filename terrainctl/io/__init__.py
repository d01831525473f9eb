"""Ingestion facade: paths -> Log (format detected by content) and Log -> files.

``load_log`` treats all given paths as one run (several CSV files at different rates);
``load_runs`` groups paths into runs for analyses over many logs. Format-specific readers
live in their own modules; this facade only dispatches.

Two JSON files may sit beside a log (``<log>.meta.json`` and ``<log>.truth.json``):
- the **metadata** file holds what the owner of the robot or testbed knows (wheel radius and
  width, track width, vehicle model, sensor placement, drive constants; docs/formats.md). A
  user can write it by hand for a real log. Its ``geometry`` goes to ``log.meta["geometry"]``
  (over the profile's), the rest to ``log.meta["metadata"]``; analyses read these.
- the **truth** sidecar holds a simulator's answers (soil, terrain, effects, parameters). It is
  kept in ``log.meta["truth"]`` for scoring only (``--label-from sidecar``, evaluation, the
  truth rows of reports); no analysis reads it (tests/diagnose/test_no_truth.py).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from ..errors import InputError, UsageError
from ..log import Log
from . import detect
from .profiles import Profile, builtin_profiles, load_profile

SIDECAR_SUFFIX = ".truth.json"
METADATA_SUFFIX = ".meta.json"
# Metadata keys a file may hold; geometry values are positive lengths in metres.
METADATA_KEYS = ("geometry", "vehicle", "sensors", "drive", "notes")
WRITE_FORMATS = ("csv", "mcap", "mcap-json", "bag", "ros2")


def _beside(log_path: str | Path, suffix: str) -> Path:
    p = Path(log_path)
    if not p.name:  # "." or "..": a bag folder named by its path
        p = p.resolve()
    return p.with_name(p.name + suffix)


def sidecar_path(log_path: str | Path) -> Path:
    return _beside(log_path, SIDECAR_SUFFIX)


def _read_json_beside(path: Path, what: str) -> Any:
    """The JSON document at ``path`` (None when there is no such file)."""
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: unreadable {what} ({exc})") from None


def read_sidecar(log_path: str | Path) -> dict | None:
    return _read_json_beside(sidecar_path(log_path), "truth sidecar")


def metadata_path(log_path: str | Path) -> Path:
    return _beside(log_path, METADATA_SUFFIX)


def read_metadata(log_path: str | Path) -> dict | None:
    """The owner-knowable metadata file beside a log, validated (None when there is none)."""
    mp = metadata_path(log_path)
    meta = _read_json_beside(mp, "metadata file")
    if meta is None:
        return None
    if not isinstance(meta, dict):
        raise InputError(f"{mp}: metadata must be a JSON object")
    unknown = sorted(set(meta) - set(METADATA_KEYS))
    if unknown:
        raise InputError(f"{mp}: unknown metadata key(s) {', '.join(unknown)} "
                         f"(allowed: {', '.join(METADATA_KEYS)})")
    geo = meta.get("geometry", {})
    if not isinstance(geo, dict):
        raise InputError(f"{mp}: 'geometry' must be an object of lengths in metres")
    for key, val in geo.items():
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not val > 0:
            raise InputError(f"{mp}: geometry {key} must be a positive number (m), not {val!r}")
    if isinstance(meta.get("sensors"), dict):
        from .profiles import check_sensors
        meta["sensors"] = check_sensors(meta["sensors"], f"{mp}: sensors", strict=False)
    return meta


def log_metadata(log: Log) -> dict:
    """The owner-knowable part of ``log.meta`` in the metadata file's shape."""
    meta = {"geometry": dict(log.meta.get("geometry") or {})}
    meta.update({k: v for k, v in (log.meta.get("metadata") or {}).items() if k in METADATA_KEYS})
    return meta


def _auto_csv_profile(paths: list[Path]) -> Profile:
    from .csvlog import read_header
    headers = set()
    for p in paths:
        headers.update(read_header(p))
    best, best_hits = load_profile("canonical-csv"), 0
    from ..channels import CHANNELS
    best_hits = len(headers & set(CHANNELS))
    for prof in builtin_profiles():
        if prof.kind != "csv" or not prof.maps:
            continue
        hits = len({m.source for m in prof.maps} & headers)
        if hits > best_hits:
            best, best_hits = prof, hits
    return best


def resolve_profile(profile: str | Profile | None) -> Profile | None:
    if profile is None or isinstance(profile, Profile):
        return profile
    return load_profile(profile)


def load_log(paths: list[str | Path], profile: str | Profile | None = None,
             msg_dir: str | Path | None = None, strict: bool = False) -> Log:
    """All ``paths`` as one run. ``strict``: refuse damaged bags/MCAP (bad chunk CRC,
    truncation) instead of reading what is intact; also on while a command runs under
    ``--strict`` (:func:`terrainctl.io.damage.is_strict`)."""
    from .damage import is_strict
    strict = strict or is_strict()
    if not paths:
        raise UsageError("no input log given")
    ps = [Path(p) for p in paths]
    fmts = [detect.detect_format(p) for p in ps]
    prof = resolve_profile(profile)
    if all(f == detect.CSV for f in fmts):
        from .csvlog import read_csv_run
        if prof is None:
            prof = _auto_csv_profile(ps)
        log = read_csv_run(ps, prof)
    elif any(f == detect.CSV for f in fmts):
        raise InputError("mixing CSV and bag/MCAP inputs in one run is not supported: "
                         + ", ".join(str(p) for p in ps))
    else:
        from .ros import read_ros_run
        log = read_ros_run(ps, fmts, prof, msg_dir=msg_dir, strict=strict)
    log.meta.setdefault("profile", prof.name if prof else log.meta.get("profile", ""))
    if prof is not None and prof.geometry:
        log.meta.setdefault("geometry", dict(prof.geometry))
    if prof is not None and prof.sensors:
        log.meta.setdefault("metadata", {}).setdefault("sensors", dict(prof.sensors))
    meta = read_metadata(ps[0])
    if meta is not None:
        log.meta["geometry"] = {**(log.meta.get("geometry") or {}), **meta.get("geometry", {})}
        # the file's sensors over the profile's, key by key (it knows this log's sensors)
        own = meta.get("sensors")
        sensors = {**((log.meta.get("metadata") or {}).get("sensors") or {}),
                   **(own if isinstance(own, dict) else {})}
        log.meta["metadata"] = {k: v for k, v in meta.items() if k != "geometry"}
        if sensors and (own is None or isinstance(own, dict)):
            log.meta["metadata"]["sensors"] = sensors
    truth = read_sidecar(ps[0])
    if truth is not None:
        log.meta["truth"] = truth
    if not log.run:
        log.run = _run_name(ps)
    return log


_RUN_NUMBER = re.compile(r"^(?P<prefix>[A-Za-z]+)_(?P<num>\d+)$")


def _run_name(ps: list[Path]) -> str:
    p = ps[0]
    m = _RUN_NUMBER.match(p.stem)
    if len(ps) > 1 and m:
        return f"{p.parent.name}/{m.group('num')}" if p.parent.name else m.group("num")
    return str(p)


def group_runs(paths: list[str | Path]) -> list[list[Path]]:
    """CSV files in one folder sharing a run number whose columns complement each other
    (imu_03.csv: time,wx,... + pro_03.csv: time,curL,...) form one run; every other path is a
    run of its own (sand_1.csv and gravel_1.csv with the same columns are two runs). Order
    follows the first appearance."""
    from .csvlog import TIME_COLUMNS_NS, TIME_COLUMNS_S, read_header

    time_cols = set(TIME_COLUMNS_S + TIME_COLUMNS_NS)
    groups: list[tuple[tuple, list[Path], set[str]]] = []
    for raw in paths:
        p = Path(raw)
        key: tuple = ("path", str(p))
        cols: set[str] = set()
        if p.is_file() and p.suffix.lower() in (".csv", ".tsv", ".txt"):
            m = _RUN_NUMBER.match(p.stem)
            if m:
                key = ("csvrun", str(p.parent.resolve()), m.group("num"))
                try:
                    cols = set(read_header(p)) - time_cols - {"terrain", "run"}
                except InputError:
                    cols = set()  # unreadable: it will fail on its own when loaded
        for gkey, members, gcols in groups:
            if gkey == key and key[0] == "csvrun" and not (gcols & cols):
                members.append(p)
                gcols |= cols
                break
        else:
            groups.append((key, [p], cols))
    return [members for _, members, _ in groups]


def load_runs(paths: list[str | Path], profile: str | Profile | None = None,
              msg_dir: str | Path | None = None) -> list[Log]:
    prof = resolve_profile(profile)
    return [load_log(g, prof, msg_dir) for g in group_runs(paths)]


def write_log(log: Log, path: str | Path, fmt: str, truth: dict | None = None,
              replace_folder: bool = False, metadata: dict | None = None) -> None:
    """Write ``log`` in ``fmt`` (one of WRITE_FORMATS) atomically, with an optional metadata
    file (owner-knowable: geometry, vehicle, sensors) and truth sidecar (answers, scoring only).
    A simulated log (``truth`` given) always gets its metadata file, from ``log_metadata``.

    ``replace_folder``: a ROS 2 bag folder written earlier at ``path`` may be replaced."""
    if fmt not in WRITE_FORMATS:
        raise UsageError(f"unknown output format {fmt!r}; choose one of {', '.join(WRITE_FORMATS)}")
    if fmt == "csv":
        from .csvlog import write_csv
        write_csv(log, path)
    else:
        from .ros_write import write_ros
        write_ros(log, path, fmt, replace_folder=replace_folder)
    from .atomic import write_text_atomic
    if metadata is None and truth is not None:
        metadata = log_metadata(log)
    if metadata is not None:
        write_text_atomic(metadata_path(path), json.dumps(metadata, indent=2, sort_keys=True) + "\n")
    if truth is not None:
        write_text_atomic(sidecar_path(path), json.dumps(truth, indent=2, sort_keys=True) + "\n")
