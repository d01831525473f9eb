#!/usr/bin/env python3
"""Check, or regenerate, every command block of README.md and docs/*.md from the commands.

A checked block is a fenced code block right below a marker comment (invisible when rendered):

    <!-- docrun: NAME [slow|manual] [allow-fail] [vary=REGEX] [needs=PATH] [images=SRC:DST,...]
         [skip="REASON"] -->
    ```
    $ terrainctl fit sample_logs/vfr_grass.csv --model mcr
    MCR fit: 32 increasing-rate segments, ...
      ...
    ```

* Lines starting with ``$ `` are commands (a command continues over the next lines while bash
  finds it incomplete: an open ``for ... do``, a trailing backslash, an open quote). The lines
  after a command, up to the next ``$``, are what it shows. A command shown with no lines is
  only run (its exit code is checked, its output is not).
* All blocks of one page run in document order in one scratch folder (``out/docs/<page>/``
  here, a temporary folder in the tests), in one bash session, so a later block can use the
  files an earlier one wrote. ``sample_logs``, ``docs`` and ``benchmarks`` are linked into it,
  and ``../shared`` (the real data beside the project) is reachable as from the project root.
* A shown line of ``...`` stands for any number of lines. Every other shown line must equal
  the printed line with whitespace runs collapsed, except that each number is compared at the
  precision it is shown with (``0.0217`` accepts 0.02165 to 0.02175; ``1.6e-04`` its own).
  ``vary=REGEX`` removes what varies from run to run (timings) on both sides before comparing.
* A command must exit 0 unless its block says ``allow-fail``; ``skip="REASON"`` leaves a block
  unrun (with the reason shown by the test); ``manual`` blocks (minutes long: the self-tests)
  run only here, not in the tests; ``needs=PATH`` skips it when PATH (relative to
  the scratch folder, e.g. ``../shared/data/borealtc``) is absent; ``slow`` blocks run only in
  the slow tests. The real data is looked for where the tests look (``$TERRAINCTL_SHARED``, else
  ``../shared`` beside the project).

``images=out/a.png:a.png,...`` copies figures a block wrote (relative to the scratch folder) to
docs/img/ when regenerating, so the pictures in the docs come from the commands shown too.

``python docs/regenerate.py`` runs every block and rewrites the shown lines that no longer
match (a line that still matches is kept as written, hand rounding included; where the shape of
the output changed, the block gets the whole new output and a message says so).
``--check`` only reports drift (exit 1); ``--fast`` leaves out the slow blocks; name pages to do
only those (``python docs/regenerate.py docs/mcr.md``). tests/test_docs_blocks.py runs the same
check.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MARKER = re.compile(r"^<!--\s*docrun:\s*(.*?)\s*-->\s*$")
FENCE = re.compile(r"^```")
NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.]*[A-Za-z_\d])")
SEP = "\x1eDOCRUN"
LINKED = ("sample_logs", "docs", "benchmarks")
SHARED = Path(os.environ.get("TERRAINCTL_SHARED", ROOT.parent / "shared"))


@dataclass
class Command:
    text: str            # the command, without "$ " (may span lines)
    line: int            # 1-based line of its "$" in the page
    shown: list[str]     # what the page shows it printing
    shown_at: int        # 1-based line of the first shown line


@dataclass
class Block:
    page: Path
    name: str
    line: int            # 1-based line of the opening fence
    end: int             # 1-based line of the closing fence
    commands: list[Command]
    slow: bool = False
    manual: bool = False
    allow_fail: bool = False
    vary: str | None = None
    needs: str | None = None
    images: str | None = None
    skip: str | None = None

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line} [{self.name}]"


@dataclass
class Problem:
    block: Block
    command: Command
    message: str

    def __str__(self) -> str:
        cmd = self.command.text.splitlines()[0]
        return f"{self.block.where} line {self.command.line} `$ {cmd}`: {self.message}"


@dataclass
class Outcome:
    problems: list[Problem] = field(default_factory=list)
    replacements: dict[tuple[Path, int], list[str]] = field(default_factory=dict)  # (page, $ line)
    notes: list[str] = field(default_factory=list)


# -- parsing -------------------------------------------------------------------------------

def _complete(command: str) -> bool:
    if command.rstrip().endswith("\\"):
        return False
    r = subprocess.run(["bash", "-n", "-c", command], capture_output=True, text=True)
    return r.returncode == 0 or not ("end of file" in r.stderr or "unexpected EOF" in r.stderr)


def _commands(lines: list[str], first_line: int) -> list[Command]:
    out: list[Command] = []
    i = 0
    while i < len(lines):
        if not lines[i].startswith("$ "):
            if out:
                out[-1].shown.append(lines[i])
            i += 1
            continue
        start, text = i, lines[i][2:]
        while not _complete(text) and i + 1 < len(lines):
            i += 1
            text += "\n" + lines[i]
        out.append(Command(text, first_line + start, [], first_line + i + 1))
        i += 1
    return out


def _options(spec: str) -> dict:
    words = shlex.split(spec)
    if not words:
        raise ValueError("a docrun marker needs a name")
    opts: dict = {"name": words[0]}
    for w in words[1:]:
        key, eq, value = w.partition("=")
        opts[key.replace("-", "_")] = value if eq else True
    return opts


def parse_page(page: Path) -> list[Block]:
    lines = page.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = MARKER.match(lines[i])
        if not m:
            i += 1
            continue
        opts = _options(m.group(1))
        if i + 1 >= len(lines) or not FENCE.match(lines[i + 1]):
            raise ValueError(f"{page}:{i + 1}: docrun marker not followed by a code fence")
        j = i + 2
        while j < len(lines) and not FENCE.match(lines[j]):
            j += 1
        body = lines[i + 2:j]
        blocks.append(Block(page, opts.pop("name"), i + 2, j + 1, _commands(body, i + 3),
                            **{k: v for k, v in opts.items()}))
        i = j + 1
    return blocks


def unmarked_output_blocks(page: Path) -> list[int]:
    """Lines of fenced blocks that show `$ ` commands but carry no docrun marker."""
    lines = page.read_text(encoding="utf-8").splitlines()
    found, i = [], 0
    while i < len(lines):
        if FENCE.match(lines[i]):
            j = i + 1
            while j < len(lines) and not FENCE.match(lines[j]):
                j += 1
            marked = i > 0 and MARKER.match(lines[i - 1])
            if not marked and any(ln.startswith("$ ") for ln in lines[i + 1:j]):
                found.append(i + 1)
            i = j + 1
        else:
            i += 1
    return found


# -- running -------------------------------------------------------------------------------

def scratch_dir(folder: Path) -> Path:
    """An empty folder with the project's inputs linked in (and ../shared like the project's)."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for name in LINKED:
        (folder / name).symlink_to(ROOT / name, target_is_directory=True)
    shared = folder.parent / "shared"
    if not shared.exists() and SHARED.is_dir():
        shared.symlink_to(SHARED, target_is_directory=True)
    return folder


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES", "TERRAINCTL_DEBUG")}
    bindir = str(Path(sys.executable).parent)
    env.update(PATH=bindir + os.pathsep + env.get("PATH", ""), MPLBACKEND="Agg",
               PYTHONUNBUFFERED="1", LC_ALL="C.UTF-8",
               PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""))
    return env


