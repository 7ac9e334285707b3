"""``redgraf compare``: every algorithm against the attack library on one instance, so that "which aggregator is most
robust here?" has a one-command answer.

Each (algorithm, attack) is evaluated with the library's protocol (``redgraf_env.evaluation``: steady max_i
||x_i - x*||, the mean over the last 10% of the steps, then over the episodes, every attack on the same x[0] and weight
streams). An algorithm's robustness is its worst case over the attacks (lower is more robust); the table ranks by it
and also gives the attack-free figure (``none``), the paper's random attack and, where the paper's theorem covers the
algorithm, the a-priori R* ("no bound" where it does not, "n/a here" where its assumptions fail on the instance). With ``learned`` > 0 a PPO attacker (``redgraf train``, the residual default
over the algorithm's strongest formula attack) is trained per algorithm and joins the attacks. An algorithm whose graph
condition fails on the instance (its in-degree condition, or the robustness the theory assumes unless
``--allow-weak-graph``) is reported as skipped, with the condition.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.algorithms import ALGORITHMS, get_algorithm
from redgraf_env.checks import check_setup
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.instance import resolve_scenario
from redgraf_env.plotting import save_figure
from redgraf_env.theory import analyse
from redgraf_env.train.attack import attack_names, run_attacks
from redgraf_env.train.output import make_console, write_json


def compare(
    algorithms: list[str] | None = None,
    attacks: str = "all",
    scenario: str = "paper",
    episodes: int = 16,
    steps: int = 300,
    seed: int = 44,
    json_path: Path | None = None,
    plot: Path | None = None,
    learned: int = 0,
    out: Path = Path("runs/compare"),
    robustness_check: str = "strict",
    instance: Path | None = None,
    console: Console | None = None,
    scenario_options: dict | None = None,
) -> dict:
    """The comparison (module docstring); returns the JSON payload {"algorithms": {name: {...}}, "ranking": [...]}."""
    console = console or make_console()
    algorithms = list(ALGORITHMS) if algorithms is None else algorithms
    names = attack_names(attacks)
    rows, skipped = {}, {}
    for alg in algorithms:
        try:
            sc = resolve_scenario(scenario, seed, instance, **(scenario_options or {}))
            rob = check_setup(sc, alg, robustness_check)
        except ConfigurationError as err:  # its graph condition fails here: reported, not run
            skipped[alg] = str(err)
            console.print(f"[yellow]{alg} skipped[/]: {err}")
            continue
        results = run_attacks(sc, alg, names, episodes, steps, seed, console)
        figures = {name: ev.mean("max_dist") for name, ev in results.items()}
        if learned:
            figures["learned"] = _learned(
                sc, alg, figures, learned, episodes, steps, seed, out, console, instance, scenario_options or {}
            )
        worst = max(figures, key=figures.get)
        accuracy = {name: ev.mean("accuracy") for name, ev in results.items() if "accuracy" in ev.per_episode}
        theory, facts = analyse(sc, alg), get_algorithm(alg)
        assumed = rob is None or rob.holds(facts.robustness_needed(sc.d, sc.F)) is True  # the graph the theorem needs
        rows[alg] = {
            "worst": figures[worst],
            "worst_attack": worst,
            "none": figures.get("none"),
            "random": figures.get("random"),
            "R_star_bound": theory.R_star_bound if assumed else None,
            "bound": "no bound" if facts.gamma is None else "n/a here",
            "attacks": figures,
        }
        if accuracy:  # a learning task: the model xbar's test accuracy, attack-free and at its lowest over attacks
            lowest = min(accuracy, key=accuracy.get)
            rows[alg] |= {"accuracy": accuracy, "accuracy_lowest": accuracy[lowest], "accuracy_lowest_by": lowest}
    if not rows:
        raise ConfigurationError(f"no algorithm can run on {scenario}: {skipped}")
    ranking = sorted(rows, key=lambda a: rows[a]["worst"])
    payload = {
        "scenario": scenario,
        "scenario_options": scenario_options or {},
        "instance": None if instance is None else str(instance),
        "seed": seed,
        "episodes": episodes,
        "steps": steps,
        "metric": "steady max_i ||x_i - x*||",
        "ranking": ranking,
        "algorithms": rows,
        "skipped": skipped,
    }
    console.print(_table(payload))
    if plot is not None:
        console.print(f"wrote {compare_figure(payload, plot / 'compare.png')}")
    write_json(json_path, payload, console)
    return payload


def _learned(sc, alg, figures, timesteps, episodes, steps, seed, out, console, instance, options) -> float:
    """A PPO attacker of ``timesteps`` steps against ``alg`` (residual over its strongest formula attack)."""
    from redgraf_env.agents import load
    from redgraf_env.agents.registry import RESIDUAL_BASES
    from redgraf_env.train.train import eval_every, scenario_overrides, train

    base = max((n for n in RESIDUAL_BASES if n in figures), key=figures.get, default=None)
    if base is None:
        raise ConfigurationError("--learned needs at least one formula attack among --attack (e.g. all)")
    folder = out / alg
    train(
        alg,
        "ppo",
        sc.name,
        timesteps,
        seed=0,
        out=folder,
        instance_seed=sc.seed,
        instance=instance,
        progress_bar=False,
        console=console,
        overrides={"env.base_attack": base, **eval_every(timesteps), **scenario_overrides(options)},
        overwrite=True,
    )
    return evaluate(sc, alg, load(folder), episodes, steps, seed).mean("max_dist")


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"


def _table(payload: dict) -> Table:
    table = Table(title=f"{payload['scenario']}: {payload['metric']} by algorithm (ranked: most robust first)")
    learning = any("accuracy" in r for r in payload["algorithms"].values())
    extra = ("test acc. none", "lowest (by)") if learning else ()
    for col in ("#", "algorithm", "worst case", "by", "none", "random", "R* (a priori)", *extra):
        table.add_column(col, justify="right", no_wrap=True)
    for rank, alg in enumerate(payload["ranking"], 1):
        r = payload["algorithms"][alg]
        bound = _fmt(r["R_star_bound"]) if r["R_star_bound"] is not None else r["bound"]
        acc = (
            (_fmt(r["accuracy"].get("none")), f"{r['accuracy_lowest']:.3g} ({r['accuracy_lowest_by']})")
            if learning
            else ()
        )
        table.add_row(
            str(rank), alg, _fmt(r["worst"]), r["worst_attack"], _fmt(r["none"]), _fmt(r["random"]), bound, *acc
        )
    for alg, why in payload["skipped"].items():
        table.add_row("-", alg, "skipped", why.split(";")[0][:60], "", "", "", *[""] * len(extra))
    return table


def compare_figure(payload: dict, path: Path) -> Path:
    """A heat map of log10 steady max_i ||x_i - x*|| (algorithms ranked as the table x attacks), each cell labelled,
    the colours capped at the 90th percentile of the cells."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algs = payload["ranking"]
    attacks = list(payload["algorithms"][algs[0]]["attacks"])
    grid = np.array([[payload["algorithms"][a]["attacks"][k] for k in attacks] for a in algs])
    fig, ax = plt.subplots(figsize=(1.0 + 0.62 * len(attacks), 1.2 + 0.42 * len(algs)))
    logs = np.log10(grid)
    top = float(np.percentile(logs, 90))  # a diverging algorithm (DGD) would otherwise wash out every other cell
    image = ax.imshow(logs, cmap="magma_r", aspect="auto", vmax=top)
    for (i, j), v in np.ndenumerate(grid):
        dark = image.norm(min(np.log10(v), top)) > 0.55
        ax.text(j, i, f"{v:.2g}", ha="center", va="center", fontsize=7, color="w" if dark else "k")
    ax.set_xticks(range(len(attacks)), attacks, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(algs)), algs, fontsize=8)
    fig.colorbar(image, ax=ax, label=r"$\log_{10}$ steady $\max_i \|x_i - x^*\|$ (capped at the 90th percentile)")
    ax.set_title(f"{payload['scenario']}: every algorithm x every attack (rows: most robust first)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
