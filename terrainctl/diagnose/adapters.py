"""Model adapters: soil (Wong–Reece wheel), drawbar (the DP prediction forms), mcr (MCR curve).

Each adapter turns loaded runs into a sample table (``Dataset``) and predicts its outputs from
named, bounded parameters. The physics is imported from terramechanics/ and mcr/, never copied.
"""

from __future__ import annotations

from typing import Any, ClassVar, Mapping, Sequence

import numpy as np
import pandas as pd

from ..errors import NotEnoughDataError, UsageError
from ..log import Log
from .gates import Gates
from .model import Dataset, ModelAdapter, Param, Problem, make_dataset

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


def _reference_soil(soil: Any) -> Any:
    """The soil named by --soil, else dry sand: only the shape of the drawbar model's
    bulldozing term (and the soil model's unit weight) comes from it, never a fitted parameter.
    Never read from a simulator's truth sidecar (a real log has none)."""
    from ..terramechanics.soils import SOILS, get_soil
    return get_soil(soil) if soil is not None else SOILS["dry_sand"]


def testbed_frame(logs: Sequence[Log], wheel_radius: float | None = None,
                  wheel_width: float | None = None, **kw: Any) -> tuple[pd.DataFrame, Any, list[str]]:
    from ..terramechanics.samples import testbed_samples
    parts, notes, wheel = [], [], None
    extra = [c for c in ("battery_voltage",)]
    for k, log in enumerate(logs):
        try:
            s = testbed_samples(log, wheel_radius, wheel_width, min_samples=1, **kw)
        except NotEnoughDataError as exc:
            # A run that cannot serve (no valid loaded samples) is left out; the rest are diagnosed.
            notes.append(f"left out {log.label}: {str(exc).removeprefix(log.label + ': ')}")
            continue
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
    if not parts:
        raise NotEnoughDataError("no log has valid testbed samples: " + "; ".join(notes))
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


def soil_forces(context: Mapping[str, Any], theta: Mapping[str, float], data: pd.DataFrame, *,
                shear_scale: Any = 1.0, shear_radius: Any = None) -> dict[str, np.ndarray]:
    """z, T, DP (and the balanced W) of the load-balanced Wong–Reece wheel (the estimator of
    `fit --model soil --method wong-reece`) for the soil adapter's free parameters theta plus
    the parameters the user gave as known."""
    from .model import LINEARIZE_KEY
    lin = context.get(LINEARIZE_KEY)
    args = (data["theta1"].to_numpy(float), data["slip"].to_numpy(float),
            data["W"].to_numpy(float), data["balance_slope"].to_numpy(float))
    if lin is not None and lin["name"] is not None:
        # A Jacobian column of the engine (Composite.stacked_jacobian): the modified wheel at
        # the expansion point plus its analytic derivative times the step, instead of a new
        # load balance per column; exact to first order, which is all a column needs.
        key = tuple(np.asarray(a, float).tobytes() if a is not None else None
                    for a in (shear_scale, shear_radius))
        if key not in lin["memo"]:
            lin["memo"][key] = context["model"].balanced_jacobian(
                {**context["fixed"], **lin["theta"]}, *args, shear_scale=shear_scale,
                shear_radius=shear_radius)
        b, d = lin["memo"][key]
        if d is not None:
            out = b.outputs()
            return {o: v + lin["h"] * d[o][lin["name"]] if o in d else v for o, v in out.items()}
    p = {**context["fixed"], **theta}
    b = context["model"].balanced(p, *args, shear_scale=shear_scale, shear_radius=shear_radius)
    return b.outputs()


# Typical magnitudes of the soil parameters for the optimizer's scaling (SI).
SOIL_SCALES = {"c": 1e3, "phi": 0.1, "k": 0.005, "n": 0.1, "c1": 0.1, "c2": 0.1}
GAMMA_DEFAULT = 15000.0   # N/m^3, soil unit weight in the bulldozing term when --soil is not given


