"""``redgraf reproduce``: the experiment of Section 6 (Figure 3), rounds run as one batch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from redgraf_env.checks import check_setup
from redgraf_env.instance import load_reference, resolve_scenario
from redgraf_env.plotting import convergence_figure
from redgraf_env.rollout import rollout
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator, random_messages
from redgraf_env.theory import analyse
from redgraf_env.train.output import make_console, write_json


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
    instance: Path | None = None,
    fresh_init: bool = False,
    console: Console | None = None,
    scenario_options: dict | None = None,
) -> dict:
    """Run every (alpha, algorithm) on ``rounds`` copies of one instance; return the JSON-shaped results.

    ``instance``: an instance file instead of the named scenario; when it carries initial states the rounds start
    from them (cycled when ``rounds`` is larger) unless ``fresh_init``, and when it carries the authors' per-step
    results (``load_reference``) ours are compared with theirs at the file's alpha. Each algorithm's robustness
    assumption is checked first (``robustness_check`` "strict" or "warn")."""
    console = console or make_console()
    algorithms = algorithms or ["sdmmfd", "sdfd", "cwtm", "rvo"]
    base = resolve_scenario(scenario, seed=seed, instance=instance, **(scenario_options or {}))
    reference = load_reference(instance) if instance is not None else None
    label = f"instance {base.name}" if instance is not None else f"{scenario} scenario, seed {seed}"
    from_file = base.x0 is not None and not fresh_init
    for alg in algorithms:
        check_setup(base, alg, robustness_check)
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
    _print_table(console, payload)
    if compared:
        _print_comparison(console, payload)
    if out is not None:
        for key, per_alg in curves.items():
            theirs = {alg: reference[alg] for alg in compared.get(key, {})}
            path = convergence_figure(
                per_alg,
                f"{label}, alpha = {key} ({rounds} rounds, random attack"
                + (", dashed: the authors' code)" if theirs else ")"),
                out / f"reproduce_alpha{key}.png",
                reference=base.min_local,
                overlay=theirs,
                overlay_name="authors' code",
            )
            console.print(f"wrote {path}")
    write_json(json_path, payload, console)
    return payload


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


def _print_comparison(console: Console, payload: dict) -> None:
    for key, per_alg in payload["reference"].items():
        first = next(iter(per_alg.values()))
        rounds = first["dist"]["rounds"]
        table = Table(
            title=f"alpha {key}, k = {first['k']}: ours ({rounds[0]} rounds) against the authors' code ({rounds[1]} "
            "rounds) on the same instance: mean [10th, 90th percentile], Mann-Whitney p"
        )
        table.add_column("algorithm")
        for metric in ("dist", "gap", "diameter"):
            table.add_column(f"{metric}: ours", justify="right")
            table.add_column("theirs", justify="right")
            table.add_column("p", justify="right")
        fmt = lambda s: f"{s['mean']:.4f} [{s['p10']:.4f}, {s['p90']:.4f}]"  # noqa: E731
        for alg, c in per_alg.items():
            cells = []
            for metric in ("dist", "gap", "diameter"):
                m = c[metric]
                inside = "" if m["within_their_10_90"] else " [red](outside)[/]"
                cells += [fmt(m["ours"]) + inside, fmt(m["theirs"]), f"{m['mann_whitney_p']:.2g}"]
            table.add_row(alg, *cells)
        console.print(table)


def _print_table(console: Console, payload: dict) -> None:
    s = payload["settings"]
    where = f"instance {s['instance']}" if s["instance"] else f"{s['scenario']} seed {s['seed']}"
    table = Table(
        title=f"Final step (k = {s['steps']}), mean ± std over {s['rounds']} rounds, {where}, initial states "
        f"{s['initial_states']}, Byzantine {s['byzantine']}"
    )
    for col in ("alpha", "algorithm", "||xbar - x*||", "f(xbar) - f*", "diameter", "R* (run's x_c)", "R* bound"):
        table.add_column(col, justify="left" if col == "algorithm" else "right")
    notes = {}
    for key, per_alg in payload["results"].items():
        for alg, r in per_alg.items():
            th = payload["theory"][key][alg]
            if th["R_star"] is None:
                notes[f"{alg}, alpha {key}"] = th["reason"]
            rstar = f"{th['R_star']:.4g}" if th["R_star"] is not None else "n/a*"
            bound = f"{th['R_star_bound']:.4g}" if th["R_star_bound"] is not None else "n/a*"
            table.add_row(
                key,
                alg,
                *(f"{r[m]['mean']:.4f} ± {r[m]['std']:.4f}" for m in ("dist", "gap", "diameter")),
                rstar,
                bound,
            )
    ml = payload["min_local"]
    table.add_row("", "min_local", f"{ml['dist']:.4f}", f"{ml['gap']:.4f}", "", "", "", style="dim")
    console.print(table)
    console.print(
        "R* (run's x_c): x_c = c*, or y\\[inf] estimated by the regular nodes' final mean y over the rounds (SDFD/SDMMFD);"
        " R* bound: the a-priori figure from Lemma 'lem: radius-c''s r_c <= (sqrt(d) + 1) r*"
    )
    for where, why in notes.items():
        console.print(f"* {where}: {why}")
