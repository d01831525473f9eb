"""The report's figure rules on top of the one plotting stack (terrainctl/plotting.py: matplotlib
without pyplot): a caption on every figure, a unit on every numeric axis, tick labels that do
not run together, and deterministic PNG bytes (no software stamp).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Iterable

import numpy as np
from matplotlib.figure import Figure

from ..plotting import png_bytes, subplots
from .model import FigureBlock

DPI = 110
# A unit in parentheses or brackets at the end of an axis label: "rate of turn (rad/s)".
_UNIT_RE = re.compile(r"[\(\[][^\)\]]+[\)\]]\s*$")
# Categorical axes carry names, not quantities; they are marked with this attribute.
_CATEGORICAL_ATTR = "_terrainctl_categorical"
# Plotting more points than pixels only makes PNGs bigger.
MAX_POINTS = 4000


def new_figure(width_in: float = 7.0, height_in: float = 3.6, nrows: int = 1,
               ncols: int = 1, **subplot_kw) -> tuple[Figure, np.ndarray]:
    return subplots(width_in, height_in, nrows, ncols, dpi=DPI, layout="constrained", **subplot_kw)


def mark_categorical(ax, *axes: str) -> None:
    """Declare that the x and/or y axis of ``ax`` holds categories (channel names, labels)."""
    setattr(ax, _CATEGORICAL_ATTR, set(axes) | getattr(ax, _CATEGORICAL_ATTR, set()))


def unlabelled_axes(fig: Figure) -> list[str]:
    """Problems with axis labels: each numeric axis needs a label ending in its unit."""
    problems = []
    for i, ax in enumerate(fig.axes):
        if not ax.get_visible() or not ax.axison:
            continue
        cat = getattr(ax, _CATEGORICAL_ATTR, set())
        pairs = [("x", ax.get_xlabel()), ("y", ax.get_ylabel())]
        cbar = getattr(ax, "_colorbar", None)
        if cbar is not None:  # a colour bar has one labelled axis: along its length
            pairs = [pairs[1] if cbar.orientation == "vertical" else pairs[0]]
        for which, label in pairs:
            if not label.strip():
                problems.append(f"axes {i}: no {which} label")
            elif which not in cat and not _UNIT_RE.search(label):
                problems.append(f"axes {i}: {which} label {label!r} has no unit")
    return problems


def _texts(fig: Figure) -> list:
    """Every visible, non-empty text of ``fig``: titles, axis labels, shown tick labels,
    legends, colour-bar labels, annotations."""
    texts = set(fig.texts) | {t for leg in fig.legends for t in leg.get_texts()}
    for ax in fig.axes:
        if ax.get_visible():
            texts |= _shown_ticks(ax) | set(ax.texts) | _axis_texts(ax) | _legend_texts(ax)
    return [t for t in texts if t is not None and t.get_visible() and t.get_text().strip()]


def _shown_ticks(ax) -> set:
    out = set()
    for axis in (ax.xaxis, ax.yaxis):
        lo, hi = sorted(axis.get_view_interval())
        for tick in axis.get_major_ticks() + axis.get_minor_ticks():
            if lo - 1e-9 * abs(hi - lo) <= tick.get_loc() <= hi + 1e-9 * abs(hi - lo):
                out |= {tick.label1, tick.label2}
    return {t for t in out if t.get_visible() and t.get_text().strip()}


def _axis_texts(ax) -> set:
    return {ax.xaxis.label, ax.yaxis.label, ax.title, ax._left_title, ax._right_title,
            ax.xaxis.get_offset_text(), ax.yaxis.get_offset_text()}


def _legend_texts(ax) -> set:
    leg = ax.get_legend()
    return set(leg.get_texts()) | {leg.get_title()} if leg is not None else set()


def text_problems(fig: Figure) -> list[str]:
    """Text cut off at the figure's edge, and tick labels of one axis that run into each other
    (matplotlib's drawn extents against the figure's box)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    problems = []
    for t in _texts(fig):
        ext = t.get_window_extent(renderer)
        if ext.width == 0 and ext.height == 0:
            continue
        if ext.x0 < box.x0 - 1 or ext.y0 < box.y0 - 1 or ext.x1 > box.x1 + 1 or ext.y1 > box.y1 + 1:
            problems.append(f"text {t.get_text()!r} is cut off at the figure's edge")
    problems += [f"axes {i}: {which} tick labels overlap" for i, _, which, _, _ in _crowded(fig)]
    return problems


