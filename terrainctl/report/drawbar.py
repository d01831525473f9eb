"""Drawbar section: DP predicted from T, W, theta1 (first-order, triangular, corrected forms)
against the measured DP, as a function of slip (the chapter's Figure 9).

The forms, the calibration and the error statistics are terrainctl.terramechanics.drawbar's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import NotEnoughDataError
from ..formatting import num
from ..log import Log
from .figures import new_figure, render, thin
from .model import Section, Table
from .soil import _has_testbed, testbed_runs


def applicable(runs: list[Log], opts: Any) -> str | None:
    if any(_has_testbed(r) and r.has("drawbar_pull") for r in runs):
        return None
    return "needs testbed channels with a measured drawbar_pull"


def _f(x, spec: str = ".3f") -> str:
    return num(x, spec)


def build(runs: list[Log], opts: Any) -> Section:
    from ..terramechanics import drawbar as db

    sec = Section(key="drawbar", title="Drawbar pull: predicted vs measured")
    s, _parts = testbed_runs([r for r in runs if r.has("drawbar_pull")], opts, sec)
    if not s.has_dp:
        raise NotEnoughDataError("no sample with a finite measured drawbar_pull")
    r = s.wheel.radius
    cal_path = getattr(opts, "calibration", None)
    if cal_path is not None:
        cal = db.load_calibration(cal_path)
        cal_note = f"corrected form with K1..K3 from {cal_path}"
    else:
        cal = db.calibrate(s.T, s.W, s.theta1, s.dp, r, s.wheel.width,
                           sources=tuple(p.label for p in _parts))
        cal_note = ("corrected form with K1..K3 calibrated on these same logs (in-sample: give "
                    "--calibration FILE to apply a calibration from other logs)")
    cmp_ = db.compare(s.T, s.W, s.theta1, s.dp, r, calibration=cal).to_dict()
    rows = []
    for key, label in (("first_order", "first order: T/(rW) - theta1/2"),
                       ("triangular", "exact triangular form"),
                       ("corrected", "corrected: K1 T/(rW) - K2 theta1/2 + K3")):
        st = cmp_.get(key)
        if st:
            rows.append([label, _f(st["mean"]), _f(st["sd"]), _f(st["mean_abs"]),
                         _f(st["error_percent"], ".1f"), st["n"]])
    sec.tables.append(Table(["prediction", "mean e", "sd e", "mean |e|", "error (%)", "samples"],
                            rows, caption="Error e = predicted DP/W - measured DP/W (as the "
                                          "chapter); error % = 100 |mean e| / |mean measured DP/W|."))
    c = cmp_["calibration"]
    sec.tables.append(Table(["K1", "K2", "K3", "residual sd (DP/W)", "samples"],
                            [[_f(c["k1"]), _f(c["k2"]), _f(c["k3"]), _f(c["residual_sd"]),
                              c["n_samples"]]],
                            caption=cal_note + ". Theory gives K1 = 1, K2 = 1, K3 = 0."))
    preds = [("first order", db.dp_over_w_first_order(s.T, s.W, s.theta1, r) * s.W),
             ("triangular", db.dp_over_w_triangular(s.T, s.W, s.theta1, r) * s.W),
             ("corrected", cal.predict(s.T, s.W, s.theta1, r) * s.W)]
    sec.figures.append(_figure(s.slip, s.dp, preds))
    return sec


def _figure(slip: np.ndarray, dp: np.ndarray, preds: list[tuple[str, np.ndarray]]):
    fig, axes = new_figure(7.0, 3.8)
    ax = axes[0, 0]
    ax.scatter(*thin(slip, dp, max_points=1500), s=5, color="k", alpha=0.5, label="measured")
    colors = ("tab:red", "tab:blue", "tab:green")
    for (name, p), col in zip(preds, colors):
        ax.scatter(*thin(slip, p, max_points=1500), s=3, alpha=0.5, color=col, label=name)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("slip i (-)")
    ax.set_ylabel("drawbar pull DP (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, markerscale=3)
    return render(fig, "drawbar_vs_slip",
                  "Measured drawbar pull (black) and the predictions from torque, load and entry "
                  "angle against slip: first-order, exact triangular and corrected forms "
                  "(as the chapter's Figure 9). Negative DP: the wheel cannot pull.")
