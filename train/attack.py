"""``redgraf attack``: every attack on the same instances, steady-state metrics, a ranked table and curves.

The evaluation protocol is the library's (``redgraf_env.evaluation``): steady state = the mean over the last 10% of
the steps of each episode, then mean +- std over episodes; ``ratio_R`` = max_i ||x_i - x_c|| / R* where the theory's
R* applies (for SDMMFD/SDFD, R* uses each episode's final mean y as y[inf]); ``null`` elsewhere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from redgraf_env.agents import ATTACKS, make_attack
from redgraf_env.train.output import make_console, write_json
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import Evaluation, evaluate
from redgraf_env.instance import resolve_scenario
from redgraf_env.rollout import TAIL
from redgraf_env.scenario import Scenario
from redgraf_env.theory import analyse


def attack_names(spec: str) -> list[str]:
    """Comma-separated names; "all" stands for every attack of ``ATTACKS`` (not the white-box attack)."""
    names = []
    for item in (s.strip() for s in spec.split(",") if s.strip()):
        names += list(ATTACKS) if item == "all" else [item]
    if not names:
        raise ConfigurationError("--attack names no attack; give names or 'all'")
    for name in names:
        make_attack(name)  # raises a ConfigurationError naming the choices
    return names


def run_attacks(
    sc: Scenario,
    algorithm: str,
    attacks: list[str],
    episodes: int = 16,
    steps: int = 300,
    seed: int = 44,
    console: Console | None = None,
) -> dict[str, Evaluation]:
    """Evaluate the named attacks on one instance with a progress bar."""
    console = console or make_console()
    results = {}
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(algorithm, total=len(attacks) * steps)
        for name in attacks:
            bar.update(task, description=f"{algorithm}: {name}")
            results[name] = evaluate(
                sc, algorithm, make_attack(name), episodes, steps, seed, progress=lambda n: bar.advance(task, n)
            )
    return results


def ranked_table(algorithm: str, results: dict[str, Evaluation], title: str | None = None) -> Table:
    table = Table(title=title or f"{algorithm}: steady state (last {TAIL:.0%} of steps), mean ± std over episodes")
    for col in ("#", "attack", "max|x_i-x*|", "|xbar-x*|", "max|x_i-x_c|", "/R*", "diameter"):
        table.add_column(col, justify="right", no_wrap=True)
    order = sorted(results.values(), key=lambda e: -np.nanmean(e.per_episode["max_dist"]))
    fmt = lambda s: "n/a" if s is None else f"{s['mean']:.3g}±{s['std']:.1g}"  # noqa: E731
    for rank, ev in enumerate(order, 1):
        s = ev.summary()
        table.add_row(
            str(rank),
            ev.name,
            fmt(s["max_dist"]),
            fmt(s["dist"]),
            fmt(s["max_dist_xc"]),
            fmt(s["ratio_R"]),
            fmt(s["diameter"]),
        )
    return table


def attack_figure(algorithm: str, results: dict[str, Evaluation], path: Path, top: int | None = None) -> Path:
    """Per-attack curves (mean over episodes) of max_i ||x_i - x*|| and max_i ||x_i - x_c||, with 2R* and R*."""
    import matplotlib.pyplot as plt

    order = sorted(results.values(), key=lambda e: -np.nanmean(e.per_episode["max_dist"]))[:top]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for ax, key, label in (
        (axes[0], "max_dist", r"$\max_i \|x_i - x^*\|$"),
        (axes[1], "max_dist_xc", r"$\max_i \|x_i - x_c\|$"),
    ):
        for idx, ev in enumerate(order):
            ax.plot(
                ev.run.metrics[key].mean(axis=1),
                color=f"C{idx % 10}",
                ls="-" if idx < 10 else "--",
                lw=1.2,
                label=ev.name,
            )
        finite_R = np.concatenate([ev.R_star[np.isfinite(ev.R_star)] for ev in order]) if order else np.zeros(0)
        R = float(finite_R.mean()) if finite_R.size else np.nan
        if np.isfinite(R):
            ax.axhline(
                2 * R if key == "max_dist" else R, color="k", ls="--", lw=1, label="2R*" if key == "max_dist" else "R*"
            )
        ax.set_yscale("log")
        ax.set_xlabel("step k")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle(f"{algorithm}: attacks" + ("" if np.isfinite(R) else " (R* does not apply here)"))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def attack_command(
    algorithm: str,
    attacks: str = "all",
    scenario: str = "paper",
    episodes: int = 16,
    steps: int = 300,
    seed: int = 44,
    json_path: Path | None = None,
    plot: Path | None = None,
    robustness_check: str = "strict",
    instance: Path | None = None,
    console: Console | None = None,
) -> dict:
    console = console or make_console()
    names = attack_names(attacks)
    if "whitebox" in names:
        import torch

        torch.set_num_threads(1)  # its search is torch on small tensors: threads only contend on 2 cores
    sc = resolve_scenario(scenario, seed, instance, algorithm=algorithm, robustness_check=robustness_check)
    results = run_attacks(sc, algorithm, names, episodes, steps, seed, console)
    console.print(ranked_table(algorithm, results))
    for ev in results.values():
        if ev.details:
            chosen = ev.details["chosen"]
            console.print(
                f"{ev.name}: search {ev.details['seconds']:.0f} s; played: {chosen['plan']}"
                f"{' (optimised)' if chosen['optimised'] else ' (its starting point)'}; exact scores of the candidates: "
                + ", ".join(
                    f"{c['plan']}{'*' if c['optimised'] else ''} {c['exact_max_dist']:.3f}"
                    for c in ev.details["candidates"]
                )
            )
    theory = analyse(sc, algorithm).to_dict()
    if theory["R_star"] is None:
        console.print(theory["reason"])
    if plot is not None:
        console.print(f"wrote {attack_figure(algorithm, results, plot / f'attacks_{algorithm}.png')}")
    payload = {
        "algorithm": algorithm,
        "scenario": sc.name,
        "instance": None if instance is None else str(instance),
        "seed": seed,
        "episodes": episodes,
        "steps": steps,
        "attacks": {name: ev.summary() for name, ev in results.items()},
        "search": {name: ev.details for name, ev in results.items() if ev.details},
        "theory": theory,
    }
    write_json(json_path, payload, console)
    return payload
