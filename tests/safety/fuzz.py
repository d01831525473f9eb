"""Mutation fuzzing of every input format and of model/calibration files, in-process.

Each case mutates a small real file (written by terrainctl itself: CSV, MCAP with CDR, MCAP
with JSON, ROS 1 bag, ROS 2 bag, classifier models of every method, a drawbar calibration),
runs one command on it through the CLI's click command in this process (no interpreter start-up
per case), and checks what issue 13 demands of every run:

* no traceback and no exit 1 ("internal error"): only 0, 2, 3, 4, 5;
* no hang: a per-case time limit (SIGALRM), counted as a hang when it fires;
* --json output parses (a document, or the error object on failure);
* inputs unchanged (SHA-256 before and after), and nothing left in the case folder but the
  input and the command's own output: no temporary, no replaced folder.

Run: ``python -m tests.safety.fuzz --cases 2000`` (prints the counts as JSON); the slow test
``test_fuzz.py`` runs >= 10,000 cases.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import random
import shutil
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

ALLOWED = {0, 2, 3, 4, 5}
ODD_NUMBERS = [b"inf", b"-inf", b"nan", b"1e309", b"-1e308", b"1e-320", b"", b"0", b"-0",
               b"10000000000000000000", b"1e19", b"0x10", b"1,5", b"\xff", b'"', b"\x00"]
ODD_VALUES: list[Any] = [None, True, False, 0, -1, 1.0, 1e308, -1e308, 10**19, 10**40, "", "x",
                         "1", [], {}, [[]], [0.0] * 3, {"a": 1}, "\u0000", "\udcff"]


@dataclass
class Tally:
    cases: int = 0
    by_format: dict[str, int] = field(default_factory=dict)
    by_code: dict[int, int] = field(default_factory=dict)
    tracebacks: int = 0
    exit_1: int = 0
    other_codes: int = 0
    hangs: int = 0
    bad_json: int = 0
    inputs_changed: int = 0
    leftovers: int = 0
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def problems(self) -> int:
        return (self.tracebacks + self.exit_1 + self.other_codes + self.hangs + self.bad_json
                + self.inputs_changed + self.leftovers)

    def to_dict(self) -> dict[str, Any]:
        return {"cases": self.cases, "seconds": round(self.seconds, 1),
                "by_format": dict(sorted(self.by_format.items())),
                "by_exit_code": {str(k): v for k, v in sorted(self.by_code.items())},
                "tracebacks": self.tracebacks, "exit_1": self.exit_1,
                "other_exit_codes": self.other_codes, "hangs": self.hangs,
                "unparsable_json": self.bad_json, "inputs_changed": self.inputs_changed,
                "leftover_or_replaced": self.leftovers, "first_failures": self.failures[:20]}


# -- base files ---------------------------------------------------------------------------------
def make_bases(folder: Path) -> dict[str, Path]:
    """Small real files of every format (a few hundred samples: cases stay fast)."""
    from terrainctl.io import write_log
    from terrainctl.io.ros_write import write_ros
    from terrainctl.log import Log
    from terrainctl.terramechanics.drawbar import calibrate, save_calibration
    import numpy as np

    from .models import make_models

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(13)
    t = np.arange(300) / 50.0
    log = Log(channels={}, format="csv", paths=[])
    log.add("gyro_z", t, 0.6 * np.sin(1.3 * t) + 0.01 * rng.standard_normal(t.size))
    log.add("motor_current_l", t[::2], 2 + np.abs(np.sin(1.3 * t[::2])) + 0.05 * rng.standard_normal(t[::2].size))
    log.add("motor_current_r", t[::2], 2 + np.abs(np.sin(1.3 * t[::2])) + 0.05 * rng.standard_normal(t[::2].size))
    log.add("accel_z", t, 9.81 + 0.2 * rng.standard_normal(t.size))
    bases = {"csv": folder / "log.csv", "mcap": folder / "log.mcap",
             "mcap-json": folder / "logj.mcap", "bag": folder / "log.bag", "ros2": folder / "log_ros2"}
    write_log(log, bases["csv"], "csv")
    write_ros(log, bases["mcap"], "mcap", compression="none")
    write_ros(log, bases["mcap-json"], "mcap-json", compression="none")
    write_ros(log, bases["bag"], "bag")
    write_ros(log, bases["ros2"], "ros2")
    n = 40
    T, W = rng.uniform(1, 5, n), rng.uniform(50, 80, n)
    th = rng.uniform(0.1, 0.4, n)
    dp = W * (0.9 * T / (0.1 * W) - 0.8 * th / 2 + 0.003) + rng.normal(0, 0.1, n)
    save_calibration(calibrate(T, W, th, dp, 0.1, 0.1, sources=("fuzz",)), folder / "cal.json")
    bases["calibration"] = folder / "cal.json"
    for name, path in make_models(folder).items():
        bases[f"model-{name}"] = path
    # Logs the models are applied to (not fuzzed themselves): the kind each model was made for.
    from terrainctl.simulate.robot import simulate_robot
    from terrainctl.simulate.vibration import simulate_vibration
    vib, _ = simulate_vibration(["gravel", "sand"], speed=0.3, duration=6, seed=5)
    write_log(vib, folder / "apply_vibration.csv", "csv")
    rob, _ = simulate_robot("vfr", terrain="sand", duration=12, seed=5)
    write_log(rob, folder / "apply_mcr.csv", "csv")
    bases["apply-vibration"] = folder / "apply_vibration.csv"
    bases["apply-mcr"] = folder / "apply_mcr.csv"
    return bases


# -- mutations ------------------------------------------------------------------------------------
def mutate_bytes(data: bytes, rng: random.Random, text: bool) -> bytes:
    b = bytearray(data)
    n = len(b)
    ops = ["flip", "byte", "delete", "insert", "truncate", "duplicate"]
    if text:
        ops += ["number", "number", "line", "newline"]
    op = rng.choice(ops)
    if n == 0:
        return bytes(rng.randbytes(rng.randint(0, 8)))
    i = rng.randrange(n)
    if op == "flip":
        for _ in range(rng.randint(1, 8)):
            j = rng.randrange(n)
            b[j] ^= 1 << rng.randrange(8)
    elif op == "byte":
        b[i] = rng.randrange(256)
    elif op == "delete":
        del b[i:i + rng.randint(1, max(1, n // 20))]
    elif op == "insert":
        b[i:i] = rng.randbytes(rng.randint(1, 16))
    elif op == "truncate":
        del b[i:]
    elif op == "duplicate":
        j = min(n, i + rng.randint(1, 256))
        b[j:j] = b[i:j]
    elif op == "number":
        digits = [k for k in range(n) if 48 <= b[k] <= 57]
        if digits:
            k = rng.choice(digits)
            s = k
            while s > 0 and b[s - 1] in b"0123456789.eE-+":
                s -= 1
            e = k
            while e < n and b[e] in b"0123456789.eE-+":
                e += 1
            b[s:e] = rng.choice(ODD_NUMBERS)
    elif op == "line":
        lines = bytes(b).split(b"\n")
        k = rng.randrange(len(lines))
        cells = lines[k].split(b",")
        choice = rng.random()
        if choice < 0.4 and len(cells) > 1:
            lines[k] = b",".join(cells[:rng.randrange(1, len(cells))])     # short row
        elif choice < 0.7:
            lines[k] = lines[k] + b"," + rng.choice(ODD_NUMBERS)            # long row
        else:
            lines.insert(k, lines[rng.randrange(len(lines))])                # repeated row
        b = bytearray(b"\n".join(lines))
    elif op == "newline":
        b = bytearray(bytes(b).rstrip(b"\n"))
    return bytes(b)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node[:6]):
            out += _paths(v, prefix + (i,))
    return out


def _canonical_sha(doc: dict) -> str:
    body = {k: v for k, v in doc.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


def mutate_json_doc(data: bytes, rng: random.Random) -> bytes:
    """Structural edits (a field's type, value, length; a key removed or added; deep nesting),
    the checksum recomputed in most cases as anyone could; else a byte mutation."""
    if rng.random() < 0.25:
        return mutate_bytes(data, rng, text=True)
    doc = json.loads(data)
    paths = [p for p in _paths(doc) if p]
    path = rng.choice(paths)
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    last = path[-1]
    op = rng.random()
    if op < 0.55:
        value = rng.choice(ODD_VALUES)
        if rng.random() < 0.1:
            depth = rng.choice([40, 500, 3000])
            if depth > 900:                  # deeper than json.dumps goes: written as text
                return b'{"schema": ' + b"[" * depth + b"]" * depth + b"}"
            value = _nested(depth)
        parent[last] = value
    elif op < 0.7 and isinstance(parent, dict):
        del parent[last]
    elif op < 0.85 and isinstance(parent[last], list):
        seq = parent[last]
        if seq and rng.random() < 0.5:
            del seq[rng.randrange(len(seq))]
        else:
            seq.append(seq[0] if seq else 0.0)
    else:
        val = parent[last]
        if isinstance(val, (int, float)) and not isinstance(val, bool):
            parent[last] = rng.choice([val * -1, val * 1e6, val + 1, 0, val / 3])
        else:
            parent[last] = rng.choice(ODD_VALUES)
    if isinstance(doc, dict) and rng.random() < 0.8:
        try:
            doc["sha256"] = _canonical_sha(doc)
        except (ValueError, TypeError, RecursionError):
            pass
    try:
        return json.dumps(doc).encode("utf-8", "surrogatepass")
    except (ValueError, RecursionError):
        return mutate_bytes(data, rng, text=True)


def _nested(depth: int) -> Any:
    node: Any = 0.0
    for _ in range(depth):
        node = [node]
    return node


# -- running one case -----------------------------------------------------------------------------
class _Hang(BaseException):
    pass


def _on_alarm(_signum: int, _frame: Any) -> None:
    raise _Hang()


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    if path.is_dir():
        for p in sorted(path.rglob("*")):
            h.update(str(p.relative_to(path)).encode())
            if p.is_file():
                h.update(p.read_bytes())
    elif path.exists():
        h.update(path.read_bytes())
    return h.hexdigest()


def _command():
    os.environ.setdefault("MPLBACKEND", "Agg")
    import typer.main

    from terrainctl.cli.main import app
    return typer.main.get_command(app)


def run_cli(cmd: Any, args: list[str], limit_s: float) -> tuple[int | None, str, str, bool]:
    """(exit code, stdout, stderr, hung) of one in-process run."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, limit_s)
    hung = False
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cmd.main(args, prog_name="terrainctl", standalone_mode=False)
                code = 0 if code is None else int(code)
            except _Hang:
                hung, code = True, None
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
            except Exception as exc:  # noqa: BLE001 - click usage errors; anything else is a bug
                code = getattr(exc, "exit_code", None)
                if not isinstance(code, int) or not hasattr(exc, "format_message"):
                    import traceback
                    err.write("Traceback (in-process):\n" + traceback.format_exc())
                    code = 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue(), hung


LOG_FORMATS = ("csv", "mcap", "mcap-json", "bag", "ros2")


def _case_args(fmt: str, target: Path, case_dir: Path, rng: random.Random,
               bases: dict[str, Path], keep: Path) -> tuple[list[str], set[str]]:
    """The command line for one case and the names allowed in the case folder afterwards."""
    allowed = {target.name, keep.name}
    if fmt.startswith("model-"):
        log = case_dir / "log.csv"
        shutil.copy(bases["apply-mcr" if fmt.startswith("model-mcr") else "apply-vibration"], log)
        allowed.add(log.name)
        return ["classify", str(log), "--model", str(target), "--json"], allowed
    if fmt == "calibration":
        return ["fit", str(target), "--model", "drawbar", "--calibration", str(target), "--json"], allowed
    roll = rng.random()
    if roll < 0.55:
        return ["info", str(target), "--json"], allowed
    if roll < 0.8:
        out = rng.choice([case_dir / "out.csv", case_dir / "out.parquet", keep, target])
        allowed.add(out.name)
        return ["export", str(target), "-o", str(out)], allowed
    if roll < 0.92:
        return ["fit", str(target), "--model", "mcr", "--json"], allowed
    feats = rng.choice([case_dir / "feat.csv", keep, target])
    allowed |= {feats.name, f"{feats.stem}.logs{feats.suffix or '.csv'}"}
    return ["fit", str(target), "--model", "mcr", "--features", str(feats), "--json"], allowed


def run_case(cmd: Any, fmt: str, base: Path, case_dir: Path, rng: random.Random,
             bases: dict[str, Path], tally: Tally, limit_s: float) -> None:
    case_dir.mkdir(parents=True)
    keep = case_dir / "keep"                 # a user's folder: must survive every case
    keep.mkdir()
    (keep / "notes.txt").write_text("keep\n")
    target = case_dir / base.name
    if base.is_dir():                        # ROS 2 bag: mutate its database or metadata
        shutil.copytree(base, target)
        victim = rng.choice(sorted(p for p in target.iterdir() if p.is_file()))
        victim.write_bytes(mutate_bytes(victim.read_bytes(), rng, victim.suffix == ".yaml"))
    elif fmt.startswith("model-") or fmt == "calibration":
        target.write_bytes(mutate_json_doc(base.read_bytes(), rng))
    else:
        target.write_bytes(mutate_bytes(base.read_bytes(), rng, text=fmt == "csv"))
    args, allowed = _case_args(fmt, target, case_dir, rng, bases, keep)
    before = {p.name: _digest(p) for p in case_dir.iterdir() if p.name != keep.name}
    code, out, err, hung = run_cli(cmd, args, limit_s)
    tally.cases += 1
    tally.by_format[fmt] = tally.by_format.get(fmt, 0) + 1
    tally.by_code[code if code is not None else -1] = tally.by_code.get(code if code is not None else -1, 0) + 1
    problems = []
    if hung:
        tally.hangs += 1
        problems.append("hang")
    elif "Traceback" in err or "internal error" in err:
        tally.tracebacks += 1
        problems.append("traceback")
    if code == 1:
        tally.exit_1 += 1
        problems.append("exit 1")
    elif code is not None and code not in ALLOWED:
        tally.other_codes += 1
        problems.append(f"exit {code}")
    if "--json" in args and not hung:
        try:
            doc = json.loads(out) if out.strip() else None
            if code != 0 and not (isinstance(doc, dict) and doc.get("exit_code") == code):
                raise ValueError("no error object")
        except ValueError:
            tally.bad_json += 1
            problems.append("json")
    inputs = [a for a in args if a in (str(target), str(case_dir / "log.csv"))]
    for name in {Path(a).name for a in inputs}:
        if _digest(case_dir / name) != before.get(name):
            tally.inputs_changed += 1
            problems.append(f"input {name} changed")
    left = {p.name for p in case_dir.iterdir()} - allowed
    if left or not (keep / "notes.txt").is_file() or len(list(keep.iterdir())) != 1:
        tally.leftovers += 1
        problems.append(f"left {sorted(left)} / keep folder changed")
    if problems:
        line = err.strip().splitlines()[-1] if err.strip() else ""
        tally.failures.append(f"{fmt} {' '.join(args[:1] + args[2:])}: {', '.join(problems)}: {line[:200]}")


def fuzz(n_cases: int, work: Path, seed: int = 13, limit_s: float = 10.0,
         formats: tuple[str, ...] | None = None, bases: dict[str, Path] | None = None,
         progress: Callable[[Tally], None] | None = None) -> Tally:
    """Run ``n_cases`` cases, spread over the formats in turn (deterministic for ``seed``)."""
    import warnings
    warnings.simplefilter("ignore", DeprecationWarning)
    bases = bases or make_bases(work / "bases")
    names = list(formats or [k for k in bases if not k.startswith("apply-")])
    cmd = _command()
    tally = Tally()
    t0 = time.perf_counter()
    for i in range(n_cases):
        fmt = names[i % len(names)]
        rng = random.Random(f"{seed}:{i}")
        case_dir = work / f"case{i:06d}"
        try:
            run_case(cmd, fmt, bases[fmt], case_dir, rng, bases, tally, limit_s)
        finally:
            shutil.rmtree(case_dir, ignore_errors=True)
        if progress is not None and (i + 1) % 500 == 0:
            progress(tally)
    tally.seconds = time.perf_counter() - t0
    return tally


def main() -> None:
    import argparse
    import tempfile
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--limit", type=float, default=10.0, help="per-case time limit, s")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tally = fuzz(a.cases, Path(tmp), a.seed, a.limit,
                     progress=lambda t: print(f"{t.cases} cases, {t.problems()} problems", flush=True))
    print(json.dumps(tally.to_dict(), indent=2))


if __name__ == "__main__":
    main()
