"""What a report is made of: sections holding text, tables and captioned figures.

Plain data, so one report renders to HTML (figures embedded) and to Markdown (figures as PNG
files) from the same objects, and tests can inspect it without parsing HTML.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

OK = "ok"
NOTE = "note"        # the analysis could not run on this data; the note says why
SKIPPED = "skipped"  # the data do not hold what the section needs (not requested explicitly)


@dataclass(frozen=True)
class FigureBlock:
    """A rendered figure: PNG bytes, a caption saying what it shows, a file-safe name."""

    name: str
    caption: str
    png: bytes
    alt: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "caption": self.caption, "bytes": len(self.png)}


@dataclass(frozen=True)
class Table:
    columns: list[str]
    rows: list[list[Any]]
    caption: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"columns": self.columns, "rows": self.rows, "caption": self.caption}


@dataclass
class Section:
    key: str
    title: str
    status: str = OK
    note: str = ""
    paragraphs: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[FigureBlock] = field(default_factory=list)
    subsections: list["Section"] = field(default_factory=list)
    # HTML only: a folded <details> block (summary = title + ``summary``), opened if ``open``.
    collapsible: bool = False
    open: bool = True
    summary: str = ""

    def all_figures(self) -> list[FigureBlock]:
        out = list(self.figures)
        for s in self.subsections:
            out.extend(s.all_figures())
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "title": self.title, "status": self.status,
                "note": self.note or None,
                "figures": [f.to_dict() for f in self.figures],
                "subsections": [s.to_dict() for s in self.subsections]}


@dataclass
class Report:
    title: str
    inputs: list[list[str]]
    sections: list[Section]
    generated: str = ""
    version: str = ""
    n_runs: int = 0      # runs as fit and diagnose count them (a testbed log holds several)

    def to_dict(self) -> dict[str, Any]:
        return {"title": self.title, "inputs": self.inputs, "n_runs": self.n_runs,
                "generated": self.generated,
                "version": self.version, "sections": [s.to_dict() for s in self.sections],
                "figures": sum(len(s.all_figures()) for s in self.sections)}
