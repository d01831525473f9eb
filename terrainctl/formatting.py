"""Numbers and values as a reader sees them: report tables, messages, errors.

One place for the formatters the report sections used to copy (`_f`, `_pm`, `_fmt`, `_ci`,
`_pct`) and for writing a value into a sentence, so a message never shows Python's own
spelling of it (``None``, ``np.float64(16.5)``, a dict repr).
"""

from __future__ import annotations

import math
from typing import Any

MISSING = "-"


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def num(x: Any, spec: str = ".3g") -> str:
    """``x`` formatted with ``spec``; "-" when it is missing, not a number or not finite."""
    v = _finite(x)
    return MISSING if v is None else format(v, spec)


def plus_minus(value: Any, err: Any, spec: str = ".3g") -> str:
    """"1.99 ± 0.015" (the error left out when it is missing)."""
    e = num(err, spec)
    return num(value, spec) + ("" if e == MISSING else f" ± {e}")


def interval(pair: Any, spec: str = ".3g") -> str:
    """"[lo, hi]"; "-" without two bounds."""
    if not pair or len(pair) != 2:
        return MISSING
    return f"[{num(pair[0], spec)}, {num(pair[1], spec)}]"


def percent(fraction: Any, spec: str = ".1f") -> str:
    """A fraction as a percentage: 0.953 -> "95.3 %"."""
    v = _finite(fraction)
    return MISSING if v is None else f"{format(100 * v, spec)} %"


def value_text(v: Any) -> str:
    """A value inside a sentence: numbers plainly (numpy scalars too), text quoted, None as
    "none"."""
    if v is None:
        return "none"
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, bool):
        return "yes" if v else "no"
    f = _finite(v)
    if f is not None:
        return format(f, ".10g")
    return str(v)


def counts_text(counts: dict[str, int], empty: str = "none") -> str:
    """{"torque_not_positive": 3, "not_finite": 0} -> "3 torque not positive" (non-zero counts,
    largest first; ``empty`` when all are zero)."""
    items = sorted(((int(n), k) for k, n in counts.items() if n), key=lambda t: (-t[0], t[1]))
    return ", ".join(f"{n} {k.replace('_', ' ')}" for n, k in items) or empty
