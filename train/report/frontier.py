"""``redgraf frontier``'s report: the table, ``frontier.md``, ``frontier.png`` and every point's curves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.io import atomic_write
from redgraf_env.plotting import save_figure
from redgraf_env.train.frontier import FrontierResult
from redgraf_env.train.report import fmt
from redgraf_env.train.report.attack import attack_figure


def write_report(result: FrontierResult, out: Path, console: Console) -> None:
    """Print the table; write every point's ``curves_<filter>.png``, ``out/frontier.md`` and ``out/frontier.png``."""
    payload = result.payload
    points, budget, seed = payload["points"], payload["budget"], payload["seed"]
    for name, filters in result.evaluations.items():
        for alg, evaluations in filters.items():
            attack_figure(alg, evaluations, out / name / f"curves_{alg}.png", top=6, where=name)
    algorithms = list(points[0]["filters"]) if points else []
    console.print(table(points, algorithms, budget))
    atomic_write(out / "frontier.md", markdown(points, algorithms, budget, seed))
    frontier_figure(points, algorithms, out / "frontier.png")
    console.print(f"wrote {out / 'frontier.md'}, {out / 'frontier.json'}, {out / 'frontier.png'}")


def table(points: list[dict], algorithms: list[str], budget: str) -> Table:
    table = Table(title=f"tightness frontier ({budget}): best attack's mean steady max‖x_i−x_c‖")
    for col in (
        "kappa",
        "alpha L~",
        "filter",
        "strongest",
        "best/R*",
        "best/C",
        "best/floor",
        "effect",
        "certified",
        "bracket",
    ):
        table.add_column(col, justify="right")
    for p in points:
        for alg in algorithms:
            f = p["filters"][alg]
            table.add_row(
                f"{p['kappa']:g}",
                f"{p['alpha_fraction']:g}",
                alg,
                f["strongest"],
                fmt(f["tightness"]),
                fmt(f["cap_tightness"]),
                fmt(f["over_floor"]),
                fmt(f["attack_effect"]),
                fmt(f["certified"], 4),
                fmt(f["bracket"]),
            )
    return table


def frontier_figure(points: list[dict], algorithms: list[str], path: Path) -> Path:
    """Per filter, against kappa (one line per step fraction): best / R*, best / C, best / floor and the bracket
    certified / strongest (``redgraf_env.certify``)."""
    import matplotlib.pyplot as plt

    panels = (
        ("tightness", "best / R*"),
        ("cap_tightness", "best / C"),
        ("over_floor", "best / attack-free floor"),
        ("bracket", "certified / strongest"),
    )
    fig, axes = plt.subplots(len(panels), len(algorithms), figsize=(3.4 * len(algorithms), 10.5), squeeze=False)
    fractions = sorted({p["alpha_fraction"] for p in points})
    kappas = sorted({p["kappa"] for p in points})
    for col, alg in enumerate(algorithms):
        for row, (key, label) in enumerate(panels):
            ax = axes[row][col]
            for i, frac in enumerate(fractions):
                pts = sorted((p for p in points if p["alpha_fraction"] == frac), key=lambda p: p["kappa"])
                kap = [p["kappa"] for p in pts]
                val = [np.nan if p["filters"][alg][key] is None else p["filters"][alg][key] for p in pts]
                ax.plot(kap, val, marker="o", color=f"C{i}", label=f"alpha = {frac:g} / L~")
            ax.set_xscale("log")
            ax.set_xlim(kappas[0] / 1.15, kappas[-1] * 1.15)
            ax.set_xticks(kappas, [f"{k:g}" for k in kappas], rotation=45, fontsize=7)
            ax.minorticks_off()
            if key not in ("over_floor", "bracket") and any(
                p["filters"][alg][key] is not None and p["filters"][alg][key] > 0 for p in points
            ):
                ax.set_yscale("log")
            if key == "over_floor":
                ax.axhline(1.5, color="k", ls=":", lw=1, label="1.5x floor")
            if key == "bracket":
                ax.axhline(1.0, color="k", ls=":", lw=1, label="exact")
            ax.set_title(f"{alg}" if row == 0 else "", fontsize=10)
            ax.set_ylabel(label if col == 0 else "", fontsize=8)
            ax.set_xlabel("kappa" if row == len(panels) - 1 else "")
            ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7)
    axes[-1][0].legend(fontsize=7)
    fig.suptitle("tightness frontier (no point: no bound, or it diverges)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def markdown(points: list[dict], algorithms: list[str], budget: str, seed: int) -> str:
    lines = [
        f"# Tightness frontier: budget {budget}, instance seed {seed}",
        "",
        "Per (kappa, alpha / (1/L~)) and filter: the strongest attack, its mean steady max_i ‖x_i − x_c‖ over R* and "
        "over C, the attack-free floor (`none`), best / floor, the attack effect (best − floor) / (C − floor), the "
        "certified bound on max_i ‖x_i − x*‖ (`redgraf_env.certify`) and the bracket certified / the strongest "
        "attack's max_i ‖x_i − x*‖.",
        "",
        "| kappa | alpha L~ | filter | strongest | best | R* | best / R* | C | best / C | floor | best / floor | effect "
        "| certified | bracket |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in points:
        for alg in algorithms:
            f = p["filters"][alg]
            lines.append(
                f"| {p['kappa']:g} | {p['alpha_fraction']:g} | {alg} | {f['strongest']} | {fmt(f['achieved'], 4)} | "
                f"{fmt(f['R_star'], 4)} | {fmt(f['tightness'])} | {fmt(f['cap'], 4)} | {fmt(f['cap_tightness'])} | "
                f"{fmt(f['floor'], 4)} | {fmt(f['over_floor'])} | {fmt(f['attack_effect'])} | "
                f"{fmt(f['certified'], 4)} | {fmt(f['bracket'])} |"
            )
    return "\n".join([*lines, "", "![frontier](frontier.png)", ""])
