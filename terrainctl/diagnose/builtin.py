"""Built-in effects, written against the same protocol a user's effects file uses.

Soil terms call the Wong–Reece model and the effect equations of terramechanics/ with the base
model's current parameters (``base.params``), so an effect is the physics change itself, not a
curve shaped like it. Drawbar and MCR terms are small closed forms in the logged variables.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .effects import Base, Effect

V_REF_SHEAR = 0.01      # m/s, reference slip velocity of the rate-dependent shear law
THETA0 = 25.0           # degC, reference temperature of the torque constant
V_REF_MCR = 0.2         # m/s, reference linear speed of the MCR speed effect


def _col(data: pd.DataFrame, name: str) -> np.ndarray:
    return data[name].to_numpy(float)


def _soil_forces(base: Base, data: pd.DataFrame, **kw) -> dict[str, np.ndarray]:
    from .adapters import soil_forces
    out = soil_forces(base.context, base.params, data, **kw)
    return {k: v for k, v in out.items() if k in base}


# ------------------------------------------------------------------------------ soil

def _soil_bulldozing(p: dict, data: pd.DataFrame, base: Base):
    from ..terramechanics.effects import bulldozing_resistance_simple
    ctx = base.context
    rb = bulldozing_resistance_simple(_col(data, "z"), base.params["c"], base.params["phi"],
                                      ctx.get("gamma", 15000.0), ctx["wheel"].width)
    return {"DP": -p["scale"] * rb}


def _with_plain_delta(base: Base, data: pd.DataFrame, **kw) -> dict[str, np.ndarray]:
    new = _soil_forces(base, data, **kw)
    return {k: new[k] - base.plain[k] for k in new}


def _soil_slip_sinkage(p: dict, data: pd.DataFrame, base: Base):
    # The W balance gives the static sinkage z0 the stresses act over; the wheel digs in
    # further with slip: logged z = z0 (1 + S i)/(1 - b i). b = 0 is the linear law
    # (terramechanics.effects.slip_sinkage_linear), S = 1, b = 0.5 Lyasko's.
    i = _col(data, "slip")
    factor = (1.0 + p["S"] * i) / (1.0 - p["b"] * i)
    return {"z": base["z"] * (factor - 1.0)}


def _soil_grouser(p: dict, data: pd.DataFrame, base: Base):
    from ..terramechanics.effects import grouser_shear_radius
    r = base.context["wheel"].radius
    return _with_plain_delta(base, data, shear_radius=grouser_shear_radius(r, p["height"], 0.5))


def _soil_rate_shear(p: dict, data: pd.DataFrame, base: Base):
    from ..terramechanics.effects import rate_shear_factor
    f = rate_shear_factor(_col(data, "slip_velocity"), p["beta"], V_REF_SHEAR)
    return _with_plain_delta(base, data, shear_scale=f)


def _soil_temperature(p: dict, data: pd.DataFrame, base: Base):
    # Torque from current through a nominal K_t reads T K_t0 / K_t(Theta) (terramechanics
    # torque_constant): a factor on the T the model must match.
    from ..terramechanics.effects import torque_constant
    kt = torque_constant(_col(data, "motor_temperature"), 1.0, p["alpha"], THETA0)
    return {"T": 1.0 / kt}


def _soil_dynamics(p: dict, data: pd.DataFrame, base: Base):
    out = {"T": p["inertia"] * _col(data, "domega_dt") + p["viscous"] * _col(data, "omega")}
    if "DP" in base:
        out["DP"] = -p["mass"] * _col(data, "dV_dt")
    return out


def _drawbar_bulldozing(p: dict, data: pd.DataFrame, base: Base):
    from ..terramechanics.effects import bulldozing_resistance_simple
    ref = base.context["reference_soil"]
    rb = bulldozing_resistance_simple(_col(data, "z_smooth"), ref.c, ref.phi, ref.gamma,
                                      base.context["wheel"].width)
    return -p["scale"] * rb


def _drawbar_term(fn):
    """A drawbar term in the residual scale of the orthogonal-distance fit (drawbar_eiv): the
    engine's residual is sqrt(V(K_ref)/V(K)) (DP - DP_form - term), the scale on both."""
    def term(p: dict, data: pd.DataFrame, base: Base):
        out = fn(p, data, base)
        if "noise_sd" in base.context:
            from .drawbar_eiv import scale
            out = out * scale(base.params, data, base.context)
        return out
    return term


