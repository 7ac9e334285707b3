"""``redgraf worstcase``: the exact worst case on a small network (``redgraf_env.worstcase``) and every attack scored
against it on the same instance, x[0], weights, horizon and objective.

x[0] is the evaluation protocol's for ``seed`` (``Simulator.init`` with the stream ``redgraf attack`` uses); each
attack plays ``horizon`` steps from it with uniform weights and its own stream from ``seed``; its ``value`` is the
objective after the last step and ``optimality`` = value / optimum (at most 1: a larger one is a bug in the model or
the simulator, reported as a failure).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.agents import ATTACKS, FOUND, LESSONS, PLUGGED, make_attack
from redgraf_env.errors import RunFailedError
from redgraf_env.instance import resolve_scenario
from redgraf_env.io import atomic_write, to_json
from redgraf_env.plotting import save_figure
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator
from redgraf_env.train.output import make_console, one_writer, write_json
from redgraf_env.train.stress import fresh_folder
from redgraf_env.worstcase import WorstCase, replay, worst_case

TOLERANCE = 1e-9
"""No attack may exceed the optimum by more than this (relative)."""


def score_attacks(sc, algorithm: str, x0: np.ndarray, wc: WorstCase, names: list[str], seed: int) -> dict[str, dict]:
    """{name: {"value", "optimality"}} of each attack against ``wc`` (module docstring)."""
    out = {}
    for name in names:
        value = replay(sc, algorithm, x0, make_attack(name), wc.horizon, wc.objective, derive_rng(seed, "attack", name))
        out[name] = {"value": value, "optimality": value / wc.optimum}
    return out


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


@one_writer("redgraf worstcase")
def worstcase(
    algorithm: str,
    scenario: str = "small",
    seed: int = 0,
    horizon: int = 4,
    objective: str = "x_star",
    weights: str = "uniform",
    out: Path = Path("runs/worstcase"),
    json_path: Path | None = None,
    time_limit: float = 600.0,
    attacks: list[str] | None = None,
    overwrite: bool = False,
    scenario_options: dict | None = None,
    robustness_check: str = "strict",
    console: Console | None = None,
) -> dict:
    """Solve the worst case, score ``attacks`` (default: the library, ``box_corner`` and ``coherent``) and write
    ``out/worstcase.json`` and ``out/optimality_<algorithm>.png``; returns the JSON payload."""
    console = console or make_console()
    sc = resolve_scenario(
        scenario, seed, algorithm=algorithm, robustness_check=robustness_check, **(scenario_options or {})
    )
    fresh_folder(out, overwrite, "worst-case run")
    x0 = Simulator(sc, algorithm, weights=weights).init(derive_rng(seed, "init", algorithm)).x[0]
    with console.status(f"{algorithm}: solving the {horizon}-step worst case (n = {sc.n}, F = {sc.F})"):
        wc = worst_case(sc, algorithm, x0, horizon, objective, weights, time_limit)
    scores = score_attacks(sc, algorithm, x0, wc, attacks or [*ATTACKS, *FOUND, *LESSONS, *PLUGGED], seed)
    payload = {
        "algorithm": algorithm,
        "scenario": scenario,
        "seed": seed,
        "n": sc.n,
        "F": sc.F,
        "alpha": sc.alpha,
        "optimum": wc.optimum,
        "upper": wc.upper,
        "status": wc.status,
        "gap": wc.gap,
        "objective": wc.objective,
        "horizon": wc.horizon,
        "weights": wc.weights,
        "seconds": wc.seconds,
        "box": wc.box,
        "eps": wc.eps,
        "sizes": wc.sizes,
        "formulation": wc.formulation,
        "worst_node": wc.node,
        "worst_sign": wc.sign,
        "replay": wc.replay,
        "x0": x0[:, 0],
        "plan": wc.plan.to_json(),
        "attacks": scores,
    }
    atomic_write(out / "worstcase.json", to_json(payload))
    optimality_figure(algorithm, scores, out / f"optimality_{algorithm}.png")
    table = Table(title=f"{algorithm}: {horizon}-step worst case of {objective} on {scenario} (seed {seed})")
    for col in ("attack", "value", "value / optimum"):
        table.add_column(col, justify="right")
    table.add_row("exact optimum", f"{wc.optimum:.6g}", "1")
    for name, s in sorted(scores.items(), key=lambda kv: -kv[1]["value"]):
        table.add_row(name, f"{s['value']:.6g}", f"{s['optimality']:.4f}")
    console.print(table)
    console.print(
        f"{wc.status}; proven gap {wc.gap:.2e}, {wc.seconds:.1f} s, {wc.sizes['binaries']} binaries; the plan replayed "
        f"through the simulator gives {wc.replay:.12g}; wrote {out / 'worstcase.json'}"
    )
    write_json(json_path, payload, console)
    beyond = {n: s["value"] for n, s in scores.items() if s["value"] > wc.optimum * (1 + TOLERANCE)}
    if beyond or abs(wc.replay - wc.optimum) > TOLERANCE * max(1.0, wc.optimum):
        raise RunFailedError(
            f"the model is not the filter: attacks {beyond} exceed the optimum {wc.optimum!r}, or its plan replays to "
            f"{wc.replay!r} (a bug in redgraf_env.worstcase or the simulator)"
        )
    return payload
