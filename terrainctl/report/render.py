"""Report -> one self-contained HTML document (figures as base64 PNG) or Markdown + PNG files."""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

from ..errors import UsageError
from ..io.atomic import atomic_path, folder_holding_only
from .model import NOTE, OK, SKIPPED, Report, Section, Table

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1100px;
padding:1.2em 2em;color:#1b1f24;line-height:1.45}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:2px solid #d0d7de;padding-bottom:.2em;margin-top:1.8em}
h3{margin-top:1.4em}.meta{color:#57606a;font-size:.9em}
table{border-collapse:collapse;margin:.6em 0 1em;font-size:.85em}
th,td{border:1px solid #d0d7de;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f6f8fa}caption{caption-side:bottom;text-align:left;color:#57606a;padding-top:.3em}
figure{margin:1em 0 1.6em}figure img{max-width:100%;height:auto;border:1px solid #eaeef2}
figcaption{color:#393f46;font-size:.9em;margin-top:.3em}
.note{background:#fff8c5;border:1px solid #d4a72c;padding:.5em .8em;border-radius:4px}
.skipped{color:#57606a;font-size:.9em}nav ol{margin:.2em 0}
details{margin:.8em 0}summary{cursor:pointer}summary small{color:#57606a;margin-left:.6em}
"""


def _esc(x: Any) -> str:
    return html.escape("" if x is None else str(x), quote=True)


def _table_html(t: Table) -> str:
    head = "".join(f"<th>{_esc(c)}</th>" for c in t.columns)
    body = "".join("<tr>" + "".join(f"<td>{_esc(v)}</td>" for v in row) + "</tr>" for row in t.rows)
    cap = f"<caption>{_esc(t.caption)}</caption>" if t.caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


class _Counter:
    def __init__(self) -> None:
        self.n = 0

    def next(self) -> int:
        self.n += 1
        return self.n


def _section_html(sec: Section, level: int, fig_no: _Counter) -> str:
    h = f"h{min(level, 6)}"
    parts = [f'<section id="{_esc(sec.key)}" data-status="{_esc(sec.status)}">']
    if sec.collapsible:
        extra = f" <small>{_esc(sec.summary)}</small>" if sec.summary else ""
        parts.append(f"<details{' open' if sec.open else ''}><summary><{h} style=\"display:inline\">"
                     f"{_esc(sec.title)}</{h}>{extra}</summary>")
    else:
        parts.append(f"<{h}>{_esc(sec.title)}</{h}>")
    if sec.status != OK and sec.note:
        parts.append(f'<p class="note">{_esc(sec.note)}</p>')
    parts += [f"<p>{_esc(p)}</p>" for p in sec.paragraphs]
    parts += [_table_html(t) for t in sec.tables]
    for f in sec.figures:
        n = fig_no.next()
        b64 = base64.b64encode(f.png).decode("ascii")
        parts.append(f'<figure id="fig-{_esc(f.name)}"><img alt="{_esc(f.alt)}" '
                     f'src="data:image/png;base64,{b64}">'
                     f"<figcaption><b>Figure {n}.</b> {_esc(f.caption)}</figcaption></figure>")
    parts += [_section_html(s, level + 1, fig_no) for s in sec.subsections]
    if sec.collapsible:
        parts.append("</details>")
    parts.append("</section>")
    return "\n".join(parts)


def to_html(report: Report) -> str:
    shown = [s for s in report.sections if s.status != SKIPPED]
    skipped = [s for s in report.sections if s.status == SKIPPED]
    toc = "".join(f'<li><a href="#{_esc(s.key)}">{_esc(s.title)}</a>'
                  + (" (note)" if s.status == NOTE else "") + "</li>" for s in shown)
    fig_no = _Counter()
    body = "\n".join(_section_html(s, 2, fig_no) for s in shown)
    if skipped:
        body += ('\n<section id="not-shown"><h2>Not in this report</h2><ul class="skipped">'
                 + "".join(f"<li>{_esc(s.title)}: {_esc(s.note)}</li>" for s in skipped)
                 + "</ul></section>")
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
        f"<title>{_esc(report.title)}</title><style>{_CSS}</style></head><body>\n"
        f"<h1>{_esc(report.title)}</h1>\n<p class=\"meta\">terrainctl {_esc(report.version)}, "
        f"generated {_esc(report.generated)}; {_runs_text(report)}.</p>\n"
        f"<nav><ol>{toc}</ol></nav>\n{body}\n</body></html>\n")


def _runs_text(report: Report) -> str:
    """"8 runs in 1 log": runs counted as fit and diagnose count them."""
    logs = len(report.inputs)
    runs = report.n_runs or logs
    return (f"{runs} run{'s' if runs != 1 else ''} in {logs} log{'s' if logs != 1 else ''}"
            if runs != logs else f"{runs} run{'s' if runs != 1 else ''}")


def write_html(report: Report, path: str | Path) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(to_html(report), encoding="utf-8")


# -- Markdown ------------------------------------------------------------------------------
def _md_cell(v: Any) -> str:
    return str("" if v is None else v).replace("|", "\\|").replace("\n", " ")


def _table_md(t: Table) -> str:
    lines = ["| " + " | ".join(_md_cell(c) for c in t.columns) + " |",
             "|" + "---|" * len(t.columns)]
    lines += ["| " + " | ".join(_md_cell(v) for v in row) + " |" for row in t.rows]
    if t.caption:
        lines += ["", f"*{t.caption}*"]
    return "\n".join(lines)


def _section_md(sec: Section, level: int, fig_no: _Counter, images: dict[str, bytes]) -> str:
    out = ["#" * min(level, 6) + " " + sec.title, ""]
    if sec.status != OK and sec.note:
        out += [f"> **Note:** {sec.note}", ""]
    for p in sec.paragraphs:
        out += [p, ""]
    for t in sec.tables:
        out += [_table_md(t), ""]
    for f in sec.figures:
        n = fig_no.next()
        fname = f"fig{n:02d}_{f.name}.png"
        images[fname] = f.png
        out += [f"![{f.alt}](img/{fname})", "", f"**Figure {n}.** {f.caption}", ""]
    for s in sec.subsections:
        out.append(_section_md(s, level + 1, fig_no, images))
    return "\n".join(out)


def to_markdown(report: Report) -> tuple[str, dict[str, bytes]]:
    images: dict[str, bytes] = {}
    fig_no = _Counter()
    parts = [f"# {report.title}", "",
             f"terrainctl {report.version}, generated {report.generated}; "
             f"{_runs_text(report)}.", ""]
    for s in report.sections:
        if s.status == SKIPPED:
            continue
        parts.append(_section_md(s, 2, fig_no, images))
    skipped = [s for s in report.sections if s.status == SKIPPED]
    if skipped:
        parts += ["## Not in this report", ""] + [f"- {s.title}: {s.note}" for s in skipped] + [""]
    return "\n".join(parts), images


is_markdown_report = folder_holding_only(lambda name: name in ("report.md", "img"))


def write_markdown(report: Report, folder: str | Path, replace: bool = False) -> None:
    """Write ``folder/report.md`` and ``folder/img/*.png``; an earlier report there is
    replaced only with ``replace`` (--force). A folder holding anything but an earlier report
    is refused, so a mistyped path cannot replace someone's files."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--markdown {folder}: exists and is not a folder")
    if folder.is_dir() and not is_markdown_report(folder):
        raise UsageError(f"--markdown {folder}: folder holds other files; give an empty or "
                         "new folder (or one with an earlier report and --force)")
    text, images = to_markdown(report)
    with atomic_path(folder, suffix="", is_own_folder=is_markdown_report,
                     replace_folder=replace) as tmp:
        (tmp / "img").mkdir(parents=True)
        (tmp / "report.md").write_text(text, encoding="utf-8")
        for name, data in images.items():
            (tmp / "img" / name).write_bytes(data)
