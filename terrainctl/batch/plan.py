"""From globs / a manifest / stdin to a list of jobs: one job per run, with its output path.

CSV files sharing a run number in one folder (imu_03.csv + pro_03.csv) are one run, as
everywhere in terrainctl (``io.group_runs``). A job is skipped when its output exists and is
newer than every input file: re-running a batch after a crash or with new logs only does the
missing work.
"""

from __future__ import annotations

import glob
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from ..errors import InputError, UsageError
from ..io import group_runs

COMMANDS = ("fit", "classify", "diagnose", "report", "info")
# Commands whose result is the JSON document they print with --json; report writes HTML.
JSON_COMMANDS = ("fit", "classify", "diagnose", "info")


@dataclass(frozen=True)
class Job:
    key: str                    # unique, file-safe name of the run inside this batch
    inputs: tuple[str, ...]     # the run's files (one or several)
    command: str
    args: tuple[str, ...]       # the command's own options, passed through unchanged
    output: str | None = None   # per-log output file (None: results only on stdout/table)
    result_file: str | None = None  # where the command's JSON result is kept for resuming

    def argv(self) -> list[str]:
        """The command line run in-process (always with --json: the result is the JSON)."""
        # "{log}" in an option value becomes this run's key: per-log plot folders, feature files.
        out = [self.command, *self.inputs, *(a.replace("{log}", self.key) for a in self.args)]
        if self.command == "report":
            if self.output is None:
                raise UsageError("batch report needs --out-dir (one HTML file per log)")
            out += ["--output", self.output]
        out.append("--json")
        return out

    def to_dict(self) -> dict:
        return {"key": self.key, "inputs": list(self.inputs), "command": self.command,
                "args": list(self.args), "output": self.output}


@dataclass
class Inputs:
    runs: list[list[Path]] = field(default_factory=list)
    unmatched: list[str] = field(default_factory=list)  # patterns that matched nothing


def _expand(pattern: str) -> list[str]:
    if glob.has_magic(pattern):
        return sorted(glob.glob(pattern, recursive=True))
    return [pattern] if os.path.exists(pattern) else []


def read_manifest_lines(lines: Iterable[str]) -> list[str]:
    """One path or glob per line; blank lines and '#' comments ignored."""
    out = []
    for raw in lines:
        line = raw.strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


def collect_inputs(patterns: list[str], manifest: Path | None = None,
                   stdin_lines: Iterable[str] | None = None) -> Inputs:
    specs = list(patterns)
    if manifest is not None:
        try:
            text = Path(manifest).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"--manifest {manifest}: cannot read ({exc})") from None
        base = Path(manifest).parent
        for line in read_manifest_lines(text.splitlines()):
            specs.append(line if os.path.isabs(line) else str(base / line))
    if stdin_lines is not None:
        specs += read_manifest_lines(stdin_lines)
    res = Inputs()
    paths: list[str] = []
    seen: set[str] = set()
    for spec in specs:
        hits = _expand(spec)
        if not hits:
            res.unmatched.append(spec)
        for h in hits:
            # Truth sidecars and metadata files sit beside logs and match "*" globs; not logs.
            if h.endswith((".truth.json", ".meta.json")):
                continue
            real = os.path.realpath(h)
            if real not in seen:
                seen.add(real)
                paths.append(h)
    res.runs = group_runs(paths)
    return res


_NUM_SUFFIX = re.compile(r"^[A-Za-z]+_(\d+)$")


def run_key(run: list[Path], root: Path) -> str:
    """A readable, file-safe name for a run: its path below the common root, '/' -> '__';
    a multi-file CSV run is named by its folder and run number (``folder__03``)."""
    first = run[0]
    try:
        rel = Path(os.path.relpath(first.resolve(), root))
    except ValueError:
        rel = Path(first.name)
    stem = rel.name
    for suf in (".csv", ".tsv", ".txt", ".mcap", ".bag", ".db3"):
        if stem.lower().endswith(suf):
            stem = stem[: -len(suf)]
            break
    m = _NUM_SUFFIX.match(stem)
    if len(run) > 1 and m:
        stem = f"run_{m.group(1)}"
    parts = [p for p in rel.parent.parts if p not in ("", ".")] + [stem]
    key = "__".join(parts)
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", key).strip("_.") or "log"


def common_root(runs: list[list[Path]]) -> Path:
    dirs = [str(p.resolve().parent) for run in runs for p in run]
    if not dirs:
        return Path.cwd()
    return Path(os.path.commonpath(dirs))


def plan_jobs(runs: list[list[Path]], command: str, args: list[str],
              out_dir: Path | None) -> list[Job]:
    if command not in COMMANDS:
        raise UsageError(f"batch COMMAND must be one of {', '.join(COMMANDS)}, not {command!r}")
    if command == "report" and out_dir is None:
        raise UsageError("batch report needs --out-dir (one HTML file per log)")
    root = common_root(runs)
    jobs, used = [], {}
    for run in runs:
        key = run_key(run, root)
        n = used.get(key, 0)
        used[key] = n + 1
        if n:
            key = f"{key}~{n + 1}"
        output = result_file = None
        if out_dir is not None:
            result_file = str(out_dir / f"{key}.{command}.json")
            if command == "report":
                output = str(out_dir / f"{key}.report.html")
            else:
                output = result_file
        jobs.append(Job(key=key, inputs=tuple(str(p) for p in run), command=command,
                        args=tuple(args), output=output, result_file=result_file))
    return jobs


def _newest_input_mtime(paths: Iterable[str]) -> float:
    newest = 0.0
    for p in paths:
        pp = Path(p)
        try:
            if pp.is_dir():
                for root, _dirs, files in os.walk(pp):
                    for f in files:
                        newest = max(newest, os.stat(os.path.join(root, f)).st_mtime)
                newest = max(newest, pp.stat().st_mtime)
            else:
                newest = max(newest, pp.stat().st_mtime)
            for suffix in (".truth.json", ".meta.json"):
                side = pp.with_name(pp.name + suffix)
                if side.is_file():
                    newest = max(newest, side.stat().st_mtime)
        except OSError:
            return float("inf")
    return newest


def is_up_to_date(job: Job) -> bool:
    """Output files exist and are newer than every input (and its truth sidecar)."""
    if job.result_file is None:
        return False
    outs = [job.result_file] + ([job.output] if job.output and job.output != job.result_file else [])
    try:
        oldest_out = min(os.stat(o).st_mtime for o in outs)
    except OSError:
        return False
    return oldest_out >= _newest_input_mtime(job.inputs)
