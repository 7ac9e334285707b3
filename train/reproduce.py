"""``redgraf reproduce``: the experiment of Section 6 (Figure 3), rounds run as one batch."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import Progress

from redgraf_env.checks import check_setup
from redgraf_env.instance import load_reference
from redgraf_env.rollout import rollout
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator, random_messages
from redgraf_env.theory import analyse
from redgraf_env.train.output import quiet_console
from redgraf_env.train.specs import InstanceRef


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


@dataclass(frozen=True)
class ReproduceResult:
    """``redgraf reproduce``'s results: ``payload`` (its JSON), every run's metric ``curves`` per alpha and algorithm,
    the authors' per-step results where the instance file carries them (``theirs``, per algorithm), the attack-free
    reference ``min_local`` and the instance's ``label``."""

    payload: dict
    curves: dict[str, dict[str, dict[str, np.ndarray]]]
    theirs: dict[str, dict[str, np.ndarray]]
    min_local: dict
    label: str


def reproduce(
    where: InstanceRef,
    alphas: list[float],
    rounds: int = 4,
    steps: int = 300,
    algorithms: list[str] | None = None,
    weights: str = "random",
    trace: Path | None = None,
    fresh_init: bool = False,
    console: Console | None = None,
) -> ReproduceResult:
    """Run every (alpha, algorithm) on ``rounds`` copies of the instance ``where`` under the paper's random attack
    (streams from ``where.seed``); ``redgraf_env.train.report.reproduce`` renders the tables and figures.

    When an instance file carries initial states the rounds start from them (cycled when ``rounds`` is larger)
    unless ``fresh_init``, and when it carries the authors' per-step results (``load_reference``) ours are compared
    with theirs at the file's alpha. Each algorithm's robustness assumption is checked first
    (``where.robustness_check``). ``trace``: a folder for the first alpha's full trajectories. Silent without a
    ``console``."""
    seed, scenario, instance = where.seed, where.scenario, where.instance
    console = console or quiet_console()
    algorithms = algorithms or ["sdmmfd", "sdfd", "cwtm", "rvo"]
    base = where.resolve()
    reference = load_reference(instance) if instance is not None else None
    label = f"instance {base.name}" if instance is not None else f"{scenario} scenario, seed {seed}"
    from_file = base.x0 is not None and not fresh_init
    for alg in algorithms:
        check_setup(base, alg, where.robustness_check)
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
                start = sim.start(base.initial_x(rounds), base.y0) if from_file else None
                run = rollout(
                    sim,
                    random_messages,
                    steps,
                    derive_rng(seed, alg, key),
                    state=start,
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
    compared = {}
    if reference is not None and base.alpha in alphas:
        key = f"{base.alpha:g}"
        compared[key] = {
            alg: compare_final(curves[key][alg], reference[alg], steps) for alg in algorithms if alg in reference
        }
    payload = {
        "settings": {
            "scenario": scenario if instance is None else None,
            "instance": None if instance is None else str(instance),
            "initial_states": "from the instance" if from_file else "drawn",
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
        "reference": compared,
    }
    theirs = {alg: reference[alg] for key in compared for alg in compared[key]}
    return ReproduceResult(payload, curves, theirs, base.min_local, label)


def compare_final(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray], steps: int) -> dict:
    """Ours against the authors' at step k = min(steps, their last): per metric, each side's mean and 10th/90th
    percentiles over rounds, whether our mean lies within their 10-90 range, and a two-sided Mann-Whitney p."""
    from scipy.stats import mannwhitneyu

    k = min(steps, len(theirs["dist"]) - 1)
    out: dict = {"k": k}
    for metric in ("dist", "gap", "diameter"):
        a, b = ours[metric][k], theirs[metric][k]
        lo, hi = np.percentile(b, [10, 90])
        out[metric] = {
            "ours": {"mean": float(a.mean()), "p10": float(np.percentile(a, 10)), "p90": float(np.percentile(a, 90))},
            "theirs": {"mean": float(b.mean()), "p10": float(lo), "p90": float(hi)},
            "rounds": [int(a.size), int(b.size)],
            "within_their_10_90": bool(lo <= a.mean() <= hi),
            "mann_whitney_p": float(mannwhitneyu(a, b).pvalue),
        }
    return out
