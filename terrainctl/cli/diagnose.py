"""`terrainctl diagnose` (model vs measurement, missing effects) and `terrainctl effects`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional

import typer

from .app import app
from .common import JSON_OPT, MSG_DIR_OPT, PROFILE_OPT, emit_json, handle_errors, info
from .common import STRICT_OPT

from ..commands.diagnose import MODELS


def _pct(x: Optional[float]) -> str:
    return f"{100 * x:+.1f} %" if x is not None and math.isfinite(x) else "-"


def _num(x: Optional[float], fmt: str = ".3g") -> str:
    return format(x, fmt) if x is not None and math.isfinite(x) else "-"


# SI -> the units fit uses (kPa, deg, mm), by the parameter's SI unit
SHOWN_UNITS = {"Pa": ("kPa", 1e-3), "rad": ("deg", 180.0 / math.pi), "m": ("mm", 1e3)}


def _shown(value: Optional[float], unit: str) -> tuple[str, float]:
    u, f = SHOWN_UNITS.get(unit, (unit, 1.0))
    return u, (value * f if value is not None else float("nan"))


def _interval_kind(summary: dict) -> str:
    """'jackknife' (delete-one-run, t reference) or 'HAC' (single runs, time-block folds)."""
    return "jackknife" if summary.get("param_ci_method", "").startswith("run jackknife") else "HAC"


def _param_lines(params: dict, ci: dict, units: dict, kind: str = "HAC") -> list[str]:
    out = [f"  {'parameter':<28} {'value':>11} {'95 % ' + kind + ' interval':>25}  unit"]
    for k, v in params.items():
        u, val = _shown(v, units.get(k, ""))
        _, lo = _shown(ci[k][0], units.get(k, ""))
        _, hi = _shown(ci[k][1], units.get(k, ""))
        out.append(f"  {k:<28} {val:>11.4g} {'[' + format(lo, '.4g') + ', ' + format(hi, '.4g') + ']':>25}  {u}")
    return out


def _print_human(d: dict) -> None:
    out = []
    unit = d["data"]["primary_unit"]
    prim = d["data"]["primary"]
    out.append(f"model {d['model']}: {d['data']['n_samples']} samples, {d['data']['n_runs']} run(s), "
               f"held out by {d['data']['heldout']} ({d['data']['n_folds']} folds); primary output "
               f"{prim} [{unit}]")
    for n in d["data"]["notes"]:
        out.append(f"  note: {n}")
    b = d["baseline"]
    out.append(f"baseline: fit {_num(b['fit_percent'], '.1f')} %  RMSE {_num(b['rmse'])}  "
               f"held-out RMSE {_num(b['heldout_rmse'])}  held-out fit {_num(b['heldout_fit_percent'], '.1f')} %")
    if not d["after"]:
        out.extend(_param_lines(b["params"], b["param_ci"], b.get("param_units", {}),
                                _interval_kind(b)))
    if d["after"]:
        a = d["after"]
        out.append(f"with {' + '.join(d['with'])}: fit {_num(a['fit_percent'], '.1f')} %  RMSE {_num(a['rmse'])}  "
                   f"held-out RMSE {_num(a['heldout_rmse'])}  held-out fit {_num(a['heldout_fit_percent'], '.1f')} %")
        out.append(f"parameter shifts (95 % {_interval_kind(a)} intervals):")
        units = a.get("param_units", {})
        for s in d["parameter_shifts"]:
            u, after = _shown(s["after"], units.get(s["name"], ""))
            ci_a = [_shown(x, units.get(s["name"], ""))[1] for x in s["after_ci"]]
            if s["before"] is None:
                out.append(f"  {s['name']:<28} new      {after:.4g} [{ci_a[0]:.3g}, {ci_a[1]:.3g}] {u}")
            else:
                before = _shown(s["before"], units.get(s["name"], ""))[1]
                ci_b = [_shown(x, units.get(s["name"], ""))[1] for x in s["before_ci"]]
                out.append(f"  {s['name']:<28} {before:.4g} [{ci_b[0]:.3g}, {ci_b[1]:.3g}]"
                           f" -> {after:.4g} [{ci_a[0]:.3g}, {ci_a[1]:.3g}] {u}")
    title = "re-screen of the rest of the registry" if d["with"] else "candidate effects"
    accepted = [c["name"] for c in d["candidates"] if c["accepted"]]
    if len(d["steps"]) > 1 and accepted:
        # Rows of rejected effects come from the last screening, after the accepted ones were added.
        title += f" (others as re-screened with {' + '.join(accepted)})"
    g = d["data"]["gates"]
    out.append(f"{title} (accept: p_adj < {g['alpha']:g}, held-out gain > {100 * g['min_gain']:g} % "
               f"and better in most folds where it acts, dBIC < {g['bic']:g}):")
    boot = any("p_boot" in c for c in d["candidates"])
    out.append(f"  {'effect':<20} {'held-out gain':>13} {'RMSE':>8} {'p_adj':>9}"
               + (f" {'p_boot':>7}" if boot else "")
               + f" {'dBIC':>9} {'folds':>6}  verdict   (folds: better / where the term acts)")
    for c in d["candidates"]:
        mark = "ACCEPTED" if c["accepted"] else ("passes" if c["passes_gates"] else "")
        why = mark or c["reason"].split("; ")[0]
        if not c.get("folds_computed", True):
            why += "; not fitted, folds not computed"
        folds = (f"{c['folds_improved_active']}/{c['folds_active']}"
                 if c["test"] != "not-testable" and c.get("folds_computed", True) else "-")
        pb = f" {_num(c.get('p_boot'), '.2g'):>7}" if boot else ""
        out.append(f"  {c['name']:<20} {_pct(c['heldout_gain']):>13} {_pct(c['heldout_rmse_change']):>8} "
                   f"{_num(c['p_adj'], '.2g'):>9}{pb} {_num(c['delta_bic'], '.1f'):>9} {folds:>6}  {why}")
    if boot:
        out.append("  p_boot: block-bootstrap max-|t| over the registry (family-wise, --bootstrap)")
    if len(d["steps"]) > 1:
        dropped = [c for c in d["steps"][0] if c["passes_gates"] and c["name"] not in accepted]
        if dropped:
            out.append("  first screening also passed by "
                       + ", ".join(f"{c['name']} ({_pct(c['heldout_gain'])})" for c in dropped)
                       + f", rejected on the re-screen with {' + '.join(accepted)} (it stood in for it)")
    rs = d["residual_structure"]
    out.append(f"black-box residual check (grouped CV): r2_cv {_num(rs['r2_cv'], '.2f')}"
               + (f", depends on {', '.join(rs['variables'])}" if rs["variables"] else ""))
    diag = d["diagnostics_after"] or d["diagnostics"]
    if diag["binned_flagged"]:
        out.append("binned residual means off zero (autocorrelation-aware 95 % CI; a view to look "
                   f"at, not a verdict) vs: {', '.join(diag['binned_flagged'])}")
    for w in diag["warnings"][:6]:
        out.append(f"  warning: {w}")
    if d.get("proposal"):
        from ..diagnose.terms import proposal_lines
        out.extend(proposal_lines(d["proposal"]))
    out.append("")
    out.append(d["message"])
    typer.echo("\n".join(out))


@app.command("diagnose")
@handle_errors
def diagnose_cmd(
    logs: Optional[list[Path]] = typer.Argument(None, help="Logs (CSV files sharing a run number form one run)."),
    model: str = typer.Option("soil", "--model", "-m", help="soil | drawbar | mcr"),
    with_: Optional[list[str]] = typer.Option(None, "--with", help="Add this effect and refit (repeatable)."),
    effects_file: Optional[list[Path]] = typer.Option(None, "--effects-file", help="Python file defining EFFECTS = [Effect(...)], or a TOML file of expression effects (repeatable)."),
    with_term: Optional[list[str]] = typer.Option(None, "--with-term", metavar="EXPR", help="Add a term written as an expression, e.g. 'DP -= a*(battery_voltage - 24)*W', and refit (repeatable)."),
    propose: bool = typer.Option(False, "--propose", help="Propose terms from a library of the log's channels (also runs when structure remains)."),
    json_out: bool = JSON_OPT,
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write figures (PNG) into this folder."),
    bootstrap: int = typer.Option(0, "--bootstrap", help="Block-bootstrap max-|t| over the registry with B replicates (slow)."),
    selftest: bool = typer.Option(False, "--selftest", help="Print false-alarm and recovery rates on fresh simulated replicates."),
    replicates: int = typer.Option(5, "--replicates", help="--selftest: replicates per case."),
    seed: int = typer.Option(0, "--seed", help="Random seed (bootstrap, black-box model, selftest)."),
    soil: Optional[str] = typer.Option(None, "--soil", help="soil/drawbar: soil whose unit weight (and, for drawbar, c and phi) shapes the bulldozing term; default dry_sand shape, 15 kN/m^3. Nothing of it is held fixed in the fit."),
    known: Optional[str] = typer.Option(None, "--known", help="soil: hold known parameters fixed, as in fit, e.g. n=0.79,k_c=102,k_phi=5301 (soil-table units)."),
    pressure_sinkage: Optional[str] = typer.Option(None, "--pressure-sinkage", help="soil: hold n, k_c, k_phi fixed at this soil-table entry, as in fit; --known overrides it."),
    wheel_radius: Optional[float] = typer.Option(None, "--wheel-radius", help="Wheel radius r (m)."),
    wheel_width: Optional[float] = typer.Option(None, "--wheel-width", help="Wheel width b (m)."),
    torque_constant: Optional[float] = typer.Option(None, "--torque-constant", help="Torque from motor_current: T = kt (I - I0), kt in N*m/A."),
    current_offset: float = typer.Option(0.0, "--current-offset", help="I0 (A) for --torque-constant."),
    max_steps: int = typer.Option(3, "--max-steps", help="Forward selection: at most this many effects."),
    exact_cv: bool = typer.Option(False, "--exact-cv", help="Refit every held-out fold in full (slower) instead of one Gauss-Newton step."),
    profile: Optional[str] = PROFILE_OPT,
    strict: bool = STRICT_OPT,
    msg_dir: Optional[Path] = MSG_DIR_OPT,
) -> None:
    """Compare a model with measurements; name the missing effect. Shows where the model fails."""
    import sys

    from ..commands.diagnose import run_diagnose
    opts = diagnose_options(locals())
    if selftest:
        progress = None if json_out else info
    else:
        # Progress on stderr only on a terminal (a pipe or a test gets the results alone).
        progress = (lambda m: info(f"diagnose: {m} ...")) if sys.stderr.isatty() else None
    res = run_diagnose(opts, say=info, progress=progress)
    if json_out:
        emit_json(res)
    elif res.selftest is not None:
        typer.echo(res.selftest.text())
    else:
        _print_human(res.doc)
    if res.exit_code:
        raise typer.Exit(res.exit_code)


def diagnose_options(params: dict[str, Any]) -> Any:
    """DiagnoseOptions from the parsed parameters (by name: the command's, or batch's parse)."""
    from ..commands.diagnose import DiagnoseOptions
    names = ("model", "propose", "plot", "bootstrap", "selftest", "replicates", "seed", "soil",
             "known", "pressure_sinkage", "wheel_radius", "wheel_width", "torque_constant",
             "current_offset", "max_steps", "exact_cv", "profile", "strict", "msg_dir")
    return DiagnoseOptions(logs=tuple(params.get("logs") or ()),
                           with_=tuple(params.get("with_") or ()),
                           effects_file=tuple(params.get("effects_file") or ()),
                           with_term=tuple(params.get("with_term") or ()),
                           **{n: params[n] for n in names})


@app.command("effects")
@handle_errors
def effects_cmd(
    model: Optional[str] = typer.Option(None, "--model", "-m", help="soil | drawbar | mcr (default: all)"),
    effects_file: Optional[list[Path]] = typer.Option(None, "--effects-file", help="Also list the effects of this file (Python or TOML)."),
    json_out: bool = JSON_OPT,
) -> None:
    """List the effects diagnose can add. With equations, parameters and the data columns terms can use."""
    from ..commands.diagnose import EffectsOptions, run_effects
    from ..diagnose.adapters import MCR_COLUMNS, TESTBED_COLUMNS
    res = run_effects(EffectsOptions(model=model, effects_file=tuple(effects_file or ())))
    if json_out:
        emit_json(res)
        return
    effs = res.effects
    lines = []
    for m in ([model] if model else list(MODELS)):
        lines.append(f"== model {m} ==")
        for e in [e for e in effs if m in e.models]:
            lines.append(f"{e.name}  ({e.mode}; {e.source})")
            lines.append(f"    {e.description}")
            lines.append(f"    {e.equation}")
            for k, (init, lo, hi, unit) in e.parameters.items():
                lines.append(f"    {k}: initial {init:g}, bounds [{lo:g}, {hi:g}] {unit}")
            if e.variables:
                lines.append(f"    uses: {', '.join(e.variables)}")
        cols = MCR_COLUMNS if m == "mcr" else TESTBED_COLUMNS
        lines.append("  columns a term may read: " + ", ".join(cols))
        lines.append("")
    typer.echo("\n".join(lines).rstrip())
