"""Truth equations of physical effects the simplified wheel models leave out (methods.md 2.5).

Pure functions of arrays and parameters (SI). The testbed simulator switches them on; the
``diagnose`` command uses them as candidate terms. Each docstring gives the equation, the signal
it distorts and the direction.

Not here on purpose: the compaction resistance R_c = b (k_c/b + k_phi) z^(n+1)/(n+1). It is
already the sigma sin(theta) part of the Wong–Reece DP integral and must not be added twice.
"""

from __future__ import annotations

from typing import Any

import numpy as np

ArrayLike = Any

# ---------------------------------------------------------------------------------- bulldozing


def bearing_capacity_factors(phi: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N_c, N_q, N_gamma) for friction angle phi [rad].

    N_q = exp(pi tan phi) tan^2(pi/4 + phi/2) (Prandtl–Reissner), N_c = (N_q - 1) cot phi
    (-> 5.14 as phi -> 0), N_gamma = 2 (N_q + 1) tan phi (Vesic)."""
    phi = np.asarray(phi, dtype=np.float64)
    tphi = np.tan(phi)
    nq = np.exp(np.pi * tphi) * np.tan(np.pi / 4 + phi / 2) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        nc = np.where(tphi > 1e-9, (nq - 1.0) / np.where(tphi > 1e-9, tphi, 1.0), np.pi + 2.0)
    ng = 2.0 * (nq + 1.0) * tphi
    return nc, nq, ng


def bulldozing_coefficients(phi: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Bekker's K_c = (N_c - tan phi) cos^2 phi and K_gamma = (2 N_gamma / tan phi + 1) cos^2 phi."""
    phi = np.asarray(phi, dtype=np.float64)
    nc, _, ng = bearing_capacity_factors(phi)
    tphi = np.maximum(np.tan(phi), 1e-9)
    cos2 = np.cos(phi) ** 2
    return (nc - np.tan(phi)) * cos2, (2.0 * ng / tphi + 1.0) * cos2


def bulldozing_resistance(z: ArrayLike, c: ArrayLike, phi: ArrayLike, gamma: ArrayLike,
                          radius: float, width: float) -> np.ndarray:
    """Bekker's bulldozing resistance R_b [N] of the soil pushed ahead of a wheel at sinkage z.

    R_b = b sin(a + phi) / (2 sin a cos phi) (2 z c K_c + gamma z^2 K_gamma)
          + (l0^3 gamma / 3)(pi/2 - phi) + c l0^2 [1 + tan(pi/4 + phi/2)],
    a = acos(1 - 2 z / D), D = 2 r, l0 = z tan^2(pi/4 - phi/2).
    (Bekker has cos phi in the first denominator; a circulating code version has cos a.)
    Lowers DP; grows with z and z^2."""
    z = np.maximum(np.asarray(z, dtype=np.float64), 0.0)
    phi = np.asarray(phi, dtype=np.float64)
    kc, kg = bulldozing_coefficients(phi)
    a = np.arccos(np.clip(1.0 - 2.0 * z / (2.0 * radius), -1.0, 1.0))
    sin_a = np.maximum(np.sin(a), 1e-12)
    l0 = z * np.tan(np.pi / 4 - phi / 2) ** 2
    front = width * np.sin(a + phi) / (2.0 * sin_a * np.cos(phi)) * (2 * z * c * kc + gamma * z ** 2 * kg)
    wedge = (l0 ** 3 * gamma / 3.0) * (np.pi / 2 - phi) + c * l0 ** 2 * (1.0 + np.tan(np.pi / 4 + phi / 2))
    return np.where(z > 0, front + wedge, 0.0)


def bulldozing_resistance_simple(z: ArrayLike, c: ArrayLike, phi: ArrayLike, gamma: ArrayLike,
                                 width: float) -> np.ndarray:
    """Simplified bulldozing resistance: R_b = b (0.667 z c K_c + 0.5 z^2 gamma K_gamma) [N]."""
    z = np.maximum(np.asarray(z, dtype=np.float64), 0.0)
    kc, kg = bulldozing_coefficients(phi)
    return width * (0.667 * z * c * kc + 0.5 * z ** 2 * gamma * kg)


# ------------------------------------------------------------------------------ slip-sinkage


def slip_sinkage_lyasko(z0: ArrayLike, slip: ArrayLike) -> np.ndarray:
    """Lyasko's slip-sinkage: z = z0 (1 + i) / (1 - 0.5 i). Raises z with slip (z0: static sinkage)."""
    i = np.asarray(slip, dtype=np.float64)
    return np.asarray(z0, dtype=np.float64) * (1.0 + i) / (1.0 - 0.5 * i)


def slip_sinkage_linear(z0: ArrayLike, slip: ArrayLike, S: float) -> np.ndarray:
    """Linear slip-sinkage: z = z0 (1 + S i)."""
    return np.asarray(z0, dtype=np.float64) * (1.0 + S * np.asarray(slip, dtype=np.float64))


# ---------------------------------------------------------------------------------- grousers


