"""``redgraf graph``: an instance's communication graph, its certified robustness and what each algorithm needs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rich.console import Console

from redgraf_env.algorithms import ALGORITHMS
from redgraf_env.robustness import Robustness, robustness
from redgraf_env.scenario import Scenario
from redgraf_env.train.output import quiet_console
from redgraf_env.train.specs import InstanceRef

NEEDS = [a for a in ALGORITHMS.values() if a.robustness_needed is not None]


@dataclass(frozen=True)
class GraphResult:
    """``redgraf graph``'s results: ``payload`` (its JSON), the ``scenario`` and its certified ``robustness``;
    ``label`` names the instance ("paper graph, seed 44", or the instance file's name)."""

    payload: dict
    scenario: Scenario
    robustness: Robustness
    label: str


def graph(where: InstanceRef, time_limit: float = 120.0, console: Console | None = None) -> GraphResult:
    """Certify the robustness of ``where``'s graph (``redgraf_env.robustness``, within ``time_limit`` seconds) and
    whether it meets what each filter's theorem needs. Silent without a ``console``."""
    console = console or quiet_console()
    sc = where.resolve()
    label = f"{where.scenario} graph, seed {where.seed}" if where.instance is None else f"{where.instance} graph"
    g = sc.graph
    deg = g.in_degree
    with console.status(f"certifying the robustness of the {label} (limit {time_limit:g} s)"):
        rob = robustness(g, time_limit=time_limit, target=max(a.robustness_needed(sc.d, sc.F) for a in NEEDS))
    requirements = {}
    for alg in NEEDS:
        need = alg.robustness_needed(sc.d, sc.F)
        requirements[alg.name] = {"needed": need, "holds": rob.holds(need)}
    payload = {
        "scenario": where.scenario if where.instance is None else sc.name,
        "seed": where.seed,
        "n": g.n,
        "edges": int(g.adjacency.sum()),
        "in_degree": {"min": int(deg.min()), "mean": float(deg.mean()), "max": int(deg.max())},
        "byzantine": np.flatnonzero(sc.byzantine).tolist(),
        "robustness": rob.to_dict(),
        "requirements": requirements,
    }
    return GraphResult(payload, sc, rob, label)
