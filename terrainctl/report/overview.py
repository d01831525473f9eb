"""The data overview section: what each log holds, built on ``io.summary.summarize``."""

from __future__ import annotations

import numpy as np

from ..formatting import num as _fmt
from ..io.summary import summarize
from ..log import Log, count_runs
from .figures import MAX_POINTS, mark_categorical, new_figure, render, thin
from .model import Section, Table

# Panels of the signals figure, in order of interest; channels are grouped by unit.
_UNIT_ORDER = ("rad/s", "A", "m/s", "N", "N*m", "m", "m/s^2", "degC", "V")
_MAX_PANELS = 4
_QUANTITY = {"rad/s": "angular rate", "A": "current", "m/s": "speed", "N": "force",
             "N*m": "torque", "m": "length", "m/s^2": "acceleration", "degC": "temperature",
             "V": "voltage"}
_MAX_LINES = 6


def _runs_caption(logs: list[Log]) -> str:
    n = count_runs(logs)
    if n == len(logs):
        return f"{n} run{'s' if n != 1 else ''} in this report."
    return f"{len(logs)} log{'s' if len(logs) != 1 else ''} holding {n} runs in this report."


def overview_section(runs: list[Log]) -> Section:
    sec = Section(key="overview", title="Data overview")
    summaries = [summarize(log) for log in runs]
    rows = []
    for log, s in zip(runs, summaries):
        rows.append([log.label, s["format"], _fmt(s["duration_s"], ".1f"), s["time_base"],
                     s["profile"] or "-", len(s["channels"]), len(s["warnings"])])
    sec.tables.append(Table(["run", "format", "duration (s)", "time base", "profile",
                             "channels", "warnings"], rows,
                            caption=_runs_caption(runs)))
    for i, (log, s) in enumerate(zip(runs, summaries)):
        sub = _run_subsection(i, log, s)
        # Several runs: fold each run's details so the analyses stay near the top; a run
        # with warnings stays open so they are seen.
        sub.collapsible = True
        sub.open = len(runs) == 1 or bool(s["warnings"])
        sub.summary = (f"{s['format']}, {_fmt(s['duration_s'], '.1f')} s, {len(s['channels'])} "
                       f"channels, {len(s['warnings'])} warning(s)")
        sec.subsections.append(sub)
    return sec


def _run_subsection(i: int, log: Log, s: dict) -> Section:
    sub = Section(key=f"overview-{i}", title=f"Run {log.label}")
    sub.paragraphs.append(
        f"Files: {', '.join(s['paths'])}. Format {s['format']}, duration {_fmt(s['duration_s'], '.2f')} s, "
        f"time base {s['time_base']}" + (f", profile {s['profile']}" if s["profile"] else "") + ".")
    if s["topics"]:
        sub.tables.append(Table(["topic", "type", "count", "rate (Hz)"],
                                [[t["topic"], t["type"], t["count"], _fmt(t["rate_hz"])]
                                 for t in s["topics"]], caption="Topics in the file(s)."))
    crow = []
    for name, c in s["channels"].items():
        gaps = log.channels[name].gaps()
        crow.append([name, c["unit"] or "-", c["n"], _fmt(c["rate_hz"]), _fmt(c["start_s"], ".3f"),
                     _fmt(c["end_s"], ".3f"), c["nan"], len(gaps), c["source"] or "-"])
    sub.tables.append(Table(["channel", "unit", "samples", "rate (Hz)", "start (s)", "end (s)",
                             "NaN", "gaps", "source"], crow,
                            caption="Canonical channels (SI units) mapped from the input."))
    if s["warnings"]:
        sub.tables.append(Table(["warning"], [[w] for w in s["warnings"]],
                                caption="Warnings raised while reading and checking the log."))
    if log.channels:
        sub.figures.append(_coverage_figure(i, log))
        sig = _signals_figure(i, log)
        if sig is not None:
            sub.figures.append(sig)
    return sub


def _coverage_figure(i: int, log: Log):
    names = sorted(log.channels)
    t0 = log.start_s
    fig, axes = new_figure(7.0, max(1.6, 0.22 * len(names) + 0.9))
    ax = axes[0, 0]
    for k, name in enumerate(names):
        c = log.channels[name]
        if c.n == 0:
            continue
        spans, start = [], float(c.t[0])
        for a, b in c.gaps():
            spans.append((start - t0, a - start))
            start = b
        spans.append((start - t0, float(c.t[-1]) - start))
        ax.broken_barh(spans, (k - 0.35, 0.7), color="tab:blue")
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_ylim(-0.6, len(names) - 0.4)
    ax.invert_yaxis()
    ax.set_xlabel("time since log start (s)")
    ax.set_ylabel("channel")
    mark_categorical(ax, "y")
    return render(fig, f"overview_{i}_coverage",
                  f"Time coverage of each channel in run {log.label}: bars span the recorded "
                  "samples, white breaks are gaps longer than 5 median sample periods (never "
                  "interpolated).")


def _break_at_gaps(t: np.ndarray, v: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """A NaN inside every gap so the plotted line breaks there instead of bridging it."""
    idx = np.nonzero(np.diff(t) > threshold)[0]
    if idx.size == 0:
        return t, v
    tm = (t[idx] + t[idx + 1]) / 2
    return np.insert(t, idx + 1, tm), np.insert(v.astype(np.float64), idx + 1, np.nan)


def _signals_figure(i: int, log: Log):
    by_unit: dict[str, list[str]] = {}
    for name in sorted(log.channels):
        c = log.channels[name]
        if c.is_label or c.n < 2:
            continue
        by_unit.setdefault(c.unit, []).append(name)
    units = [u for u in _UNIT_ORDER if u in by_unit][:_MAX_PANELS]
    if not units:
        return None
    t0 = log.start_s
    fig, axes = new_figure(7.0, 1.7 * len(units) + 0.6, nrows=len(units), sharex=True)
    for ax, unit in zip(axes[:, 0], units):
        for name in by_unit[unit][:_MAX_LINES]:
            c = log.channels[name]
            t, v = thin(*_break_at_gaps(c.t - t0, c.v, c.gap_threshold()))
            ax.plot(t, v, lw=0.7, label=name)
        ax.set_ylabel(f"{_QUANTITY.get(unit, 'value')} ({unit})")
        ax.legend(fontsize=6, loc="upper right", ncol=min(3, len(by_unit[unit])))
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time since log start (s)")
    for ax in axes[:-1, 0]:
        ax.set_xlabel("time since log start (s)")
        ax.xaxis.label.set_visible(False)
    shown = ", ".join(units)
    return render(fig, f"overview_{i}_signals",
                  f"Signals of run {log.label}, one panel per unit ({shown}); at most "
                  f"{_MAX_LINES} channels per panel, thinned to {MAX_POINTS} points for display.")
