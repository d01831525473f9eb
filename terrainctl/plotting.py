"""The one plotting stack: matplotlib's object API without pyplot.

pyplot keeps a process-wide registry of open figures and a backend chosen once per process
(``matplotlib.use``); a library that plots inside batch workers or tests should touch neither.
Here a figure is a plain ``Figure`` on its own Agg canvas, freed when it goes out of scope, and
it is written through io/atomic.py like every other output. report/figures.py adds the report's
rules (captions, a unit on every axis) on top of these helpers.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .io.atomic import write_bytes_atomic


def subplots(width_in: float, height_in: float, nrows: int = 1, ncols: int = 1, *,
             dpi: float | None = None, layout: str | None = None,
             **subplot_kw: Any) -> tuple[Figure, np.ndarray]:
    """A figure of ``width_in`` x ``height_in`` inches on an Agg canvas and its axes as a 2-D
    array (``axes[row, col]``, also for one panel). ``dpi``/``layout`` None: matplotlib's
    defaults, as ``pyplot.subplots`` would use."""
    fig = Figure(figsize=(width_in, height_in), dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False, **subplot_kw)


def png_bytes(fig: Figure, dpi: float, metadata: dict[str, Any] | None = None) -> bytes:
    """``fig`` encoded as PNG at ``dpi`` (``metadata``: PNG text chunks, None for
    matplotlib's)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata=metadata)
    return buf.getvalue()


def save_png(fig: Figure, path: str | Path, dpi: float) -> Path:
    """Write ``fig`` as a PNG file atomically (io/atomic.py creates the folder and turns an
    unwritable target into the project's OutputError); returns the path."""
    write_bytes_atomic(path, png_bytes(fig, dpi))
    return Path(path)
