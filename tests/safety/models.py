"""Small real model files of every method (trained here on simulated logs, fixed seeds)."""

from __future__ import annotations

from pathlib import Path

from terrainctl.classify.modelfile import save_model_doc
from terrainctl.classify.pipeline import TrainOptions, train
from terrainctl.simulate.robot import simulate_robot
from terrainctl.simulate.vibration import simulate_vibration


def make_models(folder: Path) -> dict[str, Path]:
    """vibration, svm, tic (PNN), mcr-logistic, mcr-rules: about 3 s in all."""
    vib = []
    for k, terrain in enumerate(("gravel", "sand")):
        for r in range(2):
            log, _ = simulate_vibration([terrain], speed=0.3, duration=12, seed=10 * k + r)
            log.run = f"{terrain}-{r}"
            vib.append(log)
    out = {}
    for method in ("vibration", "svm", "tic"):
        model, _, _ = train(vib, TrainOptions(method=method))
        out[method] = folder / f"{method}.json"
        save_model_doc(out[method], model.to_doc())
    rob = []
    for k, terrain in enumerate(("grass", "sand")):
        for r in range(2):
            log, _ = simulate_robot("vfr", terrain=terrain, duration=25, seed=10 * k + r)
            log.run = f"{terrain}-{r}"
            rob.append(log)
    for cls in ("logistic", "rules"):
        model, _, _ = train(rob, TrainOptions(method="mcr", mcr_classifier=cls))
        out[f"mcr-{cls}"] = folder / f"mcr-{cls}.json"
        save_model_doc(out[f"mcr-{cls}"], model.to_doc())
    return out
