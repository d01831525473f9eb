"""Classification section: per-segment labels over time (and per side for TIC) from a model
file written by `terrainctl train`, and, where the logs carry truth labels, the confusion
matrix with its "unknown" column (the layout of the chapter's Table 3).

Labels, scores and the evaluation are terrainctl.classify's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import NotEnoughDataError, TerrainctlError
from ..formatting import percent as _pct
from ..log import Log
from .figures import mark_categorical, new_figure, render
from .model import Section, Table

UNKNOWN_COLOR = "0.75"
_PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
            "tab:pink", "tab:olive", "tab:cyan")


def applicable(runs: list[Log], opts: Any) -> str | None:
    return None if getattr(opts, "classifier", None) else "needs --classifier MODEL.json"


def label_source(log: Log) -> str | None:
    """Where truth labels for scoring come from, if anywhere: terrain channel, then sidecar."""
    if log.has("terrain") or log.has("terrain_l") or log.has("terrain_r"):
        return "terrain"
    if log.meta.get("truth"):
        return "sidecar"
    return None


def build(runs: list[Log], opts: Any) -> Section:
    from ..classify.evaluate import evaluate
    from ..classify.modelfile import load_model_doc
    from ..classify.pipeline import TrainedModel, summary

    model = TrainedModel.from_doc(load_model_doc(opts.classifier))
    sec = Section(key="classify", title="Terrain classification")
    segments: list[dict] = []
    failures = []
    forced = (getattr(opts, "extra", None) or {}).get("label_from")
    for log in runs:
        src = forced or label_source(log)
        try:
            segs = model.classify(log, src).segments()
        except TerrainctlError as exc:
            if src is None or forced:
                failures.append(f"{log.label}: {exc}")
                continue
            try:  # labels unusable (e.g. no sidecar terrain intervals): classify without truth
                segs = model.classify(log, None).segments()
            except TerrainctlError as exc2:
                failures.append(f"{log.label}: {exc2}")
                continue
        segments += segs
    if failures:
        sec.paragraphs.append("Not classified: " + "; ".join(failures))
    if not segments:
        raise NotEnoughDataError("no segment could be classified"
                                 + (f" ({failures[0]})" if failures else ""))
    classes = list(model.labels)
    sec.paragraphs.append(
        f"Model {opts.classifier} (method {model.method}; terrains {', '.join(classes)}): "
        f"{len(segments)} segment(s) in {len({s['run'] for s in segments})} run(s).")
    summ = summary([s["label"] for s in segments])
    sec.tables.append(Table(["label", "share of segments"],
                            [[k, f"{100 * v:.1f} %"] for k, v in summ.items()],
                            caption="Returned labels; \"unknown\" where the voting rules "
                                    "(or a weak posterior) refuse to name a terrain."))
    sec.figures.append(_timeline_figure(segments, classes))
    scored = [s for s in segments if s.get("truth") is not None]
    if scored:
        ev = evaluate([s["truth"] for s in scored], [s["label"] for s in scored],
                      sorted(set(classes) | {s["truth"] for s in scored})).to_dict()
        conf = ev["confusion"]
        rows = [[lab] + list(r) + [sum(r)] for lab, r in zip(conf["labels"], conf["matrix"])]
        sec.tables.append(Table(["actual \\ classified"] + conf["columns"] + ["total"], rows,
                                caption=f"Confusion matrix over {ev['n_segments']} segment(s) with "
                                        f"truth labels: accuracy {100 * ev['accuracy']:.1f} %, "
                                        f"unknown {100 * ev['unknown_rate']:.1f} %."))
        prow = []
        for lab, pc in ev["per_class"].items():
            prow.append([lab, pc.get("n"), _pct(pc.get("recall")), _pct(pc.get("unknown")),
                         pc.get("returned"), _pct(pc.get("precision")),
                         _pct(pc.get("confidence_equal_priors"))])
        sec.tables.append(Table(["terrain", "segments", "recall", "unknown", "returned",
                                 "precision", "confidence (equal priors)"], prow,
                                caption="Per terrain: how often it is found, refused, and how "
                                        "often a returned label is right given equal priors."))
        sec.figures.append(_confusion_figure(conf))
    else:
        sec.paragraphs.append("No truth labels in these logs (no terrain channel or sidecar; "
                              "--label-from dirname takes them from the folder names): no confusion matrix.")
    return sec


def _colors(classes: list[str]) -> dict[str, Any]:
    out = {c: _PALETTE[k % len(_PALETTE)] for k, c in enumerate(classes)}
    out["unknown"] = UNKNOWN_COLOR
    return out


def _timeline_figure(segments: list[dict], classes: list[str]):
    rows: list[tuple[str, str, bool]] = []  # (run, side, truth row?)
    for s in segments:
        for truth in ((False, True) if s.get("truth") is not None else (False,)):
            key = (s["run"], s["side"], truth)
            if key not in rows:
                rows.append(key)
    rows = rows[:12]
    col = _colors(classes + sorted({s["label"] for s in segments} - set(classes) - {"unknown"}))
    fig, axes = new_figure(7.0, 0.45 * len(rows) + 1.6)
    ax = axes[0, 0]
    for k, (run, side, truth) in enumerate(rows):
        for s in segments:
            if s["run"] != run or s["side"] != side:
                continue
            lab = s["truth"] if truth else s["label"]
            ax.broken_barh([(s["start_s"], s["end_s"] - s["start_s"])], (k - 0.4, 0.8),
                           color=col.get(lab, UNKNOWN_COLOR))
    names = [f"{run}{'' if side == 'both' else ' ' + side}{' (truth)' if truth else ''}"
             for run, side, truth in rows]
    ax.set_yticks(range(len(rows)), names, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("time (s)")
    ax.set_ylabel("run / side")
    mark_categorical(ax, "y")
    from matplotlib.patches import Patch
    used = [c for c in col if any(s["label"] == c or s.get("truth") == c for s in segments)]
    ax.legend(handles=[Patch(color=col[c], label=c) for c in used], fontsize=7,
              loc="upper center", bbox_to_anchor=(0.5, -0.35 if len(rows) < 4 else -0.15),
              ncol=min(6, len(used)))
    return render(fig, "classify_timeline",
                  "Classification timeline: the label of each segment against time, per run "
                  "and side (grey: unknown); rows marked (truth) show the logged terrain labels.")


def _confusion_figure(conf: dict):
    labels, cols = conf["labels"], conf["columns"]
    M = np.asarray(conf["matrix"], dtype=float)
    frac = M / np.maximum(M.sum(axis=1, keepdims=True), 1)
    fig, axes = new_figure(1.0 + 0.9 * len(cols), 1.0 + 0.6 * len(labels))
    ax = axes[0, 0]
    im = ax.imshow(frac, cmap="Blues", vmin=0, vmax=1, aspect="auto")
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            ax.text(j, i, f"{int(M[i, j])}", ha="center", va="center", fontsize=8,
                    color="white" if frac[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(cols)), cols, rotation=30, ha="right")
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("classified as")
    ax.set_ylabel("actual terrain")
    mark_categorical(ax, "x", "y")
    cb = fig.colorbar(im, ax=ax)
    # two lines: on one the label is longer than a small matrix is tall, and is cut off
    cb.set_label("share of the actual\nterrain's segments (-)")
    return render(fig, "classify_confusion",
                  "Confusion matrix (counts; colour: share of each actual terrain's segments), "
                  "with the \"unknown\" column as in the chapter's Table 3.")