class SoilAdapter(ModelAdapter):
    """The Wong–Reece wheel exactly as `fit --model soil --method wong-reece` fits it.

    Free: c, phi, k, n, K = k_c/b + k_phi, c1, c2 (all seven, minus those given as known with
    --known / --pressure-sinkage). The baseline is the estimator's own solution: theta1 from the
    W balance, outputs z, T and DP (when logged) each weighted by the estimator's noise scale, so
    fit and the diagnose baseline give the same parameters. Effects attach to that model. Where
    the data do not identify a parameter the estimator's warnings say so (dataset notes)."""

    name = "soil"
    description = "Wong–Reece rigid wheel on deformable soil, load-balanced, fitted to z, T and DP"
    not_features = ("W", "T", "DP", "z", "theta1", "balance_slope", "motor_current", "normal_load",
                    "wheel_torque", "drawbar_pull", "sinkage")
    columns_doc = {**TESTBED_COLUMNS,
                   "balance_slope": "d ln W / d ln theta1 of the load balance (from the estimator)"}
    nodes = 8   # Gauss-Legendre nodes per side: < 1 mN from the 24-node truth at 10x the speed

    def __init__(self, soil: Any = None, wheel_radius: float | None = None,
                 wheel_width: float | None = None, known: Mapping[str, float] | None = None,
                 **sample_kw: Any) -> None:
        self.soil_option = soil
        self.wheel_radius = wheel_radius
        self.wheel_width = wheel_width
        self.known = dict(known or {})
        self.sample_kw = sample_kw

    def dataset(self, logs: Sequence[Log]) -> Dataset:
        from ..terramechanics.estimate import estimate_wong_reece, known_parameters
        from ..terramechanics.model import PARAMS, REPORT_UNITS, WongReeceModel, si_bounds
        frame, wheel, notes = testbed_frame(logs, self.wheel_radius, self.wheel_width, **self.sample_kw)
        fixed = known_parameters(self.known, wheel) if self.known else {}
        has_dp = "DP" in frame.columns
        col = lambda c: frame[c].to_numpy(float)  # noqa: E731
        ref = estimate_wong_reece(col("W"), col("T"), col("theta1"), col("slip"), wheel,
                                  col("DP") if has_dp else None, groups=frame["run"].to_numpy(),
                                  fixed=fixed or None, nodes=self.nodes)
        frame = frame.assign(balance_slope=ref.balance_slope)
        outputs = ("z", "T", "DP") if has_dp else ("z", "T")
        primary = "DP" if has_dp else "T"
        params = []
        for name in PARAMS:
            if name in fixed:
                continue
            lo, hi = si_bounds(name)
            v = float(np.clip(ref.params[name], lo, hi))
            scale = abs(v) if name == "K" else max(SOIL_SCALES[name], 0.5 * abs(v) if name == "k" else 0.0)
            params.append(Param(name, v, lo, hi, REPORT_UNITS[name][0] if name == "K" else _SI_UNITS[name], scale))
        if not has_dp:
            notes.append("no drawbar_pull channel: fitted to z and T, primary output T "
                         "(c1, c2 are then poorly identified)")
        if fixed:
            notes.append("held fixed as known: " + ", ".join(f"{k} = {v:g}" for k, v in sorted(self.known.items())))
        notes.extend(f"baseline (as fit --model soil): {w}" for w in ref.warnings)
        ref_soil = _reference_soil(self.soil_option) if self.soil_option is not None else None
        context = {"wheel": wheel, "model": WongReeceModel(wheel, nodes=self.nodes), "fixed": fixed,
                   "gamma": float(ref_soil.gamma) if ref_soil is not None else GAMMA_DEFAULT,
                   "nodes": self.nodes}
        problem = Problem(params=tuple(params), context=context, outputs=outputs, primary=primary,
                          weights={o: 1.0 / ref.noise_scale[o] for o in outputs},
                          initial={p.name: p.initial for p in params})
        return make_dataset(frame, outputs, primary, notes=notes, problem=problem)

    def predict(self, theta: dict[str, float], data: pd.DataFrame) -> dict[str, np.ndarray]:
        out = soil_forces(self.context, theta, data)
        return {k: out[k] for k in self.outputs}

    def predict_jacobian(self, theta: dict[str, float], data: pd.DataFrame
                         ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]] | None:
        """Outputs and their analytic derivatives (implicit differentiation of the load
        balance, WongReeceModel.balanced_jacobian) w.r.t. the free parameters."""
        ctx = self.context
        b, d = ctx["model"].balanced_jacobian(
            {**ctx["fixed"], **theta}, data["theta1"].to_numpy(float), data["slip"].to_numpy(float),
            data["W"].to_numpy(float), data["balance_slope"].to_numpy(float))
        if d is None:
            return None     # the chord steps converged too little: finite differences
        out = b.outputs()
        names = [p.name for p in self.params]
        return ({k: out[k] for k in self.outputs},
                {o: np.column_stack([d[o][n] for n in names]) for o in self.outputs})


