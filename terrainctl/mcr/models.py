"""MCR curve models (Ojeda, Borenstein, Witus 2005, Eqs 3 and 6).

Both are functions of the magnitude of the rate of turn: the current needed to turn left or
right at the same |w| is the same physics (shear of the contact patches), and a cubic in the
signed rate could not be even in w.
"""

from __future__ import annotations

import numpy as np


def mcr_exponential(w: np.ndarray | float, i_max: float, k: float, i0: float = 0.0) -> np.ndarray:
    """I = i0 + i_max (1 - exp(-|w| / k)); w in rad/s, k in rad/s, currents in A (Eq 3).

    ``i0`` is the current at zero rate of turn (rolling resistance and no-load current), which
    the paper's Eq 3 leaves out because its curves start near zero.
    """
    w = np.abs(np.asarray(w, dtype=np.float64))
    # capped exponent: exp(-40) is negligible, and denormals would make exp() very slow
    return i0 + i_max * -np.expm1(-np.minimum(w / k, 40.0))


def mcr_cubic(w: np.ndarray | float, coef: list[float] | np.ndarray) -> np.ndarray:
    """I = k3 |w|^3 + k2 |w|^2 + k1 |w| + k0 with coef = [k3, k2, k1, k0] (Eq 6)."""
    w = np.abs(np.asarray(w, dtype=np.float64))
    return np.polyval(np.asarray(coef, dtype=np.float64), w)
