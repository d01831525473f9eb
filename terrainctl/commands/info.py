"""`info`: what a log holds (format, duration, topics, mapped channels, time base, warnings);
`profiles`: the built-in profiles."""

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


@dataclass
class ProfilesResult(Result):
    """``doc``: one entry per built-in profile; ``profiles``: the io.profiles objects."""

    profiles: Any = None


def run_profiles() -> ProfilesResult:
    from ..io.profiles import builtin_profiles
    profs = builtin_profiles()
    doc = [{"name": p.name, "kind": p.kind, "description": p.description,
            "maps": [{"source": m.source or f"{m.type}:{m.field}", "channel": m.channel,
                      "unit": m.unit} for m in p.maps]} for p in profs]
    return ProfilesResult(doc=doc, profiles=profs)
