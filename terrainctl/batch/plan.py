"""From globs / a manifest / stdin to a list of jobs: one job per run, with its output path.

CSV files sharing a run number in one folder (imu_03.csv + pro_03.csv) are one run, as
everywhere in terrainctl (``io.group_runs``). A job is skipped when its outputs exist and
were made by the same command line: the *resume key* (command, options, tool version, and every
input's path, size, mtime and SHA-256) is stored beside each output (``.LOG.COMMAND.key``) and
must match. Re-running after a crash or with new logs only does the missing work; changed
options, a changed or renamed-over log, a new terrainctl version redo the work.

Paths: only command-line patterns are globs, and an existing path is taken literally (a file
may be called ``log[1].csv``); manifest and stdin lines are always literal. Anything that is not
a regular file or a folder (a FIFO, a device) is skipped with a message, never opened.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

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
    # The command's options dataclass (commands/), parsed from argv() by the CLI when it plans
    # the batch; or (exit code, message) when argv() does not parse into options.
    options: Any = None
    refused: tuple[int, str] | None = None

    def argv(self) -> list[str]:
        """The job's command line (with --json: the result is its JSON document), parsed
        into ``options`` by the CLI."""
        # "{log}" in an option value becomes this run's key: per-log plot folders, feature files.
        # An input named like an option ("-dash.csv") is passed as "./-dash.csv".
        inputs = [f"./{p}" if p.startswith("-") else p for p in self.inputs]
        out = [self.command, *inputs, *(a.replace("{log}", self.key) for a in self.args)]
        if self.command == "report":
            if self.output is None:
                raise UsageError("batch report needs --out-dir (one HTML file per log)")
            out += ["--output", self.output]
        out.append("--json")
        return out

    def to_dict(self) -> dict:
        return {"key": self.key, "inputs": list(self.inputs), "command": self.command,
                "args": list(self.args), "output": self.output}


    @property
    def key_file(self) -> str | None:
        """Where the resume key is kept: hidden, beside the result file."""
        if self.result_file is None:
            return None
        head, tail = os.path.split(self.result_file)
        return os.path.join(head, f".{tail[:-len('.json')] if tail.endswith('.json') else tail}.key")


@dataclass
class Inputs:
    runs: list[list[Path]] = field(default_factory=list)
    unmatched: list[str] = field(default_factory=list)  # patterns that matched nothing
    skipped: list[str] = field(default_factory=list)    # "path: reason" (FIFOs, devices)


def _expand(pattern: str, literal: bool) -> list[str]:
    if literal or os.path.lexists(pattern):
        return [pattern] if os.path.lexists(pattern) else []
    if glob.has_magic(pattern):
        return sorted(glob.glob(pattern, recursive=True))
    return []


def not_a_log_reason(path: str) -> str | None:
    """Why ``path`` cannot be a log without being opened (opening a FIFO blocks)."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return f"cannot read ({exc.strerror or exc})"
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
    return f"{kind}, not a log file; skipped"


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
    specs = [(p, False) for p in patterns]
    if manifest is not None:
        try:
            text = Path(manifest).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"--manifest {manifest}: cannot read ({exc})") from None
        base = Path(manifest).parent
        for line in read_manifest_lines(text.splitlines()):
            specs.append((line if os.path.isabs(line) else str(base / line), True))
    if stdin_lines is not None:
        specs += [(line, True) for line in read_manifest_lines(stdin_lines)]
    res = Inputs()
    paths: list[str] = []
    seen: set[str] = set()
    for spec, literal in specs:
        hits = _expand(spec, literal)
        if not hits:
            res.unmatched.append(spec)
        for h in hits:
            # Truth sidecars and metadata files sit beside logs and match "*" globs; not logs.
            if h.endswith((".truth.json", ".meta.json")):
                continue
            reason = not_a_log_reason(h)
            if reason is not None:
                res.skipped.append(f"{h}: {reason}")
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
    # Letters of any script are kept (a Japanese or accented log name stays readable);
    # separators, spaces and undecodable bytes become "_".
    key = re.sub(r"[^\w.=-]+", "_", key.encode("utf-8", "replace").decode("utf-8"))
    return key.strip("_.") or "log"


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


def _file_entries(path: Path) -> list[Path]:
    if path.is_dir():
        return sorted(p for p in path.rglob("*") if p.is_file())
    sides = [path.with_name(path.name + s) for s in (".truth.json", ".meta.json")]
    return [path] + [s for s in sides if s.is_file()]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def resume_key(job: Job) -> str | None:
    """SHA-256 of what makes a result: command, options, tool version, and each input file's
    absolute path, size, mtime and content hash (None when an input cannot be read)."""
    from .. import __version__
    files = []
    try:
        for raw in job.inputs:
            for p in _file_entries(Path(raw)):
                st = p.stat()
                files.append([os.fsencode(os.path.abspath(p)).hex(), st.st_size, st.st_mtime_ns,
                              _sha256(p)])
    except OSError:
        return None
    doc = {"command": job.command, "args": [a.replace("{log}", job.key) for a in job.args],
           "version": __version__, "files": files, "output": job.output}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def is_up_to_date(job: Job, key: str | None = None) -> bool:
    """The outputs exist and their stored resume key is this job's key (``key``: already
    computed by the caller)."""
    if job.result_file is None or job.key_file is None:
        return False
    outs = [job.result_file] + ([job.output] if job.output and job.output != job.result_file else [])
    if not all(os.path.isfile(o) for o in outs):
        return False
    try:
        with open(job.key_file, encoding="utf-8") as f:
            stored = f.read().strip()
    except (OSError, UnicodeDecodeError):
        return False
    key = resume_key(job) if key is None else key
    return key is not None and stored == key
