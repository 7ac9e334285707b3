"""``redgraf frontier``: how loose is R*, and where can an attacker actually use it?

A sweep over the conditioning kappa (eigenvalues of Q_i in [1, kappa], the ``isotropic`` family) and the step size as a
fraction of 1/L~, on the ``paper`` graph and Byzantine set of one seed. At each point every attack of the library and
``box_corner`` (``FOUND``), and with ``--learned`` a PPO attacker trained within the budget, runs on every filter; the
stress test's verdict (``evaluation.verdict``) is kept: best achieved / R*, best / C, the attack-free floor, the attack
effect (best - floor) / (C - floor), and which attack won. Writes JSON, a markdown table and a figure.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.io import atomic_write, to_json
from redgraf_env.plotting import save_figure
from redgraf_env.scenario import make_scenario
from redgraf_env.train.output import make_console, one_writer, write_json
from redgraf_env.train.stress import BUDGETS, _fmt, fresh_folder, stress_one

FIELDS = (
    "strongest",
    "achieved",
    "R_star",
    "cap",
    "floor",
    "tightness",
    "cap_tightness",
    "attack_effect",
    "over_floor",
    "certified",
    "certified_kind",
    "bracket",
)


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
            ax.set_xticks(kappas, [f"{k:g}" for k in kappas])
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


def _markdown(points: list[dict], algorithms: list[str], budget: str, seed: int) -> str:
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
                f"| {p['kappa']:g} | {p['alpha_fraction']:g} | {alg} | {f['strongest']} | {_fmt(f['achieved'], 4)} | "
                f"{_fmt(f['R_star'], 4)} | {_fmt(f['tightness'])} | {_fmt(f['cap'], 4)} | {_fmt(f['cap_tightness'])} | "
                f"{_fmt(f['floor'], 4)} | {_fmt(f['over_floor'])} | {_fmt(f['attack_effect'])} | "
                f"{_fmt(f['certified'], 4)} | {_fmt(f['bracket'])} |"
            )
    return "\n".join([*lines, "", "![frontier](frontier.png)", ""])


@one_writer("redgraf frontier")
def frontier(
    kappas: list[float],
    fractions: list[float],
    algorithms: list[str],
    budget: str = "quick",
    seed: int = 44,
    out: Path = Path("runs/frontier"),
    json_path: Path | None = None,
    learned: bool = False,
    robustness_check: str = "strict",
    overwrite: bool = False,
    console: Console | None = None,
    weights: str = "random",
) -> dict:
    """Run the sweep into ``out`` (a fresh folder, as ``redgraf stress``) with ``weights`` averaging weights;
    returns the JSON payload."""
    import torch

    torch.set_num_threads(1)
    console = console or make_console()
    plan = BUDGETS[budget]
    fresh_folder(out, overwrite, "frontier run")
    points = []
    for kappa in kappas:
        for frac in fractions:
            sc = make_scenario("isotropic", seed=seed, kappa=kappa, alpha_fraction=frac)
            folder = out / f"kappa{kappa:g}_alpha{frac:g}"
            folder.mkdir()
            point = {"kappa": kappa, "alpha_fraction": frac, "alpha": sc.alpha, "filters": {}}
            for alg in algorithms:
                console.rule(f"kappa = {kappa:g}, alpha = {frac:g} / L~ = {sc.alpha:.4g}: {alg}")
                r = stress_one(
                    sc,
                    alg,
                    plan,
                    seed,
                    folder,
                    console,
                    robustness_check,
                    seeds=(0,) if learned else (),
                    weights=weights,
                )
                point["filters"][alg] = {
                    **{k: r[k] for k in FIELDS},
                    "R_star_bound": r["R_star_bound"],
                    "assumptions_hold": r["assumptions_hold"],
                    "anytime_violation": r["anytime_violation"],
                    "violation": r["violation"],
                    "attacks": {n: e["max_dist_xc"] for n, e in {**r["attacks"], **r["found"]}.items()},
                    **({"learned": r["learned"]["max_dist_xc"]["iqm"]} if learned else {}),
                }
            points.append(point)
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
                _fmt(f["tightness"]),
                _fmt(f["cap_tightness"]),
                _fmt(f["over_floor"]),
                _fmt(f["attack_effect"]),
                _fmt(f["certified"], 4),
                _fmt(f["bracket"]),
            )
    console.print(table)
    payload = {"budget": budget, "seed": seed, "weights": weights, "learned": learned, "points": points}
    atomic_write(out / "frontier.json", to_json(payload))  # the results first: a figure cannot lose them
    atomic_write(out / "frontier.md", _markdown(points, algorithms, budget, seed))
    frontier_figure(points, algorithms, out / "frontier.png")
    console.print(f"wrote {out / 'frontier.md'}, {out / 'frontier.json'}, {out / 'frontier.png'}")
    write_json(json_path, payload, console)
    return payload
