"""``redgraf graph``: a scenario's communication graph, its certified robustness and what each algorithm needs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.algorithms import ALGORITHMS
from redgraf_env.instance import resolve_scenario
from redgraf_env.robustness import robustness
from redgraf_env.train.output import make_console, write_json

NEEDS = [a for a in ALGORITHMS.values() if a.robustness_needed is not None]


def graph_report(
    scenario: str = "paper",
    seed: int = 44,
    time_limit: float = 120.0,
    json_path: Path | None = None,
    plot: Path | None = None,
    console: Console | None = None,
    instance: Path | None = None,
    **overrides,
) -> dict:
    console = console or make_console()
    sc = resolve_scenario(scenario, seed, instance, **overrides)
    g = sc.graph
    deg = g.in_degree
    with console.status(f"certifying the robustness of the {scenario} graph (seed {seed}, limit {time_limit:g} s)"):
        rob = robustness(g, time_limit=time_limit, target=max(a.robustness_needed(sc.d, sc.F) for a in NEEDS))
    console.print(
        f"[bold]{scenario}[/] graph, seed {seed}: N = {g.n}, {int(g.adjacency.sum())} directed edges "
        f"({'undirected' if g.undirected else 'directed'}), in-degree min {deg.min()} / mean {deg.mean():.1f} / "
        f"max {deg.max()}, Byzantine {np.flatnonzero(sc.byzantine).tolist()} (F = {sc.F})"
    )
    exact = f"exactly {rob.lower}" if rob.exact else f"between {rob.lower} and {rob.upper}"
    console.print(f"robustness: {exact} ({rob.method}, {rob.seconds:.1f} s); " + "; ".join(rob.notes))
    table = Table(title="robustness the theory needs")
    for col in ("algorithm", "needed", "holds", "condition"):
        table.add_column(col)
    requirements = {}
    for alg in NEEDS:
        need = alg.robustness_needed(sc.d, sc.F)
        holds = rob.holds(need)
        requirements[alg.name] = {"needed": need, "holds": holds}
        mark = {True: "[green]yes[/]", False: "[red]no[/]", None: "[yellow]uncertified[/]"}[holds]
        table.add_row(alg.name, str(need), mark, alg.robustness_condition)
    console.print(table)
    if plot is not None:
        from redgraf_env.plotting import network_figure, save_figure

        save_figure(network_figure(sc, title=f"{scenario} graph, seed {seed}: {exact}-robust"), plot, dpi=120)
        console.print(f"wrote {plot}")
    payload = {
        "scenario": scenario,
        "seed": seed,
        "n": g.n,
        "edges": int(g.adjacency.sum()),
        "in_degree": {"min": int(deg.min()), "mean": float(deg.mean()), "max": int(deg.max())},
        "byzantine": np.flatnonzero(sc.byzantine).tolist(),
        "robustness": rob.to_dict(),
        "requirements": requirements,
    }
    write_json(json_path, payload, console)
    return payload
