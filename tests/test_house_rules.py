"""The house rules of docs/architecture.md that a reading of the source can check: one plotting
stack (no pyplot), files under ~500 lines, functions under 80 lines unless the docstring says
why, and no module-level state that a module mutates."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "terrainctl"
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 80
# A long function is allowed when its docstring gives the reason in a sentence with this phrase.
REASON = "Long because"
# Files over MAX_FILE_LINES, each with the reason it is one file.
LONG_FILES: dict[str, str] = {}
# Functions over MAX_FUNCTION_LINES without a docstring reason, keyed by module path.
LONG_FUNCTIONS: dict[str, str] = {
    "cli/fit_terra.py:run_fit_soil": "the fit commands move to commands/ (issue 17, the commands "
                                     "layer); the CLI's command bodies are left to that move",
}
# Module-level objects that hold state on purpose.
STATEFUL: dict[str, str] = {
    "batch/worker.py:_CAPTURE_LOCK": "stdout/stderr are process-wide; jobs in threads of one "
                                     "process take turns (goes with the commands layer)",
    "batch/worker.py:_COMMAND": "the Typer command built once per worker process (goes with "
                                "the commands layer)",
    # pure memos of read-only arrays of their arguments: no caller can see or change them, and
    # they save 20-80 us a segment on the classifier's one-segment path
    "vibration/features.py:_hann": "memo of a read-only Hann window",
    "vibration/features.py:_grid": "memo of a read-only frequency grid",
}
MUTATORS = {"append", "extend", "update", "setdefault", "pop", "popitem", "clear", "add",
            "insert", "remove", "discard", "__setitem__"}


def _modules() -> list[tuple[str, ast.Module, str]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        out.append((path.relative_to(PACKAGE).as_posix(), ast.parse(text, str(path)), text))
    return out


MODULES = _modules()


def test_the_package_was_found():
    assert len(MODULES) > 50


def test_no_pyplot_and_no_backend_switch():
    """pyplot keeps a process-wide figure registry and matplotlib.use a process-wide backend:
    figures are drawn through terrainctl/plotting.py instead."""
    offenders = []
    for rel, tree, _ in MODULES:
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                names = [mod] + [f"{mod}.{a.name}" for a in node.names]
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                  and node.func.attr == "use" and isinstance(node.func.value, ast.Name)
                  and node.func.value.id == "matplotlib"):
                names = ["matplotlib.use"]
            else:
                continue
            if any(n == "matplotlib.pyplot" or n == "matplotlib.use" or n.startswith("pylab")
                   for n in names):
                offenders.append(f"{rel}:{node.lineno}")
    assert not offenders, "pyplot or matplotlib.use at " + ", ".join(offenders)


def test_files_stay_short():
    long = {rel: text.count("\n") for rel, _, text in MODULES
            if text.count("\n") > MAX_FILE_LINES and rel not in LONG_FILES}
    assert not long, f"files over {MAX_FILE_LINES} lines (split, or list in LONG_FILES): {long}"


def _functions(tree: ast.Module):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def test_functions_stay_short_or_say_why():
    long = []
    for rel, tree, _ in MODULES:
        for fn in _functions(tree):
            n = fn.end_lineno - fn.lineno + 1
            if n <= MAX_FUNCTION_LINES or REASON in (ast.get_docstring(fn) or ""):
                continue
            if f"{rel}:{fn.name}" not in LONG_FUNCTIONS:
                long.append(f"{rel}:{fn.lineno} {fn.name} ({n} lines)")
    assert not long, (f"functions over {MAX_FUNCTION_LINES} lines without {REASON!r} in the "
                      "docstring:\n" + "\n".join(long))


def _module_names(tree: ast.Module) -> set[str]:
    names = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else (
            [node.target] if isinstance(node, ast.AnnAssign) and node.value is not None else [])
        names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


def _mutations(tree: ast.Module, names: set[str]):
    """(line, name) of each place that rebinds a module-level name from inside a function
    (``global``) or changes a module-level container in place."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Global):
            yield from ((node.lineno, n) for n in node.names)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr in MUTATORS and isinstance(node.func.value, ast.Name)
              and node.func.value.id in names):
            yield node.lineno, node.func.value.id
        elif isinstance(node, (ast.Assign, ast.AugAssign, ast.Delete)):
            targets = node.target if isinstance(node, ast.AugAssign) else node.targets
            for t in targets if isinstance(targets, list) else [targets]:
                if (isinstance(t, (ast.Subscript, ast.Attribute)) and isinstance(t.value, ast.Name)
                        and t.value.id in names):
                    yield node.lineno, t.value.id


def test_no_module_level_mutable_state():
    """Caches live on the object that owns them: no module mutates a module-level container or
    rebinds a module-level name, and there is no process-wide memo (functools caches)."""
    found = []
    for rel, tree, _ in MODULES:
        names = _module_names(tree)
        found += [f"{rel}:{line} {name}" for line, name in _mutations(tree, names)
                  if f"{rel}:{name}" not in STATEFUL]
        for fn in _functions(tree):
            for dec in fn.decorator_list:
                text = ast.unparse(dec)
                memo = "lru_cache" in text or text in ("cache", "functools.cache")
                if memo and f"{rel}:{fn.name}" not in STATEFUL:
                    found.append(f"{rel}:{fn.lineno} {fn.name} @{text}")
    assert not found, "module-level state:\n" + "\n".join(found)


@pytest.mark.parametrize("source, expected", [
    ("CACHE = {}\ndef f(k):\n    CACHE[k] = 1\n", 1),
    ("SEEN = []\ndef f(k):\n    SEEN.append(k)\n", 1),
    ("N = 0\ndef f():\n    global N\n    N = 1\n", 1),
    ("TABLE = {'a': 1}\ndef f(k):\n    return TABLE[k]\n", 0),
    ("def f():\n    local = {}\n    local['a'] = 1\n    return local\n", 0),
])
def test_the_state_check_can_fail(source, expected):
    tree = ast.parse(source)
    assert len(list(_mutations(tree, _module_names(tree)))) == expected
