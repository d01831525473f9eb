"""Model adapters: soil (Wong–Reece wheel), drawbar (the DP prediction forms), mcr (MCR curve).

Each adapter turns loaded runs into a sample table (``Dataset``) and predicts its outputs from
named, bounded parameters. The physics is imported from terramechanics/ and mcr/, never copied.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import pandas as pd

from ..errors import NotEnoughDataError, UsageError
from ..log import Log
from .model import Dataset, ModelAdapter, Param, make_dataset

TESTBED_COLUMNS = {
    "t": "time (s)", "run": "run label", "W": "normal load (N)", "T": "wheel torque (N*m)",
    "DP": "drawbar pull (N, when logged)", "z": "sinkage (m)", "theta1": "entry angle (rad)",
    "slip": "slip i = 1 - V/(r w)", "omega": "wheel angular speed (rad/s)",
    "V": "carriage speed (m/s)", "slip_velocity": "r w i (m/s)",
    "domega_dt": "wheel angular acceleration (rad/s^2)", "dV_dt": "carriage acceleration (m/s^2)",
    "dz_dt": "sinkage rate (m/s)", "wheel_angle": "integrated wheel angle (rad)",
    "time_in_run": "time since the run's first sample (s)",
    "motor_temperature": "motor temperature (degC, when logged)",
    "battery_voltage": "battery voltage (V, when logged)",
}


def _per_run_gradient(v: np.ndarray, t: np.ndarray, runs: np.ndarray) -> np.ndarray:
    out = np.zeros_like(v, dtype=float)
    for lab in pd.unique(runs):
        m = runs == lab
        if m.sum() > 2:
            out[m] = np.gradient(v[m], t[m])
    return out


def _per_run_integral(v: np.ndarray, t: np.ndarray, runs: np.ndarray) -> np.ndarray:
    out = np.zeros_like(v, dtype=float)
    for lab in pd.unique(runs):
        m = np.nonzero(runs == lab)[0]
        if m.size > 1:
            dt = np.diff(t[m])
            out[m[1:]] = np.cumsum(0.5 * (v[m][1:] + v[m][:-1]) * dt)
    return out


def _reference_soil(logs: Sequence[Log], soil: Any) -> Any:
    from ..terramechanics.soils import SOILS, Soil, get_soil
    if soil is not None:
        return get_soil(soil)
    for log in logs:
        truth = log.meta.get("truth") or {}
        s = truth.get("soil")
        if isinstance(s, dict) and all(k in s for k in ("n", "k_c", "k_phi")):
            return Soil.from_dict(s)
        if isinstance(s, str):
            try:
                return get_soil(s)
            except UsageError:
                pass
    return SOILS["dry_sand"]


def testbed_frame(logs: Sequence[Log], wheel_radius: float | None = None,
                  wheel_width: float | None = None, **kw: Any) -> tuple[pd.DataFrame, Any, list[str]]:
    from ..terramechanics.samples import testbed_samples
    parts, notes, wheel = [], [], None
    extra = [c for c in ("battery_voltage",)]
    for k, log in enumerate(logs):
        s = testbed_samples(log, wheel_radius, wheel_width, min_samples=1, **kw)
        if wheel is None:
            wheel = s.wheel
        elif not (np.isclose(wheel.radius, s.wheel.radius) and np.isclose(wheel.width, s.wheel.width)):
            raise UsageError("logs use different wheels; diagnose them separately")
        run = np.array([f"{log.label}" if len(logs) > 1 and str(r) == log.label else str(r)
                        for r in s.run], dtype=object)
        d = {"t": s.t, "run": run, "W": s.W, "T": s.T, "z": s.z, "theta1": s.theta1,
             "slip": s.slip, "omega": s.omega, "V": s.V}
        if s.dp is not None:
            d["DP"] = s.dp
        if s.temperature is not None:
            d["motor_temperature"] = s.temperature
        for name in extra:
            if log.has(name):
                from ..log import resample
                d[name] = resample(log[name], s.t)
        if s.n_dropped:
            notes.append(f"{log.label}: {s.n_dropped} of {s.n_total} samples dropped {s.dropped}")
        parts.append(pd.DataFrame(d))
    frame = pd.concat(parts, ignore_index=True)
    cols = set.intersection(*(set(p.columns) for p in parts))
    frame = frame[[c for c in frame.columns if c in cols]]
    frame = frame.dropna().reset_index(drop=True)
    if len(frame) < 20:
        raise NotEnoughDataError(f"only {len(frame)} valid testbed samples (need >= 20)")
    t, runs = frame["t"].to_numpy(float), frame["run"].to_numpy()
    frame["slip_velocity"] = wheel.radius * frame["omega"] * frame["slip"]
    frame["domega_dt"] = _per_run_gradient(frame["omega"].to_numpy(float), t, runs)
    frame["dV_dt"] = _per_run_gradient(frame["V"].to_numpy(float), t, runs)
    frame["dz_dt"] = _per_run_gradient(frame["z"].to_numpy(float), t, runs)
    frame["wheel_angle"] = _per_run_integral(frame["omega"].to_numpy(float), t, runs)
    t0 = frame.groupby("run", sort=False)["t"].transform("min").to_numpy(float)
    frame["time_in_run"] = t - t0
    return frame, wheel, notes


class _ContactCache:
    """The last few Wong–Reece contact sums (wong_reece.ContactSums), by their exact inputs.

    The sums hold all of the quadrature; c, phi, K and the shear scale only recombine them. So a
    finite-difference column of c, phi or K, of an effect added to the forces (bulldozing,
    dynamics, temperature-torque) or of the shear scale (rate-shear), and the plain forces an
    effect is compared against, cost a recombination instead of a quadrature."""

    def __init__(self, budget_bytes: float = 64e6, max_entries: int = 8) -> None:
        self.budget = budget_bytes
        self.max_entries = max_entries
        self.entries: list[tuple[tuple, tuple[np.ndarray, ...], Any]] = []

    def get(self, wheel: Any, theta1: np.ndarray, slip: np.ndarray, c1: float, c2: float,
            n: float, k: float, shear_radius: Any, nodes: int) -> Any:
        from ..terramechanics.wong_reece import contact_sums
        rs = None if shear_radius is None else np.asarray(shear_radius, dtype=np.float64)
        arrays = (np.asarray(theta1, dtype=np.float64), np.asarray(slip, dtype=np.float64)) \
            + ((rs,) if rs is not None and rs.ndim else ())
        key = (float(wheel.radius), float(wheel.width), float(c1), float(c2), float(n), float(k),
               int(nodes), None if rs is None or rs.ndim else float(rs), len(arrays))
        for pos, (k0, a0, sums) in enumerate(self.entries):
            if k0 == key and all(np.array_equal(a, b) for a, b in zip(a0, arrays)):
                self.entries.insert(0, self.entries.pop(pos))
                return sums
        sums = contact_sums(arrays[0], arrays[1], wheel, c1, c2, n, k, shear_radius=shear_radius,
                            nodes=nodes)
        # ~12 float arrays per entry: keep within the memory budget on large datasets.
        keep = int(max(1, min(self.max_entries, self.budget // (96 * max(arrays[0].size, 1)))))
        self.entries = [(key, tuple(a.copy() for a in arrays), sums)] + self.entries[:keep - 1]
        return sums


_CONTACT = _ContactCache()


def soil_forces(context: dict[str, Any], theta: dict[str, float], data: pd.DataFrame,
                theta1: Any = None, *, shear_scale: Any = 1.0,
                shear_radius: Any = None) -> dict[str, np.ndarray]:
    """W, T, DP of the Wong–Reece wheel for the soil adapter's parameters theta (K, c, phi, k,
    c1, c2; n from the context) at the logged sinkage, or at entry angle theta1 when given."""
    from ..terramechanics.wong_reece import forces_from_sums
    th1 = data["theta1"].to_numpy(float) if theta1 is None else theta1
    sums = _CONTACT.get(context["wheel"], th1, data["slip"].to_numpy(float), theta["c1"],
                        theta["c2"], context["n"], theta["k"], shear_radius,
                        context.get("nodes", SoilAdapter.nodes))
    W, T, DP = forces_from_sums(sums, 0.0, theta["K"], theta["c"], theta["phi"], shear_scale)
    return {"W": W, "T": T, "DP": DP}


class SoilAdapter(ModelAdapter):
    """Wong–Reece rigid wheel fitted jointly to W, T and DP (measured sinkage gives theta1).

    Free: c, phi, k (shear), K = k_c/b + k_phi (pressure modulus), c1, c2 (theta_m). n is fixed
    from the reference soil: with one wheel width the pressure terms trade off against each
    other. c1, c2 are free because the textbook 0.43/0.32 moves phi by ~8 deg when wrong, and DP
    is fitted because W and T alone leave c1, c2 poorly identified (docs/diagnose.md)."""

    name = "soil"
    description = "Wong–Reece rigid wheel on deformable soil, fitted to W, T and DP"
    not_features = ("W", "T", "DP", "motor_current", "normal_load", "wheel_torque", "drawbar_pull")
    columns_doc = TESTBED_COLUMNS
    nodes = 8   # Gauss-Legendre nodes per side: < 1 mN from the 24-node truth at 10x the speed

    def __init__(self, soil: Any = None, wheel_radius: float | None = None,
                 wheel_width: float | None = None, **sample_kw: Any) -> None:
        self.soil_option = soil
        self.wheel_radius = wheel_radius
        self.wheel_width = wheel_width
        self.sample_kw = sample_kw
        self.context = {}
        self.params = ()

    def dataset(self, logs: Sequence[Log]) -> Dataset:
        frame, wheel, notes = testbed_frame(logs, self.wheel_radius, self.wheel_width, **self.sample_kw)
        ref = _reference_soil(logs, self.soil_option)
        self.context = {"wheel": wheel, "n": float(ref.n), "gamma": float(ref.gamma),
                        "reference_soil": ref.name, "nodes": self.nodes}
        K0 = ref.k_c / wheel.width + ref.k_phi
        self.params = (
            Param("c", min(max(ref.c, 200.0), 2e4), 0.0, 1e5, "Pa", 1e3),
            Param("phi", min(max(ref.phi, 0.2), 0.8), 0.02, 1.0, "rad", 0.1),
            Param("k", min(max(ref.k, 0.005), 0.1), 1e-3, 0.3, "m", 0.01),
            Param("K", K0, K0 / 20.0, K0 * 20.0, "N/m^(n+2)", K0),
            Param("c1", 0.35, 0.05, 0.7, "-", 0.1),
            Param("c2", 0.2, 0.0, 0.7, "-", 0.1),
        )
        has_dp = "DP" in frame.columns
        outputs = ("W", "T", "DP") if has_dp else ("W", "T")
        primary = "DP" if has_dp else "T"
        if not has_dp:
            notes.append("no drawbar_pull channel: fitted to W and T, primary output T "
                         "(c1, c2 are then poorly identified)")
        self.outputs, self.primary = outputs, primary
        return make_dataset(frame, outputs, primary, notes=notes)

    def forces(self, theta: dict[str, float], data: pd.DataFrame, theta1: Any = None,
               **kw: Any) -> dict[str, np.ndarray]:
        out = soil_forces(self.context, theta, data, theta1, **kw)
        return {k: v for k, v in out.items() if k in self.outputs}

    def predict(self, theta: dict[str, float], data: pd.DataFrame) -> dict[str, np.ndarray]:
        return self.forces(theta, data)


DRAWBAR_CAVEAT = ("drawbar form: calibrated K1..K3 absorb much of what is missing (bulldozing "
                  "almost entirely), and its residual is mostly the form's own approximation of the "
                  "wheel mechanics, so accepted terms may be proxies for that; diagnose --model soil "
                  "to name physics")


class DrawbarAdapter(ModelAdapter):
    """DP/W = K1 T/(r W) - K2 theta1/2 + K3 (methods.md 2.3), K1..K3 calibrated.

    Theory gives K1 = K2 = 1, K3 = 0; the calibrated constants absorb much of what is missing
    (bulldozing in particular), so a diagnosis of this model can find little: it is a
    prediction tool. The soil model is the one to diagnose for physics."""

    name = "drawbar"
    description = "calibrated drawbar form DP/W = K1 T/(rW) - K2 theta1/2 + K3"
    outputs = ("DP",)
    primary = "DP"
    not_features = ("DP", "T", "W", "motor_current", "normal_load", "wheel_torque", "drawbar_pull")
    columns_doc = TESTBED_COLUMNS
    params = (Param("K1", 1.0, 0.0, 5.0, "-", 1.0), Param("K2", 1.0, -5.0, 5.0, "-", 1.0),
              Param("K3", 0.0, -2.0, 2.0, "-", 0.1))

    def __init__(self, soil: Any = None, wheel_radius: float | None = None,
                 wheel_width: float | None = None, **sample_kw: Any) -> None:
        self.soil_option = soil
        self.wheel_radius = wheel_radius
        self.wheel_width = wheel_width
        self.sample_kw = sample_kw
        self.context = {}

    def dataset(self, logs: Sequence[Log]) -> Dataset:
        frame, wheel, notes = testbed_frame(logs, self.wheel_radius, self.wheel_width, **self.sample_kw)
        if "DP" not in frame.columns:
            raise NotEnoughDataError("drawbar model diagnosis needs a logged drawbar_pull channel")
        ref = _reference_soil(logs, self.soil_option)
        self.context = {"wheel": wheel, "reference_soil": ref}
        notes.append(DRAWBAR_CAVEAT)
        return make_dataset(frame, self.outputs, self.primary, notes=notes)

    def predict(self, theta: dict[str, float], data: pd.DataFrame) -> dict[str, np.ndarray]:
        r = self.context["wheel"].radius
        W = data["W"].to_numpy(float)
        ratio = theta["K1"] * data["T"].to_numpy(float) / (r * W) \
            - theta["K2"] * data["theta1"].to_numpy(float) / 2.0 + theta["K3"]
        return {"DP": W * ratio}


MCR_COLUMNS = {
    "t": "time (s)", "run": "run label", "omega": "rate of turn |w| (rad/s)",
    "current": "motor current, mean of the sides (A)", "speed": "linear speed (m/s)",
    "segment": "increasing-rate segment id", "time_in_run": "time since the run's first sample (s)",
    "motor_temperature": "motor temperature (degC, when logged)",
    "battery_voltage": "battery voltage (V, when logged)",
}


class McrAdapter(ModelAdapter):
    """MCR exponential I = i0 + I_max (1 - exp(-|w|/K_w)) on increasing-rate samples."""

    name = "mcr"
    description = "MCR curve I = i0 + I_max (1 - exp(-|w|/K_w)) (Ojeda et al. 2005, Eq 3)"
    outputs = ("current",)
    primary = "current"
    not_features = ("current", "segment")
    columns_doc = MCR_COLUMNS

    def __init__(self, **sample_kw: Any) -> None:
        self.sample_kw = sample_kw
        self.context = {}
        self.params = ()

    def dataset(self, logs: Sequence[Log]) -> Dataset:
        from ..mcr import mcr_samples
        parts, notes = [], []
        for k, log in enumerate(logs):
            df = pd.DataFrame(mcr_samples(log, **self.sample_kw)).copy()
            label = log.label if len(logs) == 1 or log.label not in {g.label for g in logs[:k]} \
                else f"{log.label}#{k + 1}"
            # The two sides share the current stamps; their mean cancels the outer/inner-side
            # asymmetry of a turn (the MCR curve is a property of the terrain, not of a side).
            num = [c for c in ("omega", "current", "speed", "motor_temperature", "battery_voltage")
                   if c in df.columns]
            agg = df.groupby("t", sort=True)[num].mean()
            agg["segment"] = df.groupby("t", sort=True)["segment"].first()
            agg = agg.reset_index()
            agg["run"] = label
            parts.append(agg)
        frame = pd.concat(parts, ignore_index=True)
        frame["omega"] = np.abs(frame["omega"].to_numpy(float))
        for c in ("speed", "motor_temperature", "battery_voltage"):
            if c in frame.columns and not np.isfinite(frame[c].to_numpy(float)).all():
                frame = frame.drop(columns=c)
                notes.append(f"{c} not available for every sample: effects using it are not testable")
        frame = frame.dropna(subset=["t", "omega", "current"]).reset_index(drop=True)
        if len(frame) < 20:
            raise NotEnoughDataError(f"only {len(frame)} increasing-rate MCR samples (need >= 20)")
        t0 = frame.groupby("run", sort=False)["t"].transform("min").to_numpy(float)
        frame["time_in_run"] = frame["t"].to_numpy(float) - t0
        wmax = float(frame["omega"].max())
        cur = frame["current"].to_numpy(float)
        imax = float(np.percentile(cur, 95))
        imin = float(np.percentile(cur, 2))
        big = 20 * max(abs(imax), 1.0)
        self.params = (
            Param("i_max", max(imax - imin, 0.1), 0.0, big, "A", max(abs(imax - imin), 0.1)),
            Param("k", max(0.3 * wmax, 1e-3), 1e-4, 20 * max(wmax, 1e-2), "rad/s", max(0.3 * wmax, 1e-2)),
            Param("i0", imin, -big, big, "A", max(abs(imax), 0.1)),
        )
        return make_dataset(frame, self.outputs, self.primary, notes=notes)

    def predict(self, theta: dict[str, float], data: pd.DataFrame) -> dict[str, np.ndarray]:
        from ..mcr.models import mcr_exponential
        w = data["omega"].to_numpy(float)
        return {"current": np.asarray(mcr_exponential(w, theta["i_max"], theta["k"], theta["i0"]), float)}


ADAPTERS = {"soil": SoilAdapter, "drawbar": DrawbarAdapter, "mcr": McrAdapter}


def get_adapter(model: str, **kw: Any) -> ModelAdapter:
    if model not in ADAPTERS:
        raise UsageError(f"--model must be one of {', '.join(ADAPTERS)}, not {model!r}")
    cls = ADAPTERS[model]
    if model == "mcr":
        kw = {k: v for k, v in kw.items() if k not in ("soil", "wheel_radius", "wheel_width")}
    return cls(**kw)