def run_blocks(blocks: list[Block], folder: Path, timeout: float = 1800) -> list[tuple[str, int]]:
    """Run every command of ``blocks`` in one bash session in ``folder``: (output, exit code)."""
    script = ["set -o pipefail"]
    n = 0
    for b in blocks:
        for c in b.commands:
            script += [c.text, f"__rc=$?; printf '\\n{SEP} {n} %d\\x1e\\n' \"$__rc\"; (exit $__rc)"]
            n += 1
    r = subprocess.run(["bash", "-c", "\n".join(script)], cwd=folder, env=_env(), text=True,
                       stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       timeout=timeout)
    parts = re.split(rf"\n{SEP} (\d+) (\d+)\x1e\n", r.stdout)
    results = [(parts[k], int(parts[k + 2])) for k in range(0, len(parts) - 1, 3)]
    if len(results) != n:
        raise RuntimeError(f"the bash session ended after {len(results)} of {n} commands:\n"
                           + parts[-1][-2000:])
    return results


# -- comparing -----------------------------------------------------------------------------

def _clean(line: str, vary: str | None) -> str:
    if vary:
        line = re.sub(vary, "~", line)
    return " ".join(line.split())


def _skeleton(line: str, vary: str | None) -> str:
    return NUMBER.sub("#", _clean(line, vary))


def _is_ellipsis(line: str) -> bool:
    return line.strip() in ("...", "…")


def align(shown: list[str], actual: list[str], vary: str | None) -> list[tuple[int, int]] | None:
    """Pairs (shown index, actual index) of lines with the same text shape; "..." shown lines
    stand for any number of actual lines. None when the shapes do not line up."""
    sk_s = [_skeleton(s, vary) for s in shown]
    sk_a = [_skeleton(a, vary) for a in actual]
    memo: dict[tuple[int, int], list | None] = {}

    def go(i: int, j: int) -> list | None:
        if (i, j) in memo:
            return memo[(i, j)]
        if i == len(shown):
            res = [] if j == len(actual) else None
        elif _is_ellipsis(shown[i]):
            res = None
            for k in range(j, len(actual) + 1):
                rest = go(i + 1, k)
                if rest is not None:
                    res = rest
                    break
        elif j < len(actual) and sk_s[i] == sk_a[j]:
            rest = go(i + 1, j + 1)
            res = None if rest is None else [(i, j), *rest]
        else:
            res = None
        memo[(i, j)] = res
        return res

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 4 * (len(shown) + len(actual)) + 100))
    return go(0, 0)


