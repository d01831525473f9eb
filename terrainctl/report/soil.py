"""Soil section: c and phi from the linearized (chapter) and full Wong–Reece estimators, the
running estimate over a sliding window, and the fit against the measurements.

All numbers come from terrainctl.terramechanics; this module only arranges and plots them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import NotEnoughDataError, TerrainctlError
from ..formatting import interval as _ci, num as _fmt
from ..log import Log
from ..simulate.truth import truth_soils
from ..terramechanics.samples import REQUIRED, concat_samples, testbed_samples
from .figures import new_figure, render, thin
from .model import Section, Table

RUNNING_WINDOW = 30  # samples per running estimate, as in the chapter


def _has_testbed(log: Log) -> bool:
    return log.has(*REQUIRED) and (log.has("wheel_torque") or log.has("motor_current"))


def applicable(runs: list[Log], opts: Any) -> str | None:
    if any(_has_testbed(r) for r in runs):
        return None
    return ("needs single-wheel testbed channels " + ", ".join(REQUIRED)
            + " and wheel_torque")


def testbed_runs(runs: list[Log], opts: Any, section: Section):
    """Samples of every run that carries testbed channels (others listed in the section)."""
    parts, skipped = [], []
    for log in runs:
        if not _has_testbed(log):
            continue
        try:
            parts.append(testbed_samples(log, getattr(opts, "wheel_radius", None),
                                         getattr(opts, "wheel_width", None), min_samples=2))
        except TerrainctlError as exc:
            skipped.append(f"{log.label}: {exc}")
    if skipped:
        section.paragraphs.append("Runs left out: " + "; ".join(skipped))
    if not parts:
        raise NotEnoughDataError("no run holds usable testbed samples"
                                 + (f" ({skipped[0]})" if skipped else ""))
    return concat_samples(parts), parts


def build(runs: list[Log], opts: Any) -> Section:
    from ..terramechanics.estimate import estimate_wong_reece
    from ..terramechanics.linearized import (estimate_linearized, linearized_rows,
                                             running_estimate)

    sec = Section(key="soil", title="Soil parameters c and phi")
    s, parts = testbed_runs(runs, opts, sec)
    r, b = s.wheel.radius, s.wheel.width
    sec.paragraphs.append(
        f"{s.n} valid samples from {len(parts)} log(s) (of {sum(p.n_total for p in parts)}; "
        f"dropped: {', '.join(f'{k} {v}' for k, v in s.dropped.items() if v) or 'none'}); "
        f"wheel r = {r:g} m, b = {b:g} m; torque from {s.torque_source}.")
    lin = estimate_linearized(s.W, s.T, s.theta1, s.slip, r, b).to_dict()
    rows = [["linearized (chapter, theta_m = theta1/2, k = 0.025 m)", _fmt(lin["c_kpa"]),
             _ci(lin["ci"]["c_kpa"]), _fmt(lin["phi_deg"], ".3g"), _ci(lin["ci"]["phi_deg"]),
             lin["n_samples"], _fmt(lin["condition_number"])]]
    wr = None
    try:
        wr_est = estimate_wong_reece(s.W, s.T, s.theta1, s.slip, s.wheel,
                                     s.dp if s.has_dp else None, groups=s.run)
        wr = wr_est.to_dict()
        rows.append([f"full Wong–Reece (fitted to {'+'.join(wr['outputs'])})", _fmt(wr["c_kpa"]),
                     _ci(wr["ci"]["c_kpa"]), _fmt(wr["phi_deg"]), _ci(wr["ci"]["phi_deg"]),
                     wr["n_samples"], _fmt(wr["condition_number"])])
    except TerrainctlError as exc:
        sec.paragraphs.append(f"Full Wong–Reece estimator not computed: {exc}")
        wr_est = None
    truths = truth_soils(runs)
    for name, t in truths.items():
        rows.append([f"truth (simulator sidecar: {name})", _fmt(t["c_kpa"]), "-",
                     _fmt(t["phi_deg"]), "-", "-", "-"])
    sec.tables.append(Table(["estimator", "c (kPa)", "95 % CI c", "phi (deg)", "95 % CI phi",
                             "samples", "condition number"], rows,
                            caption="Estimates of cohesion c and friction angle phi. The "
                                    "linearized estimator is biased (c up to ~3x on exact data); "
                                    "the full Wong–Reece fit removes that bias."))
    if wr is not None:
        prow = [[k, _fmt(v["value"], ".4g"), v["unit"], "yes" if v["fitted"] else "no",
                 _fmt(v["stderr"], ".3g")] for k, v in wr["params"].items()]
        sec.tables.append(Table(["parameter", "value", "unit", "fitted", "std. error"], prow,
                                caption="Full Wong–Reece parameters (K = k_c/b + k_phi). "
                                        + ("Warnings: " + "; ".join(wr["warnings"]) if wr["warnings"] else "")))

    try:
        run_est = running_estimate(s.W, s.T, s.theta1, s.slip, r, b, window=RUNNING_WINDOW)
        valid = linearized_rows(s.W, s.T, s.theta1, s.slip, r, b).valid
        sec.figures.append(_running_figure(run_est, np.flatnonzero(valid), lin, wr, truths))
    except NotEnoughDataError as exc:
        sec.paragraphs.append(f"Running estimate not shown: {exc}")
    if wr_est is not None:
        sec.figures.append(_fit_figure(s, wr_est))
    return sec


def _running_figure(run_est, valid_idx: np.ndarray, lin: dict, wr: dict | None, truths: dict):
    fig, axes = new_figure(7.0, 4.6, nrows=2, sharex=True)
    x = valid_idx[run_est.end_index]
    for ax, vals, key, unit, label in (
            (axes[0, 0], run_est.c / 1e3, "c_kpa", "kPa", "cohesion c"),
            (axes[1, 0], np.degrees(run_est.phi), "phi_deg", "deg", "friction angle phi")):
        xs, ys = thin(x, vals)
        ax.plot(xs, ys, lw=0.8, color="tab:blue", label=f"running linearized ({run_est.window} samples)")
        ax.axhline(lin[key], color="tab:blue", ls=":", lw=1.2, label="linearized, all samples")
        if wr is not None:
            ax.axhline(wr[key], color="tab:green", lw=1.4, label="full Wong–Reece")
        for t in truths.values():
            ax.axhline(t[key], color="k", ls="--", lw=1.0, label="truth")
        finite = vals[np.isfinite(vals)]
        if finite.size:
            lo, hi = np.percentile(finite, [2, 98])
            refs = [lin[key]] + ([wr[key]] if wr else []) + [t[key] for t in truths.values()]
            lo, hi = min(lo, *refs), max(hi, *refs)
            pad = 0.1 * (hi - lo or 1.0)
            ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"{label} ({unit})")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[1, 0].set_xlabel("sample number at the window end (-)")
    axes[0, 0].set_xlabel("sample number at the window end (-)")
    axes[0, 0].xaxis.label.set_visible(False)
    return render(fig, "soil_running_estimate",
                  f"Running estimate of c (top) and phi (bottom): the linearized estimator over "
                  f"each window of {run_est.window} consecutive samples (as the chapter's Figure 8), "
                  "with the all-sample linearized and full Wong–Reece estimates"
                  + (" and the simulator's truth" if truths else "") + ".")


def _fit_figure(s, est):
    from ..terramechanics.wong_reece import wheel_forces
    p = dict(est.params)
    _, t_pred, dp_pred = wheel_forces(s.theta1, s.slip, p, s.wheel, p["c1"], p["c2"])
    panels = [("T", s.T, t_pred, "wheel torque T", "N*m")]
    if s.has_dp:
        panels.append(("DP", s.dp, dp_pred, "drawbar pull DP", "N"))
    fig, axes = new_figure(7.0, 2.6 * len(panels) + 0.5, nrows=len(panels), sharex=True)
    for ax, (_key, meas, pred, label, unit) in zip(axes[:, 0], panels):
        sc = ax.scatter(*thin(s.slip, meas, max_points=1500), c=thin(s.W, max_points=1500)[0], s=4, cmap="viridis",
                        label="measured")
        ax.scatter(*thin(s.slip, pred, max_points=1500), s=2, color="k", marker=".", label="Wong–Reece fit")
        ax.set_ylabel(f"{label} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", markerscale=3)
    cb = fig.colorbar(sc, ax=axes[:, 0].tolist(), shrink=0.8)
    cb.set_label("normal load W (N)")
    axes[-1, 0].set_xlabel("slip i (-)")
    for ax in axes[:-1, 0]:
        ax.set_xlabel("slip i (-)")
        ax.xaxis.label.set_visible(False)
    return render(fig, "soil_fit_vs_slip",
                  "Measured " + ("torque and drawbar pull" if s.has_dp else "torque")
                  + " against slip (colour: normal load) with the full Wong–Reece model at the "
                  "fitted parameters, evaluated at each sample's measured sinkage and slip.")
