"""`terrainctl info` and `terrainctl profiles`."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from .app import app
from .common import (JSON_OPT, MSG_DIR_OPT, PROFILE_OPT, emit_json, handle_errors, make_table,
                     stdout_console)
from .common import STRICT_OPT


@app.command("info")
@handle_errors
def info_cmd(
    logs: list[Path] = typer.Argument(..., help="Log file(s)/bag folder(s); several CSV files together are one run."),
    profile: Optional[str] = PROFILE_OPT,
    msg_dir: Optional[Path] = MSG_DIR_OPT,
    json_out: bool = JSON_OPT,
    strict: bool = STRICT_OPT,
) -> None:
    """Show what a log holds. Format, duration, topics, mapped channels (unit, count, rate, span, NaNs), time base, warnings."""
    from ..commands.info import run_info
    s = run_info(info_options(locals())).doc
    if json_out:
        emit_json(s)
        return
    con = stdout_console()
    con.print(f"[bold]{', '.join(s['paths'])}[/bold]")
    con.print(f"format {s['format']}  duration {s['duration_s']:.3f} s (channels span "
              f"{s['channels_span_s']:.3f} s)  time base {s['time_base']}  profile {s['profile']}")
    if s["topics"]:
        tt = make_table("topic", "type", "encoding", "count", "rate Hz", "decoded", title="topics")
        for t in s["topics"]:
            tt.add_row(t["topic"], t["type"], t["encoding"], str(t["count"]), _fmt(t["rate_hz"]),
                       "yes" if t["decoded"] else f"no: {t['reason']}")
        con.print(tt)
    ct = make_table("channel", "unit", "n", "rate Hz", "start s", "end s", "NaN", "source", title="channels")
    for name, c in s["channels"].items():
        ct.add_row(name, c["unit"], str(c["n"]), _fmt(c["rate_hz"]), _fmt(c["start_s"]),
                   _fmt(c["end_s"]), str(c["nan"]), c["source"])
    con.print(ct)
    for w in s["warnings"]:
        con.print(f"[yellow]warning:[/yellow] {w}")


def info_options(params: dict[str, Any]) -> Any:
    """InfoOptions from the parsed parameters (by name: the command's, or batch's parse)."""
    from ..commands.info import InfoOptions
    return InfoOptions(logs=tuple(params["logs"]), profile=params.get("profile"),
                       msg_dir=params.get("msg_dir"), strict=bool(params.get("strict")))


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


@app.command("profiles")
@handle_errors
def profiles_cmd(json_out: bool = JSON_OPT) -> None:
    """List the built-in profiles. Use one with --profile NAME, or give a TOML file."""
    from ..commands.info import run_profiles
    res = run_profiles()
    if json_out:
        emit_json(res)
        return
    t = make_table("name", "kind", "mappings", "description")
    for p in res.profiles:
        t.add_row(p.name, p.kind or "any", str(len(p.maps)), p.description)
    stdout_console().print(t)
