"""`terrainctl fit --model soil|drawbar`: c and phi from testbed logs, drawbar pull prediction."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ChannelMissingError, NotEnoughDataError, UsageError
from ..formatting import counts_text
from ..log import Log
from ..terramechanics import drawbar as dbm
from ..terramechanics.estimate import estimate_wong_reece, known_parameters
from ..terramechanics.linearized import estimate_linearized, running_estimate
from ..terramechanics.samples import TestbedSamples, concat_samples, testbed_samples
from .base import Notes
from .fit import FitOptions, FitResult


def _samples(runs: list[Log], opts: FitOptions, min_samples: int) -> TestbedSamples:
    parts = [testbed_samples(log, opts.wheel_radius, opts.wheel_width,
                             torque_constant=opts.torque_constant,
                             current_offset=opts.current_offset, slip_min=opts.slip_min,
                             slip_max=opts.slip_max) for log in runs]
    s = concat_samples(parts)
    if s.n < min_samples:
        raise NotEnoughDataError(f"{s.n} valid testbed samples of {s.n_total} (need {min_samples}); "
                                 f"dropped: {counts_text(s.dropped)}")
    return s


def run_fit_soil(runs: list[Log], opts: FitOptions, say: Notes) -> FitResult:
    s = _samples(runs, opts, min_samples=10)
    r, b = s.wheel.radius, s.wheel.width
    lin = estimate_linearized(s.W, s.T, s.theta1, s.slip, r, b, theta_m=opts.theta_m,
                              c1=opts.c1, c2=opts.c2, shear_k=opts.shear_k, ridge=opts.ridge)
    running = None
    if s.n >= opts.window:
        running = running_estimate(s.W, s.T, s.theta1, s.slip, r, b, window=opts.window,
                                   theta_m=opts.theta_m, c1=opts.c1, c2=opts.c2,
                                   shear_k=opts.shear_k, ridge=opts.ridge)
    lin_d = lin.to_dict()
    if running is not None:
        fin = np.isfinite(running.c) & np.isfinite(running.phi)
        lin_d["running"] = {
            "window": running.window, "n_windows": int(running.c.size),
            "c_kpa_median": float(np.median(running.c[fin]) / 1e3) if fin.any() else None,
            "c_kpa_iqr": (np.percentile(running.c[fin], [25, 75]) / 1e3).tolist() if fin.any() else None,
            "phi_deg_median": float(np.degrees(np.median(running.phi[fin]))) if fin.any() else None,
            "phi_deg_iqr": np.degrees(np.percentile(running.phi[fin], [25, 75])).tolist() if fin.any() else None,
            "condition_number_median": float(np.nanmedian(running.condition_number)),
        }
    out: dict[str, Any] = {"model": "soil", "method": opts.method}
    if opts.method == "linearized":
        out.update({"estimator": "linearized", "c_kpa": lin_d["c_kpa"], "phi_deg": lin_d["phi_deg"],
                    "ci": lin_d["ci"], "n_samples": lin.n_samples,
                    "condition_number": lin.condition_number,
                    "linearized": lin_d,
                    "note": ("the linearization biases c high (up to ~3x on exact data); use "
                             "--method wong-reece where c matters")})
    else:
        fixed = known_parameters(opts.known, s.wheel) if opts.known else None
        wr = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel, s.dp if s.has_dp else None,
                                 groups=s.run, fixed=fixed)
        d = wr.to_dict()
        out.update({"estimator": "wong-reece", "c_kpa": d["c_kpa"], "phi_deg": d["phi_deg"],
                    "ci": d["ci"], "n_samples": wr.n_samples,
                    "condition_number": wr.condition_number, "params": d["params"],
                    "correlations": d["correlations"], "outputs": d["outputs"], "rmse": d["rmse"],
                    "ci_method": d["ci_method"], "warnings": d["warnings"],
                    "known": dict(opts.known),
                    "linearized": lin_d})
        if not s.has_dp:
            say("no drawbar_pull in the logs: fitted to W and T only (c1, c2 poorly identified)")
    out["samples"] = s.counts()
    out["wheel"] = s.wheel.to_dict()
    out["torque_source"] = s.torque_source
    out["runs"] = sorted(set(map(str, s.run)))
    from ..simulate.truth import common_truth_soil
    truth = common_truth_soil(runs)
    if truth is not None:
        out["truth"] = {"c_kpa": truth["c"] / 1e3, "phi_deg": float(truth["phi_deg"])}
    if opts.plot is not None:
        from ..terramechanics.plots import convergence_plot
        if running is not None:
            p = convergence_plot(running, Path(opts.plot) / "soil_convergence.png",
                                 truth_c=truth["c"] if truth else None,
                                 truth_phi=truth["phi"] if truth else None,
                                 batch_c=lin.c, batch_phi=lin.phi,
                                 title=f"Linearized c, phi over windows of {opts.window} samples")
            out["plots"] = [str(p)]
            say(f"wrote {p}")
    if s.n_dropped:
        say(f"kept {s.n_kept} of {s.n_total} samples (dropped: {counts_text(s.dropped)})")
    return FitResult(doc=out, messages=say.lines)


def run_fit_drawbar(runs: list[Log], opts: FitOptions, say: Notes) -> FitResult:
    if opts.calibrate is not None and opts.calibration is not None:
        raise UsageError("give either --save-calibration FILE (fit and save) or --calibration FILE (apply), not both")
    s = _samples(runs, opts, min_samples=4)
    r = s.wheel.radius
    if opts.calibration is not None:
        cal = dbm.load_calibration(opts.calibration)
        if not np.isclose(cal.wheel_radius, r, rtol=1e-3):
            say(f"warning: calibration was made for r={cal.wheel_radius:g} m, logs have r={r:g} m")
        source = str(opts.calibration)
    else:
        if not s.has_dp:
            raise ChannelMissingError("drawbar calibration needs a drawbar_pull channel "
                                      "(or apply a saved one with --calibration FILE)")
        cal = dbm.calibrate(s.T, s.W, s.theta1, s.dp, r, s.wheel.width,
                            sources=tuple(sorted(set(map(str, s.run)))))
        source = "fitted on these logs (in-sample)"
        if opts.calibrate is not None:
            dbm.save_calibration(cal, opts.calibrate)
            say(f"wrote calibration {opts.calibrate}")
    pred_c = cal.predict(s.T, s.W, s.theta1, r)
    out: dict[str, Any] = {"model": "drawbar", "k1": cal.k1, "k2": cal.k2, "k3": cal.k3,
                           "calibration_source": source, "n_samples": s.n,
                           "form": "DP/W = k1 T/(r W) - k2 theta1/2 + k3"}
    if s.has_dp:
        cmp_ = dbm.compare(s.T, s.W, s.theta1, s.dp, r, cal)
        cor = cmp_.corrected
        out.update({"dp_over_w_error": {"mean": cor["mean"], "sd": cor["sd"],
                                        "mean_abs": cor["mean_abs"], "rms": cor["rms"]},
                    "error_percent": cor["error_percent"],
                    "mean_dp_over_w": cor["mean_measured"],
                    "uncorrected": {"first_order": cmp_.first_order, "triangular": cmp_.triangular}})
    else:
        out.update({"dp_over_w_error": None, "error_percent": None,
                    "predicted_dp_over_w": {"mean": float(np.mean(pred_c)), "sd": float(np.std(pred_c))}})
        say("no drawbar_pull in the logs: predictions only, no error statistics")
    out["samples"] = s.counts()
    out["wheel"] = s.wheel.to_dict()
    if opts.plot is not None:
        from ..terramechanics.plots import drawbar_plot
        preds = [("first order T/(rW) - theta1/2", dbm.dp_over_w_first_order(s.T, s.W, s.theta1, r) * s.W),
                 (f"corrected K=({cal.k1:.2f}, {cal.k2:.2f}, {cal.k3:.2f})", pred_c * s.W)]
        meas = s.dp if s.has_dp else np.full(s.n, np.nan)
        p = drawbar_plot(s.slip, meas, preds, Path(opts.plot) / "drawbar_vs_slip.png")
        out["plots"] = [str(p)]
        say(f"wrote {p}")
    return FitResult(doc=out, messages=say.lines)
