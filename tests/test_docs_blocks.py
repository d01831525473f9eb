"""Every command block of README.md and docs/*.md that shows output is run and compared.

The mechanism is docs/regenerate.py (see its docstring): blocks carry a `<!-- docrun: NAME -->`
marker, run in a scratch folder on the shipped sample logs, and every shown line must match the
printed one, numbers at the precision they are shown with. A failure names the page, line and
block that drifted; `python docs/regenerate.py PAGE` rewrites it from the commands.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("docs_regenerate", ROOT / "docs" / "regenerate.py")
regen = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = regen   # dataclasses look their module up there
_spec.loader.exec_module(regen)

PAGES = regen.PAGES


def _pages(slow: bool) -> list[Path]:
    out = []
    for page in PAGES:
        blocks = [b for b in regen.parse_page(page) if not b.skip and not b.manual]
        if any(b.slow == slow for b in blocks):
            out.append(page)
    return out


def _check(page: Path, tmp_path: Path, with_slow: bool) -> None:
    if shutil.which("jq") is None and "| jq" in page.read_text(encoding="utf-8"):
        pytest.skip("jq is not installed (the page pipes output through it)")
    _, outcome = regen.check_page(page, tmp_path / "docs" / page.stem, with_slow=with_slow,
                                  with_manual=False)
    rel = page.relative_to(ROOT)
    assert not outcome.problems, (
        f"{len(outcome.problems)} shown output line(s) of {rel} drifted from the commands "
        f"(regenerate with: python docs/regenerate.py {rel}):\n\n"
        + "\n\n".join(str(p) for p in outcome.problems))


def test_every_block_showing_commands_is_checked_and_named_once():
    names: dict[str, str] = {}
    for page in PAGES:
        rel = page.relative_to(ROOT)
        unmarked = regen.unmarked_output_blocks(page)
        assert not unmarked, (f"{rel}: blocks at lines {unmarked} show `$` commands without a "
                              "<!-- docrun: NAME --> marker (see docs/regenerate.py)")
        for b in regen.parse_page(page):
            assert b.name not in names, f"docrun name {b.name} in {rel} and {names[b.name]}"
            names[b.name] = str(rel)
            assert b.commands, f"{b.where}: a docrun block without `$` commands"
    assert len(names) >= 20


@pytest.mark.parametrize("page", _pages(slow=False), ids=lambda p: p.name)
def test_doc_page_matches_its_commands(page, tmp_path):
    _check(page, tmp_path, with_slow=False)


@pytest.mark.slow
@pytest.mark.parametrize("page", _pages(slow=True), ids=lambda p: p.name)
def test_doc_page_with_slow_blocks_matches_its_commands(page, tmp_path):
    _check(page, tmp_path, with_slow=True)


def test_comparison_at_shown_precision():
    assert regen.number_matches("0.0217", "0.02174")
    assert not regen.number_matches("0.0217", "0.0200")
    assert regen.number_matches("5075", "5075") and not regen.number_matches("5075", "5065")
    assert regen.number_matches("1.6e-04", "1.64e-04") and not regen.number_matches("1.6e-04", "1.7e-04")
    assert regen.line_mismatch("mean 0.02, n 12", "mean 0.0201, n 12", None) is None
    assert "shows 12" in regen.line_mismatch("mean 0.02, n 12", "mean 0.02, n 13", None)
    assert regen.line_mismatch("took 3.1 s", "took 9.9 s", r"\d+\.\d s") is None


def test_ellipsis_stands_for_any_lines_and_shapes_must_line_up():
    shown = ["head 1", "...", "tail 2.0"]
    assert regen.align(shown, ["head 1", "a", "b", "tail 2.04"], None) == [(0, 0), (2, 3)]
    assert regen.align(shown, ["head 1", "tail 2"], None) == [(0, 0), (2, 1)]
    assert regen.align(["head 1", "tail 2"], ["head 1", "new line", "tail 2"], None) is None


def test_regenerate_rewrites_only_drifted_lines(tmp_path, monkeypatch):
    page = tmp_path / "page.md"
    page.write_text("text\n<!-- docrun: demo -->\n```\n$ printf 'a 1.00\\nb 2\\n'\na 1.0\nb 3\n"
                    "$ echo same 5\nsame 5\n```\n", encoding="utf-8")
    monkeypatch.setattr(regen, "ROOT", tmp_path)
    monkeypatch.setattr(regen, "LINKED", ())
    blocks, outcome = regen.check_page(page, tmp_path / "scratch")
    assert [p.message.splitlines()[0] for p in outcome.problems] == \
        ["line 6 shows 3 where the command prints 2:"]
    assert regen.rewrite(page, blocks, outcome)
    assert page.read_text(encoding="utf-8").splitlines()[4:8] == ["a 1.0", "b 2", "$ echo same 5", "same 5"]
    _, again = regen.check_page(page, tmp_path / "scratch")
    assert not again.problems


def test_canonical_csv_time_columns_match_the_reader():
    from terrainctl.io.csvlog import TIME_COLUMNS_NS, TIME_COLUMNS_S
    from terrainctl.io.profiles import load_profile
    desc = load_profile("canonical-csv").description
    row = next(line for line in (ROOT / "docs" / "profiles.md").read_text(encoding="utf-8").splitlines()
               if line.startswith("| `canonical-csv` |"))
    for name in TIME_COLUMNS_S + TIME_COLUMNS_NS:
        assert name in desc.replace(",", " ").split(), (name, desc)
        assert f"`{name}`" in row, (name, row)
