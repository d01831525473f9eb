"""Diagnose section: model vs measurement (held out by run), the ranked candidate effects, the
verdict, and the before/after comparison when an effect is added.

Everything is terrainctl.diagnose's ``diagnose``. When it names a missing effect and no
``--with`` was given, the report runs it again with that effect added (the step the verdict
tells a user to take) so the before/after comparison is shown.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..formatting import num as _f
from ..log import Log
from .figures import new_figure, render, thin
from .model import NOTE, Section, Table

MAX_OVERLAY_RUNS = 3
MAX_BINNED = 4
# Units of the columns the diagnose adapters put in their data frames.
UNITS = {"t": "s", "time_in_run": "s", "W": "N", "T": "N*m", "DP": "N", "z": "m",
         "theta1": "rad", "slip": "-", "omega": "rad/s", "V": "m/s", "speed": "m/s",
         "current": "A", "motor_temperature": "degC", "battery_voltage": "V",
         "slip_velocity": "m/s", "domega_dt": "rad/s^2", "dV_dt": "m/s^2", "dz_dt": "m/s",
         "wheel_angle": "rad"}
NAMES = {"W": "normal load W", "T": "wheel torque T", "DP": "drawbar pull DP", "z": "sinkage z",
         "current": "motor current I", "omega": "rate of turn w", "V": "carriage speed V"}


def _unit(name: str) -> str:
    if name in UNITS:
        return UNITS[name]
    from ..channels import CHANNELS
    spec = CHANNELS.get(name)
    return (spec.unit or "-") if spec else "as logged"


def _label(name: str) -> str:
    return f"{NAMES.get(name, name)} ({_unit(name)})"


def applicable(runs: list[Log], opts: Any) -> str | None:
    return None if getattr(opts, "diagnose_models", ()) else "needs --diagnose MODEL"


def build(runs: list[Log], opts: Any) -> Section:
    from .build import guarded

    sec = Section(key="diagnose", title="Model vs measurement: diagnose")
    models = tuple(getattr(opts, "diagnose_models", ())) or ()
    for model in models:
        sec.subsections.append(guarded(f"diagnose-{model}", f"Model {model}",
                                       lambda m=model: _model_subsection(runs, m, opts)))
    if models and all(s.status == NOTE for s in sec.subsections):
        sec.status = NOTE
        sec.note = "; ".join(f"{s.title}: {s.note}" for s in sec.subsections)
        sec.subsections = []
    return sec


def _model_subsection(runs: list[Log], model: str, opts: Any) -> Section:
    from ..diagnose import diagnose

    kw: dict[str, Any] = {}
    if model in ("soil", "drawbar"):
        kw = {"wheel_radius": getattr(opts, "wheel_radius", None),
              "wheel_width": getattr(opts, "wheel_width", None)}
    with_ = tuple(getattr(opts, "with_effects", ()))
    first = diagnose(runs, model, with_=with_, **kw)
    res = first
    if not with_ and first.verdict == "missing-effect" and first.effect:
        res = diagnose(runs, model, with_=(first.effect,), **kw)
    d0, d = first.to_dict(), res.to_dict()
    primary, unit = d["data"]["primary"], d["data"]["primary_unit"] or _unit(d["data"]["primary"])
    sub = Section(key=f"diagnose-{model}", title=f"Model {model}")
    msg = d0["message"][:1].upper() + d0["message"][1:]
    sub.paragraphs.append(f"Verdict: {d0['verdict']}"
                          + (f" ({d0['effect']})" if d0["effect"] else "") + f". {msg}.")
    if res is not first:
        sub.paragraphs.append(f"The report added {first.effect}, as the verdict suggests, to show "
                              f"the before/after comparison: {d['message']}.")
    sub.paragraphs.append(
        f"{d['data']['n_samples']} samples in {d['data']['n_runs']} run(s); held out: "
        f"{d['data']['heldout']} ({d['data']['n_folds']} folds); primary output {primary} ({unit}); "
        f"{d['data']['horizon']}.")
    base, after = d["baseline"], d["after"]
    label_after = "with " + " + ".join(d["with"]) if d["with"] else "after"
    rows = []
    for key, name, spec in (("fit_percent", "fit (%)", ".1f"),
                            ("heldout_fit_percent", "held-out fit (%)", ".1f"),
                            ("rmse", f"RMSE ({unit})", ".4g"),
                            ("heldout_rmse", f"held-out RMSE ({unit})", ".4g"),
                            ("bias", f"bias ({unit})", ".3g"),
                            ("heldout_bias", f"held-out bias ({unit})", ".3g")):
        rows.append([name, _f(base.get(key), spec)] + ([_f(after.get(key), spec)] if after else []))
    sub.tables.append(Table(["metric", "baseline"] + ([label_after] if after else []), rows,
                            caption=f"Model vs measurement of {primary}: fit % = 100 (1 - NRMSE); "
                                    "held-out figures predict each run from a fit to the others."))
    crow = [[c["name"], _f(100 * c["heldout_gain"], "+.1f") if c["heldout_gain"] is not None else "-",
             _f(c["p_adj"]), _f(c["delta_bic"], ".1f"), f"{c['folds_improved']}/{c['n_folds']}" if c.get("folds_computed", True) else "-",
             "yes" if c["accepted"] else "no", c.get("reason") or "-"]
            for c in d0["candidates"]]
    if crow:
        sub.tables.append(Table(["effect", "held-out gain (%)", "p (Holm)", "delta BIC",
                                 "folds improved", "accepted", "reason"], crow,
                                caption="Candidate effects screened conditional on the base model "
                                        "(HAC score test, leave-one-run-out gain, delta BIC)."))
    prop_table = _proposal_table(d0, unit)
    if prop_table is not None:
        sub.tables.append(prop_table)
    if d["parameter_shifts"]:
        prow = [[p["name"], _f(p["before"], ".4g"), _ci(p["before_ci"]), _f(p["after"], ".4g"),
                 _ci(p["after_ci"])] for p in d["parameter_shifts"]]
        sub.tables.append(Table(["parameter", "baseline", "95 % CI", label_after, "95 % CI "], prow,
                                caption="Parameter shifts when the effect is added (a missing "
                                        "effect biases the physical parameters)."))
    rs = d["residual_structure"]
    if rs.get("variables"):
        sub.paragraphs.append(f"Residual structure (black-box model, grouped CV): r2_cv "
                              f"{_f(rs['r2_cv'], '.2f')} (threshold {_f(rs.get('threshold'), '.2f')}), "
                              f"depends on {', '.join(rs['variables'])}.")
    warns = (d["diagnostics"] or {}).get("warnings") or []
    if warns:
        sub.tables.append(Table(["identifiability / fit warnings (baseline)"], [[w] for w in warns]))
    wins = (d["diagnostics"] or {}).get("worst_windows") or []
    if wins:
        sub.tables.append(Table(["run", "from (s)", "to (s)", f"RMSE ({unit})", f"bias ({unit})"],
                                [[w["run"], _f(w["t_start"], ".2f"), _f(w["t_end"], ".2f"),
                                  _f(w["rmse"]), _f(w["bias"])] for w in wins],
                                caption="Worst time windows of the baseline residual."))
    sub.figures.append(_overlay_figure(res, model, primary, unit))
    binned = _binned_figure(res, d, model, primary, unit)
    if binned is not None:
        sub.figures.append(binned)
    return sub


def _proposal_table(d: dict, unit: str) -> Table | None:
    """Proposed terms (diagnose's term proposal) in the shape of the effects table."""
    prop = d.get("proposal")
    if not prop or not prop.get("terms"):
        return None
    rows = []
    for t in prop["terms"]:
        (pn, pv), = t["params"].items()
        rows.append([t["equation"], f"{pn} = {_f(pv['value'], '.4g')} {_ci(pv['ci'])} {pv['unit']}",
                     _f(100 * t["heldout_gain"], "+.1f"), _f(t["p_adj"]), _f(t["delta_bic"], ".1f"),
                     f"{t['folds_improved_active']}/{t['folds_active']}"])
    return Table(["proposed term", "coefficient [95 % CI]", "held-out gain (%)", "p (Holm)",
                  "delta BIC", "folds improved"], rows,
                 caption=f"Terms proposed from a library of {prop['library_size']} candidates built "
                         "from the log's channels, through the same gates as the effects; held-out "
                         f"{prop['output']} RMSE {_f(prop['heldout_rmse_before'], '.4g')} -> "
                         f"{_f(prop['heldout_rmse_after'], '.4g')} {unit} with them. Keep one with "
                         "diagnose --with-term.")


def _ci(pair: Any) -> str:
    if not pair:
        return "-"
    return f"[{_f(pair[0], '.4g')}, {_f(pair[1], '.4g')}]"


def _overlay_figure(res, model: str, primary: str, unit: str):
    ds = res.dataset
    sel = res.selection
    frame = ds.frame
    runs = list(dict.fromkeys(frame["run"].astype(str)))[:MAX_OVERLAY_RUNS]
    fig, axes = new_figure(7.0, 2.2 * len(runs) + 0.5, nrows=len(runs))
    y = ds.y(primary)
    base_cv = sel.base.cv.pred[primary]
    after_cv = sel.forced.cv.pred[primary] if sel.forced is not None else None
    for ax, run in zip(axes[:, 0], runs):
        m = (frame["run"].astype(str) == run).to_numpy()
        t = frame["t"].to_numpy(float)[m]
        ax.plot(*thin(t, y[m]), lw=0.8, color="k", label="measured")
        ax.plot(*thin(t, base_cv[m]), lw=0.8, color="tab:red", label="baseline (held out)")
        if after_cv is not None:
            ax.plot(*thin(t, after_cv[m]), lw=0.8, color="tab:green",
                    label=f"with {' + '.join(res.with_)} (held out)")
        ax.set_ylabel(f"{primary} ({unit})")
        ax.set_xlabel("time (s)")
        ax.set_title(str(run), fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    return render(fig, f"diagnose_{model}_overlay",
                  f"Model {model}: measured {primary} and the model's held-out prediction "
                  "(each run predicted from a fit to the other runs)"
                  + (f", before (red) and after adding {' + '.join(res.with_)} (green)"
                     if after_cv is not None else "") + f"; first {len(runs)} run(s).")


def _binned_figure(res, d: dict, model: str, primary: str, unit: str):
    before = (d["diagnostics"] or {}).get("binned_residuals") or {}
    after = ((d.get("diagnostics_after") or {}).get("binned_residuals")) or {}
    flagged = list((d["diagnostics"] or {}).get("binned_flagged") or [])
    names = (flagged + [n for n in before if n not in flagged])[:MAX_BINNED]
    names = [n for n in names if before.get(n)]
    if not names:
        return None
    ncols = 2 if len(names) > 1 else 1
    nrows = int(math.ceil(len(names) / ncols))
    fig, axes = new_figure(7.0, 2.4 * nrows + 0.4, nrows=nrows, ncols=ncols)
    flat = axes.ravel()
    for ax, name in zip(flat, names):
        for bins, col, lab, dx in ((before[name], "tab:red", "baseline", -0.1),
                                   (after.get(name) or [], "tab:green", "after", 0.1)):
            if not bins:
                continue
            c = np.array([b["center"] for b in bins], float)
            mean = np.array([b["mean"] for b in bins], float)
            lo = np.array([b["ci"][0] for b in bins], float)
            hi = np.array([b["ci"][1] for b in bins], float)
            width = (np.nanmax(c) - np.nanmin(c)) or 1.0
            ax.errorbar(c + dx * width / max(len(c), 1), mean, yerr=[mean - lo, hi - mean],
                        fmt="o", ms=3, color=col, capsize=2, lw=0.8, label=lab)
        ax.axhline(0.0, color="0.5", lw=0.7)
        ax.set_xlabel(_label(name))
        ax.set_ylabel(f"residual {primary} ({unit})")
        ax.set_title(name + (" (flagged)" if name in flagged else ""), fontsize=8)
        ax.grid(alpha=0.3)
    for ax in flat[len(names):]:
        ax.set_visible(False)
    flat[0].legend(fontsize=7)
    return render(fig, f"diagnose_{model}_binned",
                  f"Binned residuals of {primary} (mean and 95 % interval with an AR(1) effective "
                  "sample size) against the variables the residual depends on most; flagged: two "
                  "or more bins exclude zero"
                  + (". Red: baseline, green: after adding the effect." if after else "."))
