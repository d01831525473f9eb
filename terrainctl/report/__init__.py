"""The report: figures (matplotlib, no pyplot), sections computed by the domain libraries,
rendered as one self-contained HTML file or as Markdown + PNG files.

Sits on top of the science packages and only orchestrates: every number in a report comes
from the library that owns the analysis.
"""

from .build import ANALYSES, ReportOptions, build_report
from .model import NOTE, OK, SKIPPED, FigureBlock, Report, Section, Table
from .render import to_html, to_markdown, write_html, write_markdown

__all__ = ["ANALYSES", "ReportOptions", "build_report", "Report", "Section", "Table",
           "FigureBlock", "OK", "NOTE", "SKIPPED", "to_html", "to_markdown", "write_html",
           "write_markdown"]
