"""`info`: what a log holds (format, duration, topics, mapped channels, time base, warnings)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .base import Result


@dataclass(frozen=True)
class InfoOptions:
    logs: tuple[Path, ...]
    profile: str | None = None
    msg_dir: Path | None = None
    strict: bool = False


@dataclass
class InfoResult(Result):
    """``doc`` is io.summary.summarize's summary of the log."""


def run_info(opts: InfoOptions) -> InfoResult:
    from ..io import load_log
    from ..io.summary import summarize
    log = load_log(list(opts.logs), opts.profile, opts.msg_dir, strict=opts.strict)
    summary: dict[str, Any] = summarize(log)
    return InfoResult(doc=summary)
