"""Figures: convergence curves like the paper's Figure 3, with mean +- 1 std bands and reference lines."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

PANELS = (
    ("dist", r"$\|\bar{x}[k] - x^*\|$"),
    ("gap", r"$f(\bar{x}[k]) - f^*$"),
    ("diameter", r"$\max_{i,j} \|x_i[k] - x_j[k]\|$"),
)


def convergence_figure(
    curves: dict[str, dict[str, np.ndarray]],
    title: str,
    path: Path,
    reference: dict[str, float] | None = None,
    hlines: dict[str, dict[str, float]] | None = None,
) -> Path:
    """Three panels (distance, optimality gap, diameter), one curve per label over (T+1, rounds) arrays.

    ``reference`` draws a dotted ``min_local`` line per panel; ``hlines[label][panel]`` adds dashed lines (e.g. R*).
    """
    fig, axes = plt.subplots(1, len(PANELS), figsize=(15, 4.2))
    for ax, (key, ylabel) in zip(axes, PANELS, strict=True):
        for idx, (label, metrics) in enumerate(curves.items()):
            values = metrics[key]
            mean, std = values.mean(axis=1), values.std(axis=1)
            low = np.maximum(mean - std, values.min(axis=1))  # keeps the band visible on a log axis
            steps = np.arange(len(mean))
            colour = f"C{idx}"
            ax.plot(steps, mean, color=colour, label=label)
            ax.fill_between(steps, low, mean + std, color=colour, alpha=0.2)
            for name, value in (hlines or {}).get(label, {}).items():
                if name.startswith(key + ":"):
                    ax.axhline(value, color=colour, ls="--", lw=1, label=f"{label} {name.split(':', 1)[1]}")
        if reference and key in reference:
            ax.axhline(reference[key], color="k", ls=":", label="min_local")
        ax.set_yscale("log")
        ax.set_xlabel("step k")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