_SI_UNITS = {"c": "Pa", "phi": "rad", "k": "m", "n": "-", "c1": "-", "c2": "-"}


SINKAGE_SMOOTH_S = 1.0   # s, half width of the running mean of z, theta1 in drawbar terms


def _with_smooth_sinkage(frame: pd.DataFrame) -> pd.DataFrame:
    """z and theta1 as the drawbar terms use them: a +-1 s running mean within each run. A term
    built on the logged sinkage carries its noise, and that noise is also in the form's
    residual (through K2 W theta1/2): the term would fit the form's own input noise."""
    from .views import time_smooth
    t, codes = frame["t"].to_numpy(float), pd.factorize(frame["run"])[0]
    return frame.assign(**{f"{c}_smooth": time_smooth(frame[c].to_numpy(float), t, codes,
                                                      SINKAGE_SMOOTH_S) for c in ("z", "theta1")})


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
    # Score-test level 0.01 together with the noise-ratio band (nuisance_contexts): each alone
    # leaves 17/200 and 14/200 false alarms on the independent drawbar family (seed 0), both
    # 7/200, and on fresh draws (seed 1) 3/100 against 4/100 with the band at 0.05, at the cost
    # of 1-3 of 50 grouser and temperature-torque recoveries; with this level in the code, seed 2
    # gave 2/160 (docs/diagnose.md, the drawbar bullet).
    gates = Gates(alpha=0.01)
    outputs = ("DP",)
    primary = "DP"
    not_features = ("DP", "T", "W", "z_smooth", "theta1_smooth", "motor_current", "normal_load",
                    "wheel_torque", "drawbar_pull")
    columns_doc: ClassVar[dict[str, str]] = {**TESTBED_COLUMNS, "z_smooth": "z, +-1 s running mean within the run (m)",
                   "theta1_smooth": "theta1, +-1 s running mean within the run (rad)"}
    params = (Param("K1", 1.0, 0.0, 5.0, "-", 1.0), Param("K2", 1.0, -5.0, 5.0, "-", 1.0),
              Param("K3", 0.0, -2.0, 2.0, "-", 0.1))
    errors_in_variables = True

    def __init__(self, soil: Any = None, wheel_radius: float | None = None,
                 wheel_width: float | None = None, **sample_kw: Any) -> None:
        self.soil_option = soil
        self.wheel_radius = wheel_radius
        self.wheel_width = wheel_width
        self.sample_kw = sample_kw

    def dataset(self, logs: Sequence[Log]) -> Dataset:
        frame, wheel, notes = testbed_frame(logs, self.wheel_radius, self.wheel_width, **self.sample_kw)
        if "DP" not in frame.columns:
            raise NotEnoughDataError("drawbar model diagnosis needs a logged drawbar_pull channel")
        ref = _reference_soil(self.soil_option)
        notes.append(DRAWBAR_CAVEAT)
        frame = _with_smooth_sinkage(frame)
        context: dict[str, Any] = {"wheel": wheel, "reference_soil": ref}
        if self.errors_in_variables:
            from . import drawbar_eiv
            declared = drawbar_eiv.declared_noise_sds(logs)
            sd = drawbar_eiv.noise_sds(frame, pd.factorize(frame["run"])[0])
            if len(declared) == len(sd):
                sd = declared
            elif declared:
                # the estimates share one bias under coloured noise (only their ratios enter
                # the fit): a declared figure next to them would tilt the ratio
                notes.append(f"noise_sd declared for {', '.join(declared)} only: not used (the "
                             "fit needs all of drawbar_pull, wheel_torque, sinkage, normal_load)")
                declared = {}
            codes = pd.factorize(frame["run"])[0]
            context.update(noise_sd=sd, k_ref=drawbar_eiv.reference_constants(frame, wheel.radius),
                           ratio_delta=drawbar_eiv.ratio_uncertainty(frame, codes, bool(declared)))
            how = "declared by the logs (sensors.noise_sd)" if declared else "from second differences"
            notes.append(f"drawbar form fitted by orthogonal distance (inputs noisy): noise sd {how} "
                         f"DP {sd['DP']:.3g} N, T {sd['T']:.3g} N*m, "
                         f"z {1e3 * sd['z']:.3g} mm, W {sd['W']:.3g} N; an effect must also pass "
                         f"with the torque noise sd x{np.exp(-context['ratio_delta']):.3g} and "
                         f"x{np.exp(context['ratio_delta']):.3g} (its uncertainty)")
        problem = Problem(params=self.params, context=context, outputs=self.outputs,
                          primary=self.primary)
        return make_dataset(frame, self.outputs, self.primary, notes=notes, problem=problem)

    def nuisance_contexts(self) -> list[tuple[str, dict[str, Any]]]:
        """The fit's context with the torque noise sd at either end of its uncertainty
        (engine: an effect must pass at both; diagnose/nuisance.py says why)."""
        ctx = self.context
        if "noise_sd" not in ctx:
            return []
        sd, d = ctx["noise_sd"], float(ctx["ratio_delta"])
        return [(f"the torque noise sd x{f:.3g}", {**ctx, "noise_sd": {**sd, "T": f * sd["T"]}})
                for f in (float(np.exp(-d)), float(np.exp(d)))]

    def predict(self, theta: dict[str, float], data: pd.DataFrame) -> dict[str, np.ndarray]:
        from . import drawbar_eiv
        ctx = self.context
        dp = drawbar_eiv.form(theta, data, ctx["wheel"].radius)
        if "noise_sd" not in ctx:
            return {"DP": dp}
        # The residual the engine sees is the form's times sqrt(V(K_ref)/V(K)) (drawbar_eiv):
        # least squares on it is the orthogonal-distance fit; at K_ref this is the form itself.
        y = data["DP"].to_numpy(float)
        return {"DP": y - drawbar_eiv.scale(theta, data, ctx) * (y - dp)}


