"""``redgraf worstcase``'s report: every attack's value against the exact optimum, as a table and as bars."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from redgraf_env.plotting import save_figure


def write_report(payload: dict, out: Path, console: Console) -> None:
    """Print the table and the solver's figures; write ``out/optimality_<algorithm>.png``."""
    algorithm, scores, optimum = payload["algorithm"], payload["attacks"], payload["optimum"]
    optimality_figure(algorithm, scores, out / f"optimality_{algorithm}.png")
    table = Table(
        title=f"{algorithm}: {payload['horizon']}-step worst case of {payload['objective']} on {payload['scenario']} "
        f"(seed {payload['seed']})"
    )
    for col in ("attack", "value", "value / optimum"):
        table.add_column(col, justify="right")
    table.add_row("exact optimum", f"{optimum:.6g}", "1")
    for name, s in sorted(scores.items(), key=lambda kv: -kv[1]["value"]):
        table.add_row(escape(name), f"{s['value']:.6g}", f"{s['optimality']:.4f}")
    console.print(table)
    console.print(
        f"{payload['status']}; proven gap {payload['gap']:.2e}, {payload['seconds']:.1f} s, "
        f"{payload['sizes']['binaries']} binaries; the plan replayed through the simulator gives "
        f"{payload['replay']:.12g}; wrote {out / 'worstcase.json'}"
    )


def optimality_figure(algorithm: str, scores: dict[str, dict], path: Path) -> None:
    """Bars of every attack's optimality, the optimum (1) and the attack-free floor (``none``) marked."""
    import matplotlib.pyplot as plt

    names = sorted(scores, key=lambda n: -scores[n]["optimality"])
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.bar(names, [scores[n]["optimality"] for n in names], color="tab:blue")
    ax.axhline(1.0, color="black", lw=1.2, label="exact optimum")
    if "none" in scores:
        ax.axhline(scores["none"]["optimality"], color="tab:gray", ls="--", label="no attack (floor)")
    ax.set_ylabel("value / optimum")
    ax.set_title(f"{algorithm.upper()}: every attack against the exact worst case")
    ax.tick_params(axis="x", rotation=60, labelsize=8)
    ax.set_ylim(0, 1.08)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