def soil_effects() -> list[Effect]:
    common = ("soil",)
    return [
        Effect("bulldozing", common,
               "soil pushed ahead of the wheel resists motion (Bekker); lowers DP, grows with z, z^2",
               "DP = DP_WR - s b (0.667 z c K_c + 0.5 z^2 gamma K_gamma)",
               {"scale": (0.0, 0.0, 5.0, "-")}, _soil_bulldozing, "add", ("z",), ("DP",),
               scales={"scale": 0.1}),
        Effect("slip-sinkage", common,
               "the wheel digs in with slip: logged z exceeds the static sinkage the stresses act on",
               "z = z0 (1 + S i)/(1 - b i) (S = 1, b = 0.5: Lyasko); z0, T, DP from the W balance",
               {"S": (0.0, -0.5, 5.0, "-"), "b": (0.0, 0.0, 0.9, "-")}, _soil_slip_sinkage, "add",
               ("slip",), ("z",), scales={"S": 0.5, "b": 0.2}),
        Effect("grouser", common,
               "grousers shear the soil at their tips: effective shear radius r_s = r + 0.5 h",
               "j = r_s (theta1 - th) - r (1 - i)(sin theta1 - sin th); T = r_s^2 b int tau",
               {"height": (0.0, 0.0, 0.05, "m")}, _soil_grouser, "add", ("theta1", "slip"),
               ("z", "T", "DP"), scales={"height": 0.005}),
        Effect("rate-shear", common,
               "shear strength rises with slip velocity v_s = r w i",
               "tau = (c + sigma tan phi)(1 - exp(-j/k)) (1 + beta ln(v_s/0.01 m/s))",
               {"beta": (0.0, -0.3, 0.3, "-")}, _soil_rate_shear, "add", ("slip_velocity",),
               ("z", "T", "DP"), scales={"beta": 0.03}),
        Effect("temperature-torque", common,
               "torque derived from motor current drifts with motor temperature (K_t falls when hot)",
               "T_logged = T_WR / (1 + alpha (Theta - 25 degC))",
               {"alpha": (0.0, -0.01, 0.01, "1/K")}, _soil_temperature, "multiply",
               ("motor_temperature",), ("T",), scales={"alpha": 0.001}),
        Effect("dynamics", common,
               "wheel and carriage inertia: the shaft torque leads the terrain torque while "
               "the wheel accelerates; carriage acceleration takes DP",
               "T = T_WR + J dw/dt + B w;  DP = DP_WR - m dV/dt",
               {"inertia": (0.0, 0.0, 2.0, "kg*m^2"), "viscous": (0.0, 0.0, 2.0, "N*m*s"),
                "mass": (0.0, 0.0, 500.0, "kg")}, _soil_dynamics, "add",
               ("domega_dt", "omega", "dV_dt"), ("T", "DP"),
               scales={"inertia": 0.02, "viscous": 0.02, "mass": 5.0}),
    ]


def _db_slip_sinkage(p: dict, d: pd.DataFrame, b: Base):
    return p["a"] * _col(d, "W") * _col(d, "slip") * _col(d, "theta1_smooth")


def _db_grouser(p: dict, d: pd.DataFrame, b: Base):
    return p["a"] * _col(d, "W") * np.exp(-_col(d, "slip") / 0.1)


def _db_rate_shear(p: dict, d: pd.DataFrame, b: Base):
    return p["a"] * _col(d, "W") * np.log(np.maximum(_col(d, "slip_velocity"), 1e-6) / V_REF_SHEAR)


def _db_temperature(p: dict, d: pd.DataFrame, b: Base):
    return p["a"] * (_col(d, "motor_temperature") - THETA0) * _col(d, "T") / b.context["wheel"].radius


def _db_dynamics(p: dict, d: pd.DataFrame, b: Base):
    return -p["inertia"] * _col(d, "domega_dt") / b.context["wheel"].radius - p["mass"] * _col(d, "dV_dt")


