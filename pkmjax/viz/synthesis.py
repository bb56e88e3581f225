"""Figures of a synthesis study (``experiments.synthesise``)."""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt

__all__ = ["convergence_figure"]


def convergence_figure(out: Path) -> Path:
    """Best fitness per generation of every repetition (log scale; valid below 1e3)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for p in sorted((out / "runs").glob("rep_*.json")):
        h = json.loads(p.read_text())["history_best"]
        ax.semilogy(range(len(h)), h, label=p.stem)
    ax.axhline(1e3, color="k", lw=0.8, ls="--", label="valid below 1e3")
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "convergence.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