def grouser_shear_radius(radius: float, height: float, lam: float = 0.5) -> float:
    """Effective shear radius r_s = r + lambda h (lambda ~ 0.5): the soil shears at the grouser
    tips. Used as ``shear_radius`` in wong_reece: raises T and the thrust for the same sinkage."""
    return float(radius + lam * height)


def grouser_ripple(wheel_angle: ArrayLike, count: int, amplitude: float,
                   phase: float = 0.0) -> np.ndarray:
    """Torque ripple factor 1 + a sin(N psi + phase), psi the wheel angle [rad]: frequency
    N w / (2 pi) [Hz] at wheel speed w."""
    return 1.0 + amplitude * np.sin(count * np.asarray(wheel_angle, dtype=np.float64) + phase)


# ---------------------------------------------------------------------------- rate dependence


def rate_shear_factor(slip_velocity: ArrayLike, beta: float, v_ref: float = 0.01,
                      floor: float = 0.1) -> np.ndarray:
    """Shear strength factor 1 + beta ln(v_s / v_ref), v_s = r w i [m/s]; floored at ``floor``
    (and v_s at 1e-6 m/s) so stress stays positive. Multiplies tau (``shear_scale``)."""
    vs = np.maximum(np.asarray(slip_velocity, dtype=np.float64), 1e-6)
    return np.maximum(1.0 + beta * np.log(vs / v_ref), floor)


def slip_velocity(radius: float, omega: ArrayLike, slip: ArrayLike) -> np.ndarray:
    """v_s = r w i [m/s]."""
    return radius * np.asarray(omega, dtype=np.float64) * np.asarray(slip, dtype=np.float64)


# -------------------------------------------------------------------- motor temperature/torque


def torque_constant(temperature: ArrayLike, kt0: float, alpha: float = -0.0011,
                    theta0: float = 25.0) -> np.ndarray:
    """K_t = K_t0 [1 + alpha (Theta - Theta0)]; alpha ~ -0.1 to -0.12 %/K (NdFeB), -0.2 %/K
    (ferrite). A hot motor needs more current for the same torque."""
    return kt0 * (1.0 + alpha * (np.asarray(temperature, dtype=np.float64) - theta0))


def motor_current(torque: ArrayLike, temperature: ArrayLike, kt0: float, i0: float = 0.0,
                  alpha: float = -0.0011, theta0: float = 25.0, eta_ng: float = 1.0) -> np.ndarray:
    """Inverse of T = eta N_g K_t(Theta)(I - I0): I = T / (eta N_g K_t(Theta)) + I0 [A]."""
    return np.asarray(torque, dtype=np.float64) / (eta_ng * torque_constant(temperature, kt0, alpha, theta0)) + i0


def motor_temperature(t: ArrayLike, current: ArrayLike, r_winding: float = 1.0,
                      r_thermal: float = 3.0, c_thermal: float = 60.0, ambient: float = 25.0,
                      alpha_r: float = 0.0039, theta0: float = 25.0,
                      start: float | None = None) -> np.ndarray:
    """Lumped thermal model: C dTheta/dt = R_w(Theta) I^2 - (Theta - Theta_amb)/R_th, with
    R_w = R_0 [1 + 0.39 %/K (Theta - Theta0)] (copper). Forward Euler on the sample times."""
    t = np.asarray(t, dtype=np.float64)
    i2 = np.asarray(current, dtype=np.float64) ** 2
    out = np.empty_like(t)
    th = ambient if start is None else start
    for k in range(t.size):
        out[k] = th
        if k + 1 < t.size:
            dt = t[k + 1] - t[k]
            heat = r_winding * (1.0 + alpha_r * (th - theta0)) * i2[k]
            th = th + dt * (heat - (th - ambient) / r_thermal) / c_thermal
    return out


# ----------------------------------------------------------------------------------- dynamics


def wheel_dynamics_torque(terrain_torque: ArrayLike, t: ArrayLike, omega: ArrayLike,
                          inertia: float, viscous: float = 0.0) -> np.ndarray:
    """Drive torque T_motor = T_terrain + J dw/dt + B w [N*m] (J_w dw/dt = T_motor - T_terrain - B w).
    A torque measured at the motor (or from current) then leads the terrain torque while the
    wheel accelerates."""
    t = np.asarray(t, dtype=np.float64)
    w = np.asarray(omega, dtype=np.float64)
    dwdt = np.gradient(w, t) if t.size > 1 else np.zeros_like(w)
    return np.asarray(terrain_torque, dtype=np.float64) + inertia * dwdt + viscous * w


EFFECT_NAMES = ("bulldozing", "slip-sinkage", "grouser", "temperature-torque", "rate-shear",
                "dynamics")

__all__ = ["bearing_capacity_factors", "bulldozing_coefficients", "bulldozing_resistance",
           "bulldozing_resistance_simple", "slip_sinkage_lyasko", "slip_sinkage_linear",
           "grouser_shear_radius", "grouser_ripple", "rate_shear_factor", "slip_velocity",
           "torque_constant", "motor_current", "motor_temperature", "wheel_dynamics_torque",
           "EFFECT_NAMES"]