def number_matches(shown: str, actual: str) -> bool:
    """``actual`` rounds to ``shown`` at the precision ``shown`` is written with."""
    if shown == actual:
        return True
    mant, _, exp = shown.lower().partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    half = 0.5 * 10.0 ** (-decimals) * (10.0 ** int(exp) if exp else 1.0)
    return abs(float(actual) - float(shown)) <= half * (1 + 1e-9) + 1e-300


def line_mismatch(shown: str, actual: str, vary: str | None) -> str | None:
    ns = NUMBER.findall(_clean(shown, vary))
    na = NUMBER.findall(_clean(actual, vary))
    for s, a in zip(ns, na):
        if not number_matches(s, a):
            return f"shows {s} where the command prints {a}"
    return None


def compare(block: Block, cmd: Command, output: str, code: int, outcome: Outcome) -> None:
    actual = [ln.rstrip() for ln in output.rstrip("\n").splitlines()] if output.strip() else []
    if code != 0 and not block.allow_fail:
        outcome.problems.append(Problem(block, cmd, f"exit code {code}:\n    "
                                        + "\n    ".join(actual[-8:])))
        return
    if not cmd.shown:
        return
    shown = list(cmd.shown)
    pairs = align(shown, actual, block.vary)
    if pairs is None:
        outcome.problems.append(Problem(block, cmd, "the output changed shape; it prints:\n    "
                                        + "\n    ".join(actual[:40])))
        outcome.replacements[(block.page, cmd.line)] = actual
        outcome.notes.append(f"{block.where} line {cmd.line}: whole new output written "
                             "(abridge it again by hand if it was abridged)")
        return
    new = list(shown)
    for i, j in pairs:
        why = line_mismatch(shown[i], actual[j], block.vary)
        if why:
            outcome.problems.append(Problem(block, cmd, f"line {cmd.shown_at + i} {why}:\n"
                                            f"    shown:   {shown[i].strip()}\n"
                                            f"    printed: {actual[j].strip()}"))
            new[i] = actual[j]
    if new != shown:
        outcome.replacements[(block.page, cmd.line)] = new


def check_page(page: Path, folder: Path, with_slow: bool = True,
               with_manual: bool = True) -> tuple[list[Block], Outcome]:
    blocks = [b for b in parse_page(page) if not b.skip and (with_slow or not b.slow)
              and (with_manual or not b.manual)]
    outcome = Outcome()
    if not blocks:
        return blocks, outcome
    scratch_dir(folder)
    blocks = [b for b in blocks if not b.needs or (folder / b.needs).exists()]
    results = iter(run_blocks(blocks, folder))
    for b in blocks:
        for c in b.commands:
            out, code = next(results)
            compare(b, c, out, code, outcome)
    return blocks, outcome


def rewrite(page: Path, blocks: list[Block], outcome: Outcome) -> bool:
    lines = page.read_text(encoding="utf-8").splitlines()
    changed = False
    for b in sorted(blocks, key=lambda b: -b.line):
        for c in sorted(b.commands, key=lambda c: -c.line):
            new = outcome.replacements.get((page, c.line))
            if new is None:
                continue
            start = c.shown_at - 1
            lines[start:start + len(c.shown)] = new
            changed = True
    if changed:
        page.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return changed


def copy_images(blocks: list[Block], folder: Path) -> list[str]:
    """Copy the figures named by ``images=`` from the scratch folder to docs/img/."""
    done = []
    for b in blocks:
        for pair in filter(None, (b.images or "").split(",")):
            src, _, dst = pair.partition(":")
            if not (folder / src).is_file():
                raise FileNotFoundError(f"{b.where}: images= names {src}, which the block did not write")
            shutil.copyfile(folder / src, ROOT / "docs" / "img" / dst)
            done.append(f"docs/img/{dst}")
    return done


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("pages", nargs="*", type=Path, help="pages to do (default: README.md, docs/*.md)")
    ap.add_argument("--check", action="store_true", help="only report drift; exit 1 if any")
    ap.add_argument("--fast", action="store_true", help="leave out the slow and manual blocks")
    args = ap.parse_args(argv)
    pages = [p.resolve() for p in args.pages] or PAGES
    drift = failed = 0
    for page in pages:
        folder = ROOT / "out" / "docs" / page.stem
        blocks, outcome = check_page(page, folder, with_slow=not args.fast,
                                     with_manual=not args.fast)
        for p in outcome.problems:
            print(p, file=sys.stderr)
        drift += len(outcome.problems)
        failed += sum(p.message.startswith("exit code") for p in outcome.problems)
        if not args.check and rewrite(page, blocks, outcome):
            print(f"rewrote {page.relative_to(ROOT)}", file=sys.stderr)
        if not args.check:
            for img in copy_images(blocks, folder):
                print(f"wrote {img}", file=sys.stderr)
        for n in outcome.notes:
            print("note:", n, file=sys.stderr)
        for line in unmarked_output_blocks(page):
            print(f"{page.relative_to(ROOT)}:{line}: a block shows `$` commands without a docrun "
                  "marker", file=sys.stderr)
            drift += 1
    return 1 if (drift and args.check) or failed else 0


if __name__ == "__main__":
    sys.exit(main())