def _crowded(fig: Figure) -> list[tuple]:
    """(index, axes, "x"/"y", axis, shown labels) of each axis whose tick labels overlap
    (the figure must have been drawn)."""
    renderer = fig.canvas.get_renderer()
    out = []
    for i, ax in enumerate(fig.axes):
        if not ax.get_visible() or not ax.axison:
            continue
        shown = _shown_ticks(ax)
        for which, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            labels = [t for t in axis.get_ticklabels() if t in shown]
            if _overlapping([t.get_window_extent(renderer) for t in labels], which):
                out.append((i, ax, which, axis, len(labels)))
    return out


def _overlapping(exts: list, which: str) -> bool:
    exts = sorted(exts, key=lambda e: e.x0 if which == "x" else e.y0)
    return any(a.overlaps(b) for a, b in zip(exts, exts[1:]))


def unclutter_ticks(fig: Figure, tries: int = 4) -> None:
    """Where the tick labels of a numeric axis run into each other (long labels such as
    0.0496 on a narrow panel), show fewer ticks; on a categorical axis, slant the names."""
    from matplotlib.ticker import MaxNLocator
    for _ in range(tries):
        fig.canvas.draw()
        crowded = _crowded(fig)
        if not crowded:
            return
        for _, ax, which, axis, n in crowded:
            if which in getattr(ax, _CATEGORICAL_ATTR, set()):
                ax.tick_params(axis=which, labelrotation=30 if which == "x" else 0)
                continue
            # halve the tick count on each try (steps without 2.5: those need a longer label;
            # min_n_ticks=1, else the locator falls back to a finer step to show two ticks)
            nbins = max(1, (getattr(axis, "_terrainctl_nbins", None) or n) // 2)
            axis._terrainctl_nbins = nbins
            axis.set_major_locator(MaxNLocator(nbins=nbins, steps=[1, 2, 5, 10], min_n_ticks=1))


def render(fig: Figure, name: str, caption: str, alt: str = "") -> FigureBlock:
    """Encode ``fig`` as PNG; refuses a figure without a caption or without axis units, and
    thins tick labels that would run together."""
    if not caption.strip():
        raise ValueError(f"figure {name!r} has no caption")
    problems = unlabelled_axes(fig)
    if problems:
        raise ValueError(f"figure {name!r}: " + "; ".join(problems))
    unclutter_ticks(fig)
    return FigureBlock(name=safe_name(name), caption=caption.strip(),
                       png=png_bytes(fig, DPI, {"Software": None}),
                       alt=alt or _short(caption))


def write_figures(figures: list[FigureBlock], out_dir: str | Path) -> list[Path]:
    """Write each figure's PNG as DIR/<name>.png (atomically; the folder is created)."""
    from ..io.atomic import write_bytes_atomic
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for f in figures:
        write_bytes_atomic(out / f"{f.name}.png", f.png)
        paths.append(out / f"{f.name}.png")
    return paths


def _short(text: str, limit: int = 140) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 1].rsplit(" ", 1)[0] + "…"


def safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "figure"


def thin(*arrays: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, ...]:
    """Every k-th sample so a line plot stays under ``max_points`` (shape is kept visually)."""
    n = len(arrays[0]) if arrays else 0
    if n <= max_points:
        return arrays
    step = int(np.ceil(n / max_points))
    return tuple(np.asarray(a)[::step] for a in arrays)


def finite(*arrays: Iterable[float]) -> tuple[np.ndarray, ...]:
    arrs = [np.asarray(a, dtype=np.float64) for a in arrays]
    keep = np.ones(arrs[0].shape, dtype=bool)
    for a in arrs:
        keep &= np.isfinite(a)
    return tuple(a[keep] for a in arrs)
