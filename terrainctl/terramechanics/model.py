"""The one Wong–Reece wheel model both `fit --model soil --method wong-reece` and
`diagnose --model soil` use: parameter table, bounds, transforms, and a load-balanced predict.

Parameters (SI): c [Pa], phi [rad], k [m] (shear modulus), n [-], K = k_c/b + k_phi
[N/m^(n+2)] (one wheel width cannot separate k_c and k_phi), c1, c2 [-] (theta_m =
(c1 + c2 i) theta1). The fit works in coordinates (``to_fit``/``from_fit``): c in kPa, phi in
deg, ln k, n, ln K, c1, c2, bounded by ``FIT_BOUNDS``.

Prediction is load-balanced: W is the accurate input, so theta1 follows from the W balance
(two chord-Newton steps in ln theta1 from the measured value, with each sample's slope
d ln W / d ln theta1 taken once at a reference solution) and the sinkage z becomes an output
next to T and DP. Sinkage noise then no longer enters the T and DP predictions (at low sinkage
it is the largest error source).

``WongReeceModel`` owns a small cache of contact sums (wong_reece.ContactSums) keyed by their
exact inputs: the first Newton step starts at the measured theta1 and depends only on n, k,
c1, c2 and the shear radius, so columns of c, phi and K (and effects that only scale shear)
reuse its quadrature. It also keeps the last load-balanced evaluations (``EvaluationCache``),
with their derivatives once asked for: a least-squares fit evaluates the residual and then the
Jacobian at the same point, the engine predicts at a fit's optimum again for its held-out folds
and every candidate effect is linearised at the same base optimum. Both caches live on the
model object, never at module level, and hand out read-only arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .soils import Wheel
from .wong_reece import ContactSums, contact_sums, forces_from_sums

PARAMS = ("c", "phi", "k", "n", "K", "c1", "c2")
# lower, upper in fit coordinates (see to_fit)
FIT_BOUNDS = {
    "c": (0.0, 200.0),                           # kPa
    "phi": (1.0, 60.0),                          # deg
    "k": (float(np.log(5e-4)), float(np.log(0.2))),   # ln m
    "n": (0.05, 2.0),
    "K": (float(np.log(1e4)), float(np.log(1e9))),    # ln N/m^(n+2)
    "c1": (0.05, 0.7),
    "c2": (-0.3, 0.6),
}
# The unit each parameter is reported in (fit's and diagnose's tables) and the factor from SI.
REPORT_UNITS: dict[str, tuple[str, float]] = {
    "c": ("kPa", 1e-3), "phi": ("deg", 180.0 / np.pi), "k": ("mm", 1e3), "n": ("-", 1.0),
    "K": ("N/m^(n+2)", 1.0), "c1": ("-", 1.0), "c2": ("-", 1.0),
}
NEWTON_STEPS = 2
NEWTON_CLIP = 0.7      # ln theta1 per step
# Largest contraction factor squared of the chord steps at which the implicit derivative of the
# balance stands for the steps' own (its relative error is about that factor): 2 %.
BALANCE_JACOBIAN_TOL = 0.02


def to_fit(name: str, v: float) -> float:
    if name == "c":
        return v / 1e3
    if name == "phi":
        return float(np.degrees(v))
    if name in ("k", "K"):
        return float(np.log(v))
    return float(v)


def from_fit(name: str, u: Any) -> Any:
    if name == "c":
        return u * 1e3
    if name == "phi":
        return np.radians(u)
    if name in ("k", "K"):
        return np.exp(u)
    return u


def si_bounds(name: str) -> tuple[float, float]:
    """FIT_BOUNDS of ``name`` in SI."""
    lo, hi = FIT_BOUNDS[name]
    return float(from_fit(name, lo)), float(from_fit(name, hi))


def report_value(name: str, v: float) -> float:
    """SI -> the unit of REPORT_UNITS."""
    return float(v) * REPORT_UNITS[name][1] if name in REPORT_UNITS else float(v)


@dataclass(frozen=True)
class Balanced:
    """Load-balanced prediction: theta1 from the W balance, z, T, DP there, W the balanced load."""

    theta1: np.ndarray
    z: np.ndarray
    T: np.ndarray
    DP: np.ndarray
    W: np.ndarray
    # the contact sums at the balanced theta1 (what balanced_jacobian differentiates)
    sums: ContactSums | None = field(default=None, repr=False, compare=False)
    # samples where a chord step was clipped (the steps' result is then far from the balance)
    clipped: np.ndarray | None = field(default=None, repr=False, compare=False)

    def outputs(self) -> dict[str, np.ndarray]:
        return {"z": self.z, "T": self.T, "DP": self.DP, "W": self.W}


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _freeze_balanced(b: Balanced) -> Balanced:
    for a in (b.theta1, b.z, b.T, b.DP, b.W, b.clipped):
        if a is not None:
            _frozen(a)
    if b.sums is not None:
        for name in ("s_cos", "s_sin", "e_sin", "es_sin", "e_cos", "es_cos", "e", "es", "rs", "n"):
            _frozen(getattr(b.sums, name))
    return b


class EvaluationCache:
    """Recent evaluations keyed by a tuple of scalars and by the exact content of their input
    arrays, as a segmented LRU: an entry asked for again moves to a protected segment, so the
    few points evaluated over and over (a base optimum every candidate is linearised at) stay
    while one-off evaluations (a fold's trial point) pass through the probation segment."""

    def __init__(self, budget_bytes: float, probation: int = 6, protected: int = 4) -> None:
        self.budget = float(budget_bytes)
        self.sizes = (int(probation), int(protected))
        self._probation: list[list[Any]] = []    # [key, arrays, value], newest first
        self._protected: list[list[Any]] = []

    @staticmethod
    def _same(a0: tuple[np.ndarray, ...], arrays: tuple[np.ndarray, ...]) -> bool:
        return len(a0) == len(arrays) and all(
            a.shape == b.shape and np.array_equal(a, b, equal_nan=True) for a, b in zip(a0, arrays))

    def get(self, key: tuple, arrays: tuple[np.ndarray, ...]) -> list[Any] | None:
        """The entry [key, arrays, value] (value may be updated in place), or None."""
        for seg in (self._protected, self._probation):
            for pos, entry in enumerate(seg):
                if entry[0] == key and self._same(entry[1], arrays):
                    seg.pop(pos)
                    self._protected.insert(0, entry)
                    self._trim(arrays)
                    return entry
        return None

    def put(self, key: tuple, arrays: tuple[np.ndarray, ...], value: Any) -> list[Any]:
        entry = [key, tuple(np.array(a, dtype=np.float64) for a in arrays), value]
        self._probation.insert(0, entry)
        self._trim(arrays)
        return entry

    def _trim(self, arrays: tuple[np.ndarray, ...]) -> None:
        # ~60 float arrays of the sample count per entry (inputs, outputs, sums, derivatives)
        size = max((a.size for a in arrays), default=1)
        keep = int(max(1, self.budget // (480 * max(size, 1))))
        n_prot = min(self.sizes[1], keep // 2)
        while len(self._protected) > n_prot:
            self._probation.insert(0, self._protected.pop())
        # the newest evaluation always stays: its Jacobian is usually asked for next
        del self._probation[max(min(self.sizes[0], keep - len(self._protected)), 1):]


class WongReeceModel:
    """Wong–Reece wheel on one wheel, with its own contact-sum and evaluation caches (see
    module doc)."""

    def __init__(self, wheel: Wheel, nodes: int = 8, max_entries: int = 6,
                 budget_bytes: float = 64e6) -> None:
        self.wheel = wheel
        self.nodes = int(nodes)
        self.max_entries = int(max_entries)
        self.budget = float(budget_bytes)
        self._entries: list[tuple[tuple, tuple[np.ndarray, ...], ContactSums]] = []
        self._evaluations = EvaluationCache(budget_bytes)

    def to_dict(self) -> dict[str, Any]:
        return {"model": "Wong-Reece, load-balanced", "wheel": self.wheel.to_dict(),
                "nodes": self.nodes}

    # -- quadrature --------------------------------------------------------------------
    def _sums(self, theta1: np.ndarray, slip: np.ndarray, p: Mapping[str, float],
              shear_radius: Any, cache: bool, load_only: bool = False) -> ContactSums:
        rs = None if shear_radius is None else np.asarray(shear_radius, dtype=np.float64)
        if not cache:
            return contact_sums(theta1, slip, self.wheel, p["c1"], p["c2"], p["n"], p["k"],
                                shear_radius=rs, nodes=self.nodes, load_only=load_only)
        arrays = (theta1, slip) + ((rs,) if rs is not None and rs.ndim else ())
        key = (float(p["c1"]), float(p["c2"]), float(p["n"]), float(p["k"]),
               None if rs is None or rs.ndim else float(rs), len(arrays), load_only)
        for pos, (k0, a0, sums) in enumerate(self._entries):
            if k0 == key and all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(a0, arrays)):
                self._entries.insert(0, self._entries.pop(pos))
                return sums
        sums = contact_sums(theta1, slip, self.wheel, p["c1"], p["c2"], p["n"], p["k"],
                            shear_radius=rs, nodes=self.nodes, load_only=load_only)
        # ~12 float arrays per entry: keep within the memory budget on large datasets.
        keep = int(max(1, min(self.max_entries, self.budget // (96 * max(theta1.size, 1)))))
        self._entries = [(key, tuple(a.copy() for a in arrays), sums)] + self._entries[:keep - 1]
        return sums

    def forces(self, p: Mapping[str, float], theta1: Any, slip: Any, *, shear_scale: Any = 1.0,
               shear_radius: Any = None, cache: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(W, T, DP) at entry angle theta1 for parameters p (SI)."""
        th = np.asarray(theta1, dtype=np.float64)
        i = np.asarray(slip, dtype=np.float64)
        sums = self._sums(th, i, p, shear_radius, cache)
        return forces_from_sums(sums, 0.0, p["K"], p["c"], p["phi"], shear_scale)

    def load(self, p: Mapping[str, float], theta1: Any, slip: Any, *, shear_scale: Any = 1.0,
             shear_radius: Any = None, cache: bool = False) -> np.ndarray:
        """W at entry angle theta1 (as ``forces``, from the load's three contact sums only)."""
        th = np.asarray(theta1, dtype=np.float64)
        i = np.asarray(slip, dtype=np.float64)
        sums = self._sums(th, i, p, shear_radius, cache, load_only=True)
        return forces_from_sums(sums, 0.0, p["K"], p["c"], p["phi"], shear_scale)[0]

    # -- load balance ------------------------------------------------------------------
    def balance_slope(self, p: Mapping[str, float], theta1: Any, slip: Any,
                      h: float = 0.01) -> np.ndarray:
        """d ln W / d ln theta1 per sample at parameters p (the chord of the Newton steps)."""
        th = np.asarray(theta1, dtype=np.float64)
        w_lo = self.load(p, th, slip)
        w_hi = self.load(p, th * np.exp(h), slip)
        return np.clip((np.log(np.maximum(w_hi, 1e-300)) - np.log(np.maximum(w_lo, 1e-300))) / h,
                       0.3, 10.0)

    def _evaluation(self, p: Mapping[str, float], theta1_meas: Any, slip: Any, W: Any,
                    slope: Any, shear_scale: Any, shear_radius: Any) -> list[Any]:
        """The cache entry [key, arrays, {"balanced": ..., maybe "derivatives": ...}] of one
        load-balanced evaluation, computed when not kept."""
        arrays = [np.asarray(a, dtype=np.float64) for a in (theta1_meas, slip, W, slope)]
        key: list[Any] = [tuple(sorted((k, float(v)) for k, v in p.items()))]
        for extra in (shear_scale, shear_radius):
            a = None if extra is None else np.asarray(extra, dtype=np.float64)
            if a is not None and a.ndim:
                arrays.append(a)
                key.append("array")
            else:
                key.append(None if a is None else float(a))
        got = self._evaluations.get(tuple(key), tuple(arrays))
        if got is None:
            b = self._balance(p, theta1_meas, slip, W, slope, shear_scale, shear_radius)
            got = self._evaluations.put(tuple(key), tuple(arrays), {"balanced": _freeze_balanced(b)})
        return got

    def balanced(self, p: Mapping[str, float], theta1_meas: Any, slip: Any, W: Any,
                 slope: Any, *, shear_scale: Any = 1.0, shear_radius: Any = None) -> Balanced:
        """theta1 from the W balance (NEWTON_STEPS chord steps from the measured theta1), then
        z, T, DP there (read-only arrays, possibly shared with earlier calls)."""
        return self._evaluation(p, theta1_meas, slip, W, slope, shear_scale,
                                shear_radius)[2]["balanced"]

    def _balance(self, p: Mapping[str, float], theta1_meas: Any, slip: Any, W: Any,
                 slope: Any, shear_scale: Any, shear_radius: Any) -> Balanced:
        i = np.asarray(slip, dtype=np.float64)
        th_m = np.asarray(theta1_meas, dtype=np.float64)
        ln_w = np.log(np.asarray(W, dtype=np.float64))
        sl = np.asarray(slope, dtype=np.float64)
        u = np.log(th_m)
        clipped = np.zeros(u.shape, dtype=bool)
        for step in range(NEWTON_STEPS):
            th = th_m if step == 0 else np.exp(u)
            w_u = self.load(p, th, i, shear_scale=shear_scale, shear_radius=shear_radius,
                            cache=step == 0)
            du = (np.log(np.maximum(w_u, 1e-300)) - ln_w) / sl
            clipped |= np.abs(du) >= NEWTON_CLIP
            u = u - np.clip(du, -NEWTON_CLIP, NEWTON_CLIP)
        th = np.exp(u)
        sums = self._sums(th, i, p, shear_radius, cache=False)
        w_b, t_b, dp_b = forces_from_sums(sums, 0.0, p["K"], p["c"], p["phi"], shear_scale)
        return Balanced(th, self.wheel.radius * (1.0 - np.cos(th)), t_b, dp_b, w_b, sums, clipped)

    def balanced_jacobian(self, p: Mapping[str, float], theta1_meas: Any, slip: Any, W: Any,
                          slope: Any, *, shear_scale: Any = 1.0, shear_radius: Any = None
                          ) -> tuple[Balanced, dict[str, dict[str, np.ndarray]] | None]:
        """``balanced`` and the derivatives {output z/T/DP: {parameter: array}} of its outputs
        w.r.t. the seven parameters (SI), by implicit differentiation of the load balance
        (terramechanics.jacobian): one extra pass over the nodes instead of finite differences,
        each of which re-solves the balance.

        The derivatives are None where the chord steps did not converge well enough for the
        implicit derivative to stand for theirs: a step clipped, or the contraction factor
        squared (1 - s/slope)^2 above BALANCE_JACOBIAN_TOL for some sample (s the true
        d ln W / d ln theta1 there); callers then take finite differences."""
        entry = self._evaluation(p, theta1_meas, slip, W, slope, shear_scale, shear_radius)[2]
        b = entry["balanced"]
        if "derivatives" not in entry:
            entry["derivatives"] = self._derivatives(b, p, slip, slope, shear_scale, shear_radius)
        return b, entry["derivatives"]

    def _derivatives(self, b: Balanced, p: Mapping[str, float], slip: Any, slope: Any,
                     shear_scale: Any, shear_radius: Any) -> dict[str, dict[str, np.ndarray]] | None:
        from .jacobian import balanced_derivatives
        if b.clipped is not None and b.clipped.any():
            return None
        i = np.asarray(slip, dtype=np.float64)
        rs = None if shear_radius is None else np.asarray(shear_radius, dtype=np.float64)
        d = balanced_derivatives(b.sums, b.theta1, i, dict(p), shear_scale, rs, self.nodes)
        s_true = d.pop("balance")["slope"]
        contraction2 = (1.0 - s_true / np.asarray(slope, dtype=np.float64)) ** 2
        if not np.all(np.isfinite(contraction2)) or float(np.max(contraction2)) > BALANCE_JACOBIAN_TOL:
            return None
        return {o: {k: _frozen(v) for k, v in col.items()} for o, col in d.items()}