MCR_COLUMNS = {
    "t": "time (s)", "run": "run label", "omega": "rate of turn |w| (rad/s)",
    "current": "motor current, mean of the sides (A)", "speed": "linear speed (m/s)",
    "segment": "increasing-rate segment id", "time_in_run": "time since the run's first sample (s)",
    "motor_temperature": "motor temperature (degC, when logged)",
    "battery_voltage": "battery voltage (V, when logged)",
}


MCR_SPEED_FLOOR = 0.02   # m/s, the speed effect's floor (turning in place)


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

    def dataset(self, logs: Sequence[Log]) -> Dataset:
        from ..mcr import mcr_samples
        parts, notes = [], []
        for k, log in enumerate(logs):
            try:
                df = pd.DataFrame(mcr_samples(log, **self.sample_kw)).copy()
            except NotEnoughDataError as exc:
                # A run that cannot serve (no turning) is left out; the rest are diagnosed.
                notes.append(f"left out {log.label}: {str(exc).removeprefix(log.label + ': ')}")
                continue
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
        if not parts:
            raise NotEnoughDataError("no run has enough turning for an MCR curve: "
                                     + "; ".join(notes))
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
        params = (
            Param("i_max", max(imax - imin, 0.1), 0.0, big, "A", max(abs(imax - imin), 0.1)),
            Param("k", max(0.3 * wmax, 1e-3), 1e-4, 20 * max(wmax, 1e-2), "rad/s", max(0.3 * wmax, 1e-2)),
            Param("i0", imin, -big, big, "A", max(abs(imax), 0.1)),
        )
        context: dict[str, Any] = {}
        if "speed" in frame.columns:
            # Speed effects are relative to the samples' own typical speed (geometric mean of
            # max(|v|, 0.02 m/s), the effect's floor), so ln(v_ref/v) is centred and the exponent
            # is identifiable next to i_max: with 0.2 m/s fixed it traded off at correlation
            # -1.00 (BorealTC sandy loam, most samples turning in place).
            v = np.maximum(np.abs(frame["speed"].to_numpy(float)), MCR_SPEED_FLOOR)
            context["speed_ref"] = float(np.exp(np.mean(np.log(v))))
        problem = Problem(params=params, context=context, outputs=self.outputs, primary=self.primary)
        return make_dataset(frame, self.outputs, self.primary, notes=notes, problem=problem)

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
        kw = {k: v for k, v in kw.items() if k not in ("soil", "wheel_radius", "wheel_width", "known")}
    elif model == "drawbar":
        kw = {k: v for k, v in kw.items() if k != "known"}
    return cls(**kw)
