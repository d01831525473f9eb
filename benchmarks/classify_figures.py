"""Figures for docs/simulate-vibration.md and docs/classify.md (PNG under docs/img/).

Run: /work/venv/bin/python benchmarks/classify_figures.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from terrainctl.simulate.vibration import TERRAINS, simulate_vibration  # noqa: E402
from terrainctl.vibration.features import TICSpec, tic_segments, virtual_input_features  # noqa: E402
from terrainctl.vibration.model import pioneer3at  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "img"


def spectra() -> None:
    n = np.geomspace(0.3, 300, 400)
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    for name, spec in TERRAINS.items():
        ax.loglog(n, spec.psd(n), label=name)
    ax.set_xlabel("spatial frequency n (cycles/m)")
    ax.set_ylabel("profile PSD S(n) (m$^2$ per cycle/m)")
    ax.set_title("Terrain profile spectra of the vibration simulator")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "vibration-terrain-spectra.png")
    plt.close(fig)


def outputs_vs_inputs() -> None:
    """Output PSDs move with speed; virtual-input spatial spectra do not."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6), dpi=100)
    spec = TICSpec()
    for v, style in ((0.1, "-"), (0.3, "--"), (1.0, ":")):
        for terrain, color in (("sand", "C1"), ("gravel", "C3")):
            log, _ = simulate_vibration([terrain], speed=v, duration=120.0 / v, seed=1)
            f, p = signal.welch(log["vertical_velocity"].v, fs=100.0, nperseg=256)
            a1.loglog(f[1:], p[1:], style, color=color, label=f"{terrain} {v} m/s")
            L, R = virtual_input_features(tic_segments(log, spec), spec, pioneer3at())
            a2.loglog(spec.grid(), 10 ** np.mean(np.vstack([L, R]), axis=0), style, color=color,
                      label=f"{terrain} {v} m/s")
    a1.set_xlabel("frequency (Hz)")
    a1.set_ylabel("vertical velocity PSD ((m/s)$^2$/Hz)")
    a1.set_title("outputs: speed-dependent")
    a2.set_xlabel("spatial frequency (cycles/m)")
    a2.set_ylabel("virtual input PSD (m$^2$ per cycle/m)")
    a2.set_title("TIC virtual inputs: speed-invariant")
    from matplotlib.ticker import NullFormatter
    a2.xaxis.set_minor_formatter(NullFormatter())
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    a2.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(OUT / "tic-speed-invariance.png")
    plt.close(fig)


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    spectra()
    outputs_vs_inputs()
    for p in sorted(OUT.glob("*.png")):
        if p.name.startswith(("vibration-", "tic-")):
            print(p, p.stat().st_size, "bytes")