def drawbar_effects() -> list[Effect]:
    m = ("drawbar",)
    return [
        Effect("bulldozing", m,
               "soil pushed ahead of the wheel (Bekker, reference soil's c, phi)",
               "DP = DP_form - s b (0.667 z c K_c + 0.5 z^2 gamma K_gamma)",
               {"scale": (0.0, 0.0, 5.0, "-")}, _drawbar_term(_drawbar_bulldozing), "add", ("z_smooth",),
               scales={"scale": 0.1}),
        Effect("slip-sinkage", m, "sinkage grows with slip: DP error ~ W i theta1",
               "DP = DP_form + a W i theta1", {"a": (0.0, -5.0, 5.0, "-")},
               _drawbar_term(_db_slip_sinkage), "add", ("W", "slip", "theta1_smooth"), scales={"a": 0.1}),
        Effect("grouser", m, "grouser thrust at low slip: DP gain decaying with slip",
               "DP = DP_form + a W exp(-i/0.1)", {"a": (0.0, -2.0, 2.0, "-")},
               _drawbar_term(_db_grouser), "add", ("W", "slip"), scales={"a": 0.05}),
        Effect("rate-shear", m, "shear strength rising with slip velocity",
               "DP = DP_form + a W ln(v_s/0.01 m/s)", {"a": (0.0, -1.0, 1.0, "-")},
               _drawbar_term(_db_rate_shear), "add", ("W", "slip_velocity"), scales={"a": 0.02}),
        Effect("temperature-torque", m, "torque from current drifts with motor temperature",
               "DP = DP_form + a (Theta - 25 degC) T/r", {"a": (0.0, -0.05, 0.05, "1/K")},
               _drawbar_term(_db_temperature), "add", ("motor_temperature", "T"),
               scales={"a": 0.001}),
        Effect("dynamics", m, "wheel and carriage inertia",
               "DP = DP_form - (J/r) dw/dt - m dV/dt",
               {"inertia": (0.0, 0.0, 2.0, "kg*m^2"), "mass": (0.0, 0.0, 500.0, "kg")},
               _drawbar_term(_db_dynamics), "add", ("domega_dt", "dV_dt"),
               scales={"inertia": 0.02, "mass": 5.0}),
    ]


def _mcr_speed(p: dict, data: pd.DataFrame, base: Base):
    # Slower driving needs more torque to turn (Ojeda et al. Fig 5): the saturating part scales
    # as (v_ref / v)^a; i0 (rolling) does not.
    v = np.maximum(np.abs(_col(data, "speed")), 0.02)
    shear = base.plain["current"] - base.params["i0"]
    v_ref = float(base.context.get("speed_ref", V_REF_MCR))
    return shear * ((v_ref / v) ** p["a"] - 1.0)


def mcr_effects() -> list[Effect]:
    m = ("mcr",)
    return [
        Effect("speed-dependence", m,
               "turning at lower linear speed needs more torque (Ojeda et al. Fig 5)",
               "I = i0 + I_max (v_ref/v)^a (1 - exp(-|w|/K_w)), v = max(|speed|, 0.02 m/s), v_ref = "
               "the samples' geometric-mean v (so I_max is the curve at the typical speed)",
               {"a": (0.0, -1.0, 2.0, "-")}, _mcr_speed, "add", ("speed",),
               scales={"a": 0.1}),
        Effect("viscous", m, "a viscous (rate-proportional) torque on top of the saturating shear",
               "I = I_MCR + b |w|",
               {"b": (0.0, -20.0, 20.0, "A*s/rad")},
               lambda p, d, base: p["b"] * np.abs(_col(d, "omega")), "add", ("omega",),
               scales={"b": 0.5}),
        Effect("temperature-torque", m,
               "a hot motor needs more current for the same torque (K_t falls with temperature)",
               "I = I_MCR / (1 + alpha (Theta - 25 degC))",
               {"alpha": (0.0, -0.01, 0.01, "1/K")},
               lambda p, d, base: 1.0 / (1.0 + p["alpha"] * (_col(d, "motor_temperature") - THETA0)),
               "multiply", ("motor_temperature",), scales={"alpha": 0.001}),
    ]


def builtin_effects() -> list[Effect]:
    return soil_effects() + drawbar_effects() + mcr_effects()
