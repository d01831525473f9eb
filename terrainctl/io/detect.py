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
        storage = sorted(list(p.glob("*.db3")) + list(p.glob("*.mcap")))
        if storage:
            raise InputError(f"{p}: ROS 2 bag folder without metadata.yaml")
        raise InputError(f"{p}: a folder that is not a ROS 2 bag (no metadata.yaml)")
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
