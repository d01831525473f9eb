"""Format detection by content (magic bytes, folder layout), the extension only as a hint."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG1_MAGIC = b"#ROSBAG V2.0"
SQLITE_MAGIC = b"SQLite format 3\x00"

# Format names used throughout (Log.format, `terrainctl info`).
CSV, MCAP, ROS1_BAG, ROS2_BAG, ROS2_DB3 = "csv", "mcap", "ros1-bag", "ros2-bag", "ros2-db3"


def detect_format(path: str | Path) -> str:
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file or folder")
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return ROS2_BAG
        raise InputError(_folder_message(p))
    try:
        with p.open("rb") as f:
            head = f.read(4096)
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    if not head:
        raise InputError(f"{p}: empty file")
    if head.startswith(MCAP_MAGIC):
        return MCAP
    if head.startswith(ROSBAG1_MAGIC):
        return ROS1_BAG
    if head.startswith(SQLITE_MAGIC):
        return ROS2_DB3
    if _looks_like_text_table(head):
        return CSV
    raise InputError(f"{p}: unrecognised format (not MCAP, ROS 1 bag, ROS 2 bag or CSV)")


LOG_SUFFIXES = (".mcap", ".bag", ".db3", ".csv", ".tsv")


def _folder_message(p: Path) -> str:
    """Why a folder without metadata.yaml is not read, and what to give instead."""
    name = str(p) if p.name else str(p.resolve())
    logs = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in LOG_SUFFIXES)
    sub = sorted(d for d in p.iterdir() if d.is_dir() and (d / "metadata.yaml").is_file())
    if not logs and not sub:
        return f"{name}: a folder that is not a ROS 2 bag (no metadata.yaml) and holds no logs"
    kinds = sorted({f.suffix.lower() for f in logs})
    globs = " ".join(f"{name}/*{k}" for k in kinds) + (f" {name}/*/" if sub else "")
    n = len(logs) + len(sub)
    return (f"{name}: a folder of {n} log(s), not a ROS 2 bag (no metadata.yaml): give the files "
            f"({globs}) as one run, or run each on its own with `terrainctl batch`")


def _looks_like_text_table(head: bytes) -> bool:
    if b"\x00" in head:
        return False
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        # A 4096-byte window can cut a multi-byte character; retry without the tail.
        try:
            text = head[:-4].decode("utf-8")
        except UnicodeDecodeError:
            return False
    first = (text.lstrip("\ufeff").splitlines() or [""])[0]
    return "," in first or "\t" in first or ";" in first
