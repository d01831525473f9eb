"""Vectorised Wong–Reece model of a rigid driven wheel (methods.md 2.1).

Angles are measured from the vertical through the axle; theta1 is the entry angle, theta2 the
exit angle (default 0), theta_m = (c1 + c2 i) theta1 the angle of peak normal stress.

    sigma1(th) = (k_c/b + k_phi) r^n (cos th - cos theta1)^n                  theta_m <= th <= theta1
    sigma2(th) = (k_c/b + k_phi) r^n [cos(theta1 - (th - theta2)(theta1 - theta_m)/(theta_m - theta2))
                                      - cos theta1]^n                          theta2 <= th <= theta_m
    j(th)      = r_s (theta1 - th) - r (1 - i)(sin theta1 - sin th)
    tau(th)    = (c + sigma tan phi)(1 - exp(-j/k)) * shear_scale
    W  = r b  ∫ sigma cos th dth + r_s b ∫ tau sin th dth
    DP = r_s b ∫ tau cos th dth - r b ∫ sigma sin th dth
    T  = r_s^2 b ∫ tau dth

r_s is the radius the soil is sheared at: r for a smooth wheel, r + lambda h with grousers
(effects.grouser_shear_radius); shear_scale carries a rate-dependent shear strength
(effects.rate_shear_factor). With r_s = r and shear_scale = 1 these are exactly the textbook
equations. The compaction resistance b (k_c/b + k_phi) z^(n+1)/(n+1) is the sigma sin th part of
the DP integral: it must not be added again.

Integrals use fixed Gauss–Legendre quadrature on each of [theta2, theta_m] and [theta_m,
theta1] separately (the stress has a kink at theta_m), vectorised over samples: every argument
broadcasts against the others, so soil parameters may be per-sample arrays (used by fits). The
loops over samples x nodes are compiled (kernels.py, numba); this module calls them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Union

import numpy as np

from .soils import Soil, Wheel

SOIL_KEYS = ("n", "k_c", "k_phi", "c", "phi", "k")
DEFAULT_NODES = 24

SoilLike = Union[Soil, Mapping[str, Any]]



def _leggauss01(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights of order ``m`` on [0, 1] (read-only)."""
    x, w = np.polynomial.legendre.leggauss(m)
    x, w = (x + 1.0) / 2.0, w / 2.0
    x.flags.writeable = w.flags.writeable = False
    return x, w


# The orders the fits use (8, the estimator's and diagnose's) and the default are constant
# tables: leggauss costs ~0.2-0.6 ms, as much as a forward pass over a few hundred samples, and
# the fits ask for the rule thousands of times. Another order is computed when asked for.
_GL_TABLES = {m: _leggauss01(m) for m in (8, DEFAULT_NODES)}


def _gauss(m: int) -> tuple[np.ndarray, np.ndarray]:
    got = _GL_TABLES.get(m)
    return got if got is not None else _leggauss01(m)


def soil_params(soil: SoilLike) -> dict[str, Any]:
    """The six model parameters of a Soil, or of a mapping holding them (values may be arrays).

    A mapping may give ``K`` (the combined modulus k_c/b + k_phi, N/m^(n+2)) instead of k_c and
    k_phi: with one wheel width the two are not separately identifiable, so fits use K.
    """
    if isinstance(soil, Soil):
        return {k: getattr(soil, k) for k in SOIL_KEYS}
    d = dict(soil)
    if "K" in d:
        d.setdefault("k_c", 0.0)
        d["k_phi"] = d.pop("K")
    missing = [k for k in SOIL_KEYS if k not in d]
    if missing:
        raise ValueError(f"soil parameters missing: {', '.join(missing)}")
    return {k: d[k] for k in SOIL_KEYS}


def _col(x: Any) -> Any:
    """Per-sample value as a column against the quadrature nodes."""
    a = np.asarray(x, dtype=np.float64)
    return a.reshape(-1, 1) if a.ndim else a


