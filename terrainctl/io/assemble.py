"""Assembly: accumulated topic data -> canonical channels of a ``Log``.

Per topic the time base is chosen (header.stamp where plausible, else log time); per channel
the first candidate selection (profile order) that yields data wins; units are converted to SI
and repeated stamps dropped (a channel's stamps are strictly increasing).
"""

from __future__ import annotations

import numpy as np

from ..channels import CHANNELS
from ..log import Log
from .accumulate import TopicData
from .fieldpath import Selection
from .profiles import Profile

# header.stamp is trusted when it is within this of the log time (median over the topic);
# further apart means simulated time or a clock that was never synchronised.
HEADER_OFFSET_LIMIT_S = 1.0


def is_label(channel: str) -> bool:
    spec = CHANNELS.get(channel)
    return spec is not None and spec.kind == "label"


def ns_to_s(t_ns: np.ndarray) -> np.ndarray:
    sec = t_ns // 1_000_000_000
    return sec.astype(np.float64) + (t_ns - sec * 1_000_000_000).astype(np.float64) * 1e-9


def rule_text(s: Selection) -> str:
    """Which profile rule mapped a channel, in the profile's own words."""
    m = s.mapping
    if m.type:
        return f"type {m.type} field {m.field} (on {s.topic})"
    return f"source {m.source}" + (f" (on {s.topic})" if not m.source.startswith(s.topic + ".")
                                   else "")


def topic_columns(data: dict[str, TopicData], log: Log) -> tuple[dict, dict[str, tuple]]:
    """Per (channel, topic, path): (t ns, t s, values, ok mask, missing, is label); and per
    topic: (first ns, last ns, n) of what was read."""
    used_hdr, used_log = [], []
    spans: dict[str, tuple] = {}
    results: dict[tuple[str, str, str], tuple] = {}
    for topic, d in data.items():
        if d.decode_errors:
            log.warnings.append(f"{topic}: {d.decode_errors} message(s) could not be decoded "
                                f"({d.first_error}); skipped")
        if not d.t_log:
            continue
        t_ns, order, which = choose_time(d, log.warnings)
        (used_hdr if which == "header.stamp" else used_log).append(topic)
        t_sorted = t_ns[order]
        spans[topic] = (int(t_sorted[0]), int(t_sorted[-1]), int(t_sorted.size))
        t_s = ns_to_s(t_sorted)
        t_s.flags.writeable = False  # shared by the topic's channels
        for i, s in enumerate(d.sels):
            chunks, d.vals[i] = d.vals[i], []
            if all(isinstance(c, int) for c in chunks):
                continue
            v = np.concatenate([np.full(c, np.nan) if isinstance(c, int) else c
                                for c in chunks])[order]
            del chunks
            ok = (np.array([x is not None for x in v], dtype=bool) if d.labels[i]
                  else np.isfinite(v))
            results[(s.mapping.channel, s.topic, str(s.path))] = (t_sorted, t_s, v, ok,
                                                                  d.missing[i], d.labels[i])
        d.t_log, d.t_hdr = [], []
    if used_hdr and used_log:
        log.time_base = "header.stamp+log_time"
        log.meta["time_base_topics"] = {"header.stamp": sorted(used_hdr), "log_time": sorted(used_log)}
    else:
        log.time_base = "header.stamp" if used_hdr else "log_time"
    return results, spans


def add_channels(log: Log, sels: list[Selection], results: dict, profile: Profile) -> None:
    """Per channel, the first candidate (profile order) that yields data."""
    rules: dict[str, str] = {}
    for s in sels:
        ch = s.mapping.channel
        if ch in log.channels:
            continue
        key = (ch, s.topic, str(s.path))
        res = results.pop(key, None)
        if res is None or not res[3].any():
            continue
        _add_channel(log, s, res, profile)
        rules[ch] = rule_text(s)
    results.clear()
    log.meta["channel_rules"] = rules
    unmet: dict[str, list[str]] = {}
    for s in sels:
        if s.mapping.channel not in log.channels:
            unmet.setdefault(s.mapping.channel, []).append(
                "" if s.mapping.type else f"{s.topic}.{s.path}")
    for ch, srcs in unmet.items():
        # Type mappings are opportunistic (joint-name aliases); named topics are expectations.
        if all(srcs):
            log.warnings.append(f"channel {ch}: {' / '.join(srcs)} not found in the messages")


def _add_channel(log: Log, s: Selection, res: tuple, profile: Profile) -> None:
    ch = s.mapping.channel
    t_ns, t_s, v, ok, missing, label = res
    nnan = int((~ok).sum()) - min(missing, int((~ok).sum()))
    if nnan and not label:
        log.warnings.append(f"channel {ch}: {nnan} NaN value(s) in {s.topic}.{s.path} dropped")
    # A channel needs strictly increasing stamps: keep the first of repeated ones.
    t_ok = t_ns[ok] if not ok.all() else t_ns
    first = np.ones(t_ok.size, dtype=bool)
    first[1:] = np.diff(t_ok) > 0
    del t_ok
    if not first.all():
        log.warnings.append(f"channel {ch}: {int((~first).sum())} sample(s) with a repeated "
                            f"time stamp on {s.topic} dropped")
        idx = np.nonzero(ok)[0][~first]
        ok = ok.copy()
        ok[idx] = False
    unit = profile.unit_of(ch)
    src = f"{s.topic}.{s.path}"
    full = bool(ok.all())
    t_ch = t_s if full else t_s[ok]
    v_ch = v if full else v[ok]
    if label:
        log.add(ch, t_ch, v_ch, unit="", source=src)
        return
    fct, off = s.mapping.factor_offset(unit)
    if fct != 1.0 or off != 0.0:
        v_ch = v_ch * fct + off
    log.add(ch, t_ch, v_ch, unit=unit, source=src)


def choose_time(d: TopicData, warnings: list[str]) -> tuple[np.ndarray, np.ndarray, str]:
    """(stamps ns, stable sort order, "header.stamp" | "log_time") for one topic."""
    t_log = np.concatenate(d.t_log)
    t_hdr = np.concatenate(d.t_hdr)
    which = "log_time"
    t = t_log
    if d.has_header and (t_hdr >= 0).all():
        # A zero stamp is "unset" unless the log itself starts at zero (simulated logs do).
        zero = (t_hdr == 0) & (np.abs(t_log) > 1_000_000_000)
        off_s = (t_hdr - t_log) * 1e-9
        if zero.any():
            warnings.append(f"{d.topic}: {int(zero.sum())} of {zero.size} header stamps are zero; "
                            "using log time")
        elif abs(float(np.median(off_s))) > HEADER_OFFSET_LIMIT_S:
            warnings.append(f"{d.topic}: header.stamp differs from log time by "
                            f"{float(np.median(off_s)):.3g} s (median; sim time?); using log time")
        else:
            t, which = t_hdr, "header.stamp"
            mx = float(np.max(np.abs(off_s)))
            if mx > HEADER_OFFSET_LIMIT_S:
                warnings.append(f"{d.topic}: header.stamp and log time differ by up to {mx:.3g} s")
    elif d.has_header:
        warnings.append(f"{d.topic}: some messages lack a readable header.stamp; using log time")
    order = np.argsort(t, kind="stable")
    return t, order, which
