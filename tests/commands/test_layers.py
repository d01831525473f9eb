"""Dependencies point down (docs/architecture.md): nothing outside terrainctl/cli imports the
CLI; batch runs commands through the commands layer."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[2] / "terrainctl"


def imported_modules(source: str, module: str) -> list[str]:
    """Absolute names of what ``source`` (the text of module ``module``) imports; relative
    imports resolved against its package, ``from X import name`` counted as ``X.name`` too
    (``from .. import cli`` imports a module)."""
    parts = module.split(".")
    package = parts if module.endswith(".__init__") else parts[:-1]
    package = [p for p in package if p != "__init__"]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            out.append(mod)
            out += [f"{mod}.{a.name}" for a in node.names]
    return out


def _is_cli(name: str) -> bool:
    return name == "terrainctl.cli" or name.startswith("terrainctl.cli.")


def test_the_resolver_sees_every_spelling_of_a_cli_import():
    src = ("from ..cli.main import app\nfrom .. import cli\nimport terrainctl.cli.common\n"
           "from ..commands import execute\nfrom .plan import Job\n")
    names = imported_modules(src, "terrainctl.batch.worker")
    assert [n for n in names if _is_cli(n)] == ["terrainctl.cli.main", "terrainctl.cli.main.app",
                                                "terrainctl.cli", "terrainctl.cli.common"]
    assert "terrainctl.batch.plan" in names and "terrainctl.commands.execute" in names
    # the package's own __init__ resolves against itself
    assert imported_modules("from .base import Result\n", "terrainctl.commands.__init__") == \
        ["terrainctl.commands.base", "terrainctl.commands.base.Result"]


def test_nothing_outside_cli_imports_cli():
    offenders = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        # cli/ itself, and ``python -m terrainctl``: the entry point sits above every layer
        if rel.parts[1] in ("cli", "__main__"):
            continue
        names = imported_modules(path.read_text(encoding="utf-8"), ".".join(rel.parts))
        offenders += [f"{rel}: {n}" for n in names if _is_cli(n)]
    assert offenders == []


def test_batch_worker_runs_the_commands_layer():
    src = (PKG / "batch" / "worker.py").read_text(encoding="utf-8")
    names = imported_modules(src, "terrainctl.batch.worker")
    assert "terrainctl.commands.execute" in names
    assert not any(n.startswith(("typer", "click")) for n in names)