def wheel_forces(theta1: Any, slip: Any, soil: SoilLike, wheel: Wheel, c1: Any, c2: Any,
                 theta2: Any = 0.0, *, shear_scale: Any = 1.0, shear_radius: Any = None,
                 nodes: int = DEFAULT_NODES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(W [N], T [N*m], DP [N]) at entry angle ``theta1`` [rad] and slip ``slip`` [-].

    All array arguments broadcast; the outputs have the broadcast shape (1-D at least)."""
    p = soil_params(soil)
    arrays = [theta1, slip, c1, c2, theta2, shear_scale] + [p[k] for k in SOIL_KEYS]
    if shear_radius is not None:
        arrays.append(shear_radius)
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    shape = shape if shape else (1,)

    def full(a: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(a, dtype=np.float64), shape)

    sums = contact_sums(full(theta1), slip, wheel, c1, c2, p["n"], p["k"], theta2,
                        shear_radius=shear_radius, nodes=nodes)
    return forces_from_sums(sums, p["k_c"], p["k_phi"], p["c"], p["phi"], shear_scale)


CHUNK = 2048


@dataclass(frozen=True)
class ContactSums:
    """Per-sample quadrature sums that hold all of the contact geometry.

    With s = sigma / modulus (the normal stress shape), E = 1 - exp(-j/k) (the mobilised share
    of the shear strength) and w the quadrature weights of both sides:
    s_cos = sum w s cos th, s_sin = sum w s sin th, e_sin = sum w E sin th,
    es_sin = sum w s E sin th, e_cos, es_cos likewise, e = sum w E, es = sum w s E.
    W, T and DP are linear in the modulus, c and modulus tan phi given these (forces_from_sums),
    so a change of only those parameters (or of shear_scale) needs no new quadrature."""

    s_cos: np.ndarray
    s_sin: np.ndarray
    e_sin: np.ndarray
    es_sin: np.ndarray
    e_cos: np.ndarray
    es_cos: np.ndarray
    e: np.ndarray
    es: np.ndarray
    rs: np.ndarray       # shear radius per sample (m)
    n: np.ndarray        # pressure-sinkage exponent per sample
    radius: float
    width: float
    shape: tuple[int, ...]


def contact_sums(theta1: Any, slip: Any, wheel: Wheel, c1: Any, c2: Any, n: Any, k: Any,
                 theta2: Any = 0.0, *, shear_radius: Any = None,
                 nodes: int = DEFAULT_NODES, load_only: bool = False) -> ContactSums:
    """The quadrature part of the Wong–Reece integrals (everything but modulus, c, phi and the
    shear scale) at entry angle ``theta1`` [rad], slip, theta_m = (c1 + c2 i) theta1, exponent
    ``n`` and shear modulus ``k`` [m]. Arguments broadcast against each other.

    ``load_only``: only the sums of the vertical force W, the others None (forces_from_sums
    then gives W alone): what the steps of the load balance need, at 10 % less work."""
    arrays = [theta1, slip, c1, c2, theta2, n, k]
    if shear_radius is not None:
        arrays.append(shear_radius)
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    shape = shape if shape else (1,)
    size = int(np.prod(shape))

    def flat(a: Any) -> np.ndarray:
        # a fresh writable C-contiguous copy: the compiled kernels then meet one array type
        # (broadcast or read-only views would each compile a variant of their own)
        return np.array(np.broadcast_to(np.asarray(a, dtype=np.float64), shape).reshape(size))

    r, b = float(wheel.radius), float(wheel.width)
    th1, i, th2 = flat(theta1), flat(slip), flat(theta2)
    rs = flat(r if shear_radius is None else shear_radius)
    nn, kk, cc1, cc2 = flat(n), flat(k), flat(c1), flat(c2)
    out = np.empty((3 if load_only else 8, size))
    x, w = _gauss(nodes)
    # Blocks of CHUNK samples keep the (samples x nodes) arrays in cache, and they live in one
    # workspace for the whole call (written in place): with fresh temporaries per block, 512
    # samples were fastest, with the workspace 2048 (numpy node loops: 10.7 ms per 10 000
    # samples, 8 nodes, against 12.9 ms before; compiled node loops: 2.1-2.4 ms).
    work = np.empty((_WORK_ARRAYS, min(CHUNK, size), 2 * x.size))
    for lo in range(0, size, CHUNK):
        sl = slice(lo, min(lo + CHUNK, size))
        out[:, sl] = _sums_flat(th1[sl], i[sl], th2[sl], rs[sl], nn[sl], kk[sl], cc1[sl],
                                cc2[sl], r, x, w, work, load_only)
    if load_only:
        s_cos, e_sin, es_sin = out
        return ContactSums(s_cos, None, e_sin, es_sin, None, None, None, None,  # type: ignore[arg-type]
                           rs=rs, n=nn, radius=r, width=b, shape=tuple(shape))
    return ContactSums(*out, rs=rs, n=nn, radius=r, width=b, shape=tuple(shape))


def forces_from_sums(sums: ContactSums, k_c: Any, k_phi: Any, c: Any, phi: Any,
                     shear_scale: Any = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(W, T, DP) from the contact sums and the soil's strength parameters (each broadcast to
    the sums' shape):
    W = r b M s_cos + r_s b f (c e_sin + M tan phi es_sin), DP = r_s b f (c e_cos +
    M tan phi es_cos) - r b M s_sin, T = r_s^2 b f (c e + M tan phi es), M = (k_c/b + k_phi)
    r^n the modulus, f the shear scale. T and DP are None for load-only sums."""
    shape, size = sums.shape, int(np.prod(sums.shape))

    def flat(a: Any) -> Any:
        # A value common to all samples stays a scalar: the same arithmetic without arrays of
        # the sample count (a diagnosis makes ~1 000 of these calls on 10 000 samples).
        v = np.asarray(a, dtype=np.float64)
        return float(v) if v.ndim == 0 else np.broadcast_to(v, shape).reshape(size)

    r, b, rs = sums.radius, sums.width, sums.rs
    n = sums.n
    M = (flat(k_c) / b + flat(k_phi)) * r ** (float(n[0]) if n.size and np.all(n == n[0]) else n)
    coh, mt = flat(c), M * np.tan(flat(phi))
    frs = flat(shear_scale) * rs * b
    W = r * b * M * sums.s_cos + frs * (coh * sums.e_sin + mt * sums.es_sin)
    if sums.s_sin is None:          # contact_sums(load_only=True)
        return W.reshape(shape), None, None  # type: ignore[return-value]
    DP = frs * (coh * sums.e_cos + mt * sums.es_cos) - r * b * M * sums.s_sin
    T = frs * rs * (coh * sums.e + mt * sums.es)
    return W.reshape(shape), T.reshape(shape), DP.reshape(shape)


_WORK_ARRAYS = 5


def _sums_flat(th1: np.ndarray, i: np.ndarray, th2: np.ndarray, rs: np.ndarray, n: np.ndarray,
               kk: np.ndarray, c1: np.ndarray, c2: np.ndarray, r: float,
               x: np.ndarray, w: np.ndarray, work: np.ndarray | None = None,
               load_only: bool = False) -> np.ndarray:
    """The eight contact sums of one block of samples; ``x``, ``w`` the quadrature on [0, 1]
    (symmetric: x[m-1-j] = 1 - x[j]), ``work`` room for _WORK_ARRAYS (block x 2m) arrays.
    ``load_only``: only the three the vertical force needs (s_cos, e_sin, es_sin).

    Rear nodes [theta2, theta_m] and front nodes [theta_m, theta1] share one (block, 2m) grid.
    The rear stress is the front's law at the mapped angle theta1 - x (theta1 - theta_m), which
    is the front node of the mirrored x: the stress shape is computed on the front half only.
    The node loops are compiled (kernels.py); the power and expm1 between them are numpy's,
    which are SIMD loops here (faster than the compiled scalar calls)."""
    from . import kernels

    m, s = x.size, th1.size
    if work is None or work.shape[1] < s:
        work = np.empty((_WORK_ARRAYS, s, 2 * m))
    sin_t, cos_t, wt, arg = (work[k, :s] for k in range(4))
    base = work[4].reshape(-1)[:s * m].reshape(s, m)
    kernels.node_geometry(th1, i, th2, rs, kk, c1, c2, r, x, w, sin_t, cos_t, wt, base, arg)
    # One exponent for all samples is the usual case, and a scalar power is ~3x faster.
    np.power(base, n[0] if np.all(n == n[0]) else n[:, None], out=base)
    np.expm1(arg, out=arg)
    out = np.empty((3 if load_only else 8, s))
    kernels.weighted_sums(sin_t, cos_t, wt, base, arg, load_only, out)
    return out


THETA1_MIN = 1e-5      # rad: below this the wheel is on rigid ground for every practical load
THETA1_MAX = 1.2       # rad: z = 0.64 r, far past where the model means anything


def solve_entry_angle(W: Any, slip: Any, soil: SoilLike, wheel: Wheel, c1: Any, c2: Any,
                      theta2: Any = 0.0, *, rtol: float = 1e-10, max_iter: int = 100,
                      **force_kw: Any) -> np.ndarray:
    """theta1 [rad] at which the vertical force balances the load ``W`` [N].

    Vectorised Illinois (bracketed false position) on ln theta1 vs ln W, which is close to
    linear (W ~ theta1^(n+1)), bracketed in [THETA1_MIN, THETA1_MAX]. Samples whose load the
    soil cannot carry within the bracket (or W <= 0) give NaN."""
    Wt = np.asarray(W, dtype=np.float64)
    shape = np.broadcast_shapes(np.shape(Wt), np.shape(slip), np.shape(c1), np.shape(c2),
                                np.shape(theta2))
    shape = shape if shape else (1,)
    size = int(np.prod(shape))
    p = soil_params(soil)
    pshape = np.broadcast_shapes(*(np.shape(p[k]) for k in SOIL_KEYS))
    shape = np.broadcast_shapes(shape, pshape) if pshape else shape
    size = int(np.prod(shape))

    def flat(a: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(a, dtype=np.float64), shape).reshape(size)

    Wf, i, cc1, cc2, th2 = flat(Wt), flat(slip), flat(c1), flat(c2), flat(theta2)
    pf = {k: flat(p[k]) for k in SOIL_KEYS}
    extra = {k: (flat(v) if k in ("shear_scale", "shear_radius") and v is not None else v)
             for k, v in force_kw.items()}

    def g(u: np.ndarray, idx: np.ndarray) -> np.ndarray:
        sub = {k: v[idx] for k, v in pf.items()}
        kw = {k: (v[idx] if isinstance(v, np.ndarray) and v.shape == (size,) else v)
              for k, v in extra.items()}
        w_model, _, _ = wheel_forces(np.exp(u), i[idx], sub, wheel, cc1[idx], cc2[idx], th2[idx], **kw)
        return np.log(np.maximum(w_model, 1e-300)) - np.log(Wf[idx])

    out = np.full(size, np.nan)
    ok = np.isfinite(Wf) & (Wf > 0)
    idx = np.nonzero(ok)[0]
    if idx.size == 0:
        return out.reshape(shape)
    a = np.full(idx.size, np.log(max(THETA1_MIN, 1e-12)))
    bnd = np.full(idx.size, np.log(THETA1_MAX))
    ga, gb = g(a, idx), g(bnd, idx)
    carry = (ga <= 0) & (gb >= 0)
    idx, a, bnd, ga, gb = idx[carry], a[carry], bnd[carry], ga[carry], gb[carry]
    side = np.zeros(idx.size, dtype=int)
    active = np.ones(idx.size, dtype=bool)
    u = (a + bnd) / 2
    for _ in range(max_iter):
        if not active.any():
            break
        k = np.nonzero(active)[0]
        denom = gb[k] - ga[k]
        uc = np.where(denom != 0, bnd[k] - gb[k] * (bnd[k] - a[k]) / np.where(denom != 0, denom, 1.0),
                      (a[k] + bnd[k]) / 2)
        gc = g(uc, idx[k])
        u[k] = uc
        done = (np.abs(gc) < rtol) | (np.abs(bnd[k] - a[k]) < 1e-14)
        # Illinois: halve the retained end's value when the same end is kept twice running.
        right = gc > 0
        kb = k[right]
        bnd[kb], gb[kb] = uc[right], gc[right]
        ga[kb] = np.where(side[kb] == 1, ga[kb] / 2, ga[kb])
        side[kb] = 1
        kl = k[~right]
        a[kl], ga[kl] = uc[~right], gc[~right]
        gb[kl] = np.where(side[kl] == -1, gb[kl] / 2, gb[kl])
        side[kl] = -1
        active[k[done]] = False
    out[idx] = np.exp(u)
    return out.reshape(shape)


@dataclass(frozen=True)
class WheelState:
    theta1: np.ndarray        # rad
    sinkage: np.ndarray       # m, z = r (1 - cos theta1)
    torque: np.ndarray        # N*m
    drawbar_pull: np.ndarray  # N
    normal_load: np.ndarray   # N (the balanced W)

    def to_dict(self) -> dict[str, Any]:
        return {k: np.asarray(getattr(self, k)).tolist() for k in
                ("theta1", "sinkage", "torque", "drawbar_pull", "normal_load")}


def forward(W: Any, slip: Any, soil: SoilLike, wheel: Wheel, c1: Any, c2: Any,
            theta2: Any = 0.0, **force_kw: Any) -> WheelState:
    """Given load W [N] and slip i: theta1 from the W balance, then sinkage, T and DP."""
    th1 = solve_entry_angle(W, slip, soil, wheel, c1, c2, theta2, **force_kw)
    Wm, T, DP = wheel_forces(np.where(np.isfinite(th1), th1, 0.1), slip, soil, wheel, c1, c2,
                             theta2, **force_kw)
    bad = ~np.isfinite(th1)
    T, DP, Wm = (np.where(bad, np.nan, a) for a in (T, DP, Wm))
    z = wheel.radius * (1.0 - np.cos(th1))
    return WheelState(theta1=th1, sinkage=z, torque=T, drawbar_pull=DP, normal_load=Wm)


def sinkage_to_theta1(z: Any, radius: float) -> np.ndarray:
    """theta1 = acos(1 - z/r); NaN where z is outside (0, r]."""
    zz = np.asarray(z, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        out = np.arccos(1.0 - zz / radius)
    return np.where((zz > 0) & (zz <= radius), out, np.nan)
