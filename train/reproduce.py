"""``redgraf reproduce``: the experiment of Section 6 (Figure 3), rounds run as one batch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from redgraf_env.train.output import make_console, write_json
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from redgraf_env.plotting import convergence_figure
from redgraf_env.robustness import check_robustness
from redgraf_env.rollout import rollout
from redgraf_env.scenario import make_scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator, random_messages
from redgraf_env.theory import analyse


def _summary(values: np.ndarray) -> dict[str, float]:
    return {"mean": float(values.mean()), "std": float(values.std())}


def _trace(path: Path, sim: Simulator, run, algorithm: str, weights: str) -> None:
    """Write round 0 in the documented trace format (dense N x N messages, NaN where nothing was sent)."""
    net, scenario = sim.net, sim.net.scenarios[0]
    traj = run.trajectory

    def dense(msgs: np.ndarray) -> np.ndarray:
        t = msgs.shape[0]
        out = np.full((t, net.n, net.n, net.d), np.nan)
        b_slot = net.byzantine_slot[0, :, 1:]
        recv, slot = np.nonzero(b_slot)
        send = net.in_neighbours[0, :, 1:][recv, slot]
        out[:, recv, send] = msgs[:, 0, recv, slot]
        return out

    arrays = {
        "adjacency": scenario.graph.adjacency.astype(np.int8),
        "byzantine": scenario.byzantine,
        "Q": scenario.functions.Q,
        "b": scenario.functions.b,
        "alpha": np.float64(sim.alpha),
        "F": np.int64(scenario.F),
        "algorithm": np.str_(algorithm),
        "weights": np.str_(weights),
        "x": traj["x"][:, 0],
        "msg_x": dense(traj["msg_x"]),
    }
    if sim.has_y:
        arrays["y"] = traj["y"][:, 0]
        arrays["msg_y"] = dense(traj["msg_y"])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


def reproduce(
    alphas: list[float],
    seed: int = 44,
    rounds: int = 4,
    steps: int = 300,
    algorithms: list[str] | None = None,
    weights: str = "random",
    scenario: str = "paper",
    out: Path | None = Path("runs/reproduce"),
    json_path: Path | None = None,
    trace: Path | None = None,
    robustness_check: str = "strict",
    console: Console | None = None,
) -> dict:
    """Run every (alpha, algorithm) on ``rounds`` copies of one instance; return the JSON-shaped results.

    Each algorithm's robustness assumption is checked first (``robustness_check`` "strict" or "warn")."""
    console = console or make_console()
    algorithms = algorithms or ["sdmmfd", "sdfd", "cwtm", "rvo"]
    base = make_scenario(scenario, seed=seed)
    for alg in algorithms:
        check_robustness(base.graph, alg, base.d, base.F, strict=robustness_check == "strict")
    results: dict[str, dict] = {}
    curves: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    theories: dict[str, dict] = {}
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("reproducing", total=len(alphas) * len(algorithms) * steps)
        for alpha in alphas:
            key = f"{alpha:g}"
            results[key], curves[key], theories[key] = {}, {}, {}
            for alg in algorithms:
                progress.update(task, description=f"{alg} alpha={key}")
                sim = Simulator([base.with_alpha(alpha)] * rounds, alg, weights=weights)
                record = trace is not None and alpha == alphas[0]
                run = rollout(
                    sim,
                    random_messages,
                    steps,
                    derive_rng(seed, alg, key),
                    record=record,
                    progress=lambda n: progress.advance(task, n),
                )
                final = {m: run.metrics[m][-1] for m in ("dist", "gap", "diameter")}
                results[key][alg] = {m: _summary(v) for m, v in final.items()}
                curves[key][alg] = run.metrics
                y_inf = run.final.y[:, sim.net.regular[0]].mean(axis=(0, 1)) if sim.has_y else None
                theories[key][alg] = analyse(base, alg, alpha, y_inf=y_inf).to_dict()
                if record:
                    _trace(trace / f"{alg}.npz", sim, run, alg, weights)
    payload = {
        "settings": {
            "scenario": scenario,
            "seed": seed,
            "rounds": rounds,
            "steps": steps,
            "alphas": alphas,
            "algorithms": algorithms,
            "weights": weights,
            "byzantine": np.flatnonzero(base.byzantine).tolist(),
        },
        "results": results,
        "min_local": base.min_local,
        "theory": theories,
    }
    _print_table(console, payload)
    if out is not None:
        for key, per_alg in curves.items():
            path = convergence_figure(
                per_alg,
                f"{scenario} scenario, seed {seed}, alpha = {key} ({rounds} rounds, random attack)",
                out / f"reproduce_alpha{key}.png",
                reference=base.min_local,
            )
            console.print(f"wrote {path}")
    write_json(json_path, payload, console)
    return payload


def _print_table(console: Console, payload: dict) -> None:
    s = payload["settings"]
    table = Table(
        title=f"Final step (k = {s['steps']}), mean ± std over {s['rounds']} rounds, {s['scenario']} "
        f"seed {s['seed']}, Byzantine {s['byzantine']}"
    )
    for col in ("alpha", "algorithm", "||xbar - x*||", "f(xbar) - f*", "diameter", "R*"):
        table.add_column(col, justify="left" if col == "algorithm" else "right")
    notes = {}
    for key, per_alg in payload["results"].items():
        for alg, r in per_alg.items():
            th = payload["theory"][key][alg]
            if th["R_star"] is None:
                notes[f"{alg}, alpha {key}"] = th["reason"]
            rstar = f"{th['R_star']:.4g}" if th["R_star"] is not None else "n/a*"
            table.add_row(
                key, alg, *(f"{r[m]['mean']:.4f} ± {r[m]['std']:.4f}" for m in ("dist", "gap", "diameter")), rstar
            )
    ml = payload["min_local"]
    table.add_row("", "min_local", f"{ml['dist']:.4f}", f"{ml['gap']:.4f}", "", "", style="dim")
    console.print(table)
    for where, why in notes.items():
        console.print(f"* {where}: {why}")
