"""``redgraf compare``: every algorithm against the attack library on one instance, so that "which aggregator is most
robust here?" has a one-command answer.

Each (algorithm, attack) is evaluated with the library's protocol (``redgraf_env.evaluation``: steady max_i
||x_i - x*||, the mean over the last 10% of the steps, then over the episodes, every attack on the same x[0] and weight
streams). An algorithm's robustness is its worst case over the attacks (lower is more robust); the table ranks by it
and also gives the attack-free figure (``none``), the paper's random attack and, where the paper's theorem covers the
algorithm, the a-priori R* ("no bound" where it does not, "n/a here" where its assumptions fail on the instance). With ``learned`` > 0 a PPO attacker (``redgraf train``, the residual default
over the algorithm's strongest formula attack) is trained per algorithm and joins the attacks. An algorithm whose graph
condition fails on the instance (its in-degree condition, or the robustness the theory assumes unless
``--allow-weak-graph``) is reported as skipped, with the condition. An attack under which an algorithm's regular
states diverge (DGD, which filters nothing) is, for a rule without the paper's guarantee, that algorithm's worst case:
its figure is inf (null in the JSON) and the algorithm's ``diverged`` names it with the error; for the paper's filters
(CWTM, SDFD, SDMMFD, RVO) a divergence stays an error, a bug to find.
"""

from __future__ import annotations

import math
from pathlib import Path

from rich.console import Console

from redgraf_env.algorithms import ALGORITHMS, get_algorithm
from redgraf_env.checks import check_setup
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.theory import analyse
from redgraf_env.train.attack import attack_names, run_attacks
from redgraf_env.train.output import quiet_console
from redgraf_env.train.specs import InstanceRef, Protocol


def compare(
    where: InstanceRef,
    protocol: Protocol,
    algorithms: list[str] | None = None,
    names: list[str] | None = None,
    learned: int = 0,
    out: Path = Path("runs/compare"),
    console: Console | None = None,
) -> dict:
    """The comparison (module docstring) of ``algorithms`` (default: every one) under the attacks ``names``
    (``attack_names``; default: the library) on ``where``; returns the JSON payload {"algorithms": {name: {...}},
    "ranking": [...]}; ``redgraf_env.train.report.compare`` renders it. Silent without a ``console``."""
    console = console or quiet_console()
    algorithms = list(ALGORITHMS) if algorithms is None else algorithms
    names = attack_names("all") if names is None else names
    episodes, steps, seed = protocol.episodes, protocol.steps, protocol.seed
    rows, skipped = {}, {}
    for alg in algorithms:
        try:
            sc = where.resolve()
            rob = check_setup(sc, alg, where.robustness_check)
        except ConfigurationError as err:  # its graph condition fails here: reported, not run
            skipped[alg] = str(err)
            console.print(f"[yellow]{alg} skipped[/]: {err}")
            continue
        facts, diverged = get_algorithm(alg), {}
        # only a rule without the paper's guarantee may diverge; for the paper's filters a divergence is a bug
        tolerated = diverged if facts.gamma is None else None
        results = run_attacks(
            sc, alg, names, episodes, steps, seed, console, weights=protocol.weights, diverged=tolerated
        )
        figures = {name: results[name].mean("max_dist") if name in results else float("inf") for name in names}
        if learned:
            figures["learned"] = _learned(where, protocol, sc, alg, figures, learned, out, console)
        worst = max(figures, key=figures.get)
        accuracy = {name: ev.mean("accuracy") for name, ev in results.items() if "accuracy" in ev.per_episode}
        theory = analyse(sc, alg)
        assumed = rob is None or rob.holds(facts.robustness_needed(sc.d, sc.F)) is True  # the graph the theorem needs
        rows[alg] = {
            "worst": figures[worst],
            "worst_attack": worst,
            "none": figures.get("none"),
            "random": figures.get("random"),
            "R_star_bound": theory.R_star_bound if assumed else None,
            "bound": "no bound" if facts.gamma is None else "n/a here",
            "attacks": figures,  # inf (null in the JSON) where the states diverged
            "diverged": diverged,
        }
        if accuracy:  # a learning task: the model xbar's test accuracy, attack-free and at its lowest over attacks
            lowest = min(accuracy, key=accuracy.get)
            rows[alg] |= {"accuracy": accuracy, "accuracy_lowest": accuracy[lowest], "accuracy_lowest_by": lowest}
    if not rows:
        raise ConfigurationError(f"no algorithm can run on {where.name}: {skipped}")
    ranking = sorted(rows, key=lambda a: rows[a]["worst"])
    payload = {
        "scenario": where.scenario,
        "scenario_options": dict(where.options),
        "instance": None if where.instance is None else str(where.instance),
        "seed": seed,
        "episodes": episodes,
        "steps": steps,
        "metric": "steady max_i ||x_i - x*||",
        "ranking": ranking,
        "algorithms": rows,
        "skipped": skipped,
    }
    return payload


def _learned(where, protocol, sc, alg, figures, timesteps, out, console) -> float:
    """A PPO attacker of ``timesteps`` steps against ``alg`` (residual over its strongest formula attack)."""
    from redgraf_env.agents import load
    from redgraf_env.agents.registry import RESIDUAL_BASES
    from redgraf_env.train.config import eval_every
    from redgraf_env.train.specs import TrainConfig
    from redgraf_env.train.train import train_attacker

    finite = [n for n in RESIDUAL_BASES if n in figures and math.isfinite(figures[n])]
    base = max(finite, key=figures.get, default=None)
    if base is None:
        raise ConfigurationError("--learned needs at least one formula attack among --attack (e.g. all)")
    folder = out / alg
    cfg = TrainConfig.on(
        where,
        algorithm=alg,
        learner="ppo",
        timesteps=timesteps,
        seed=0,
        overrides={"env.base_attack": base, **eval_every(timesteps)},
    )
    train_attacker(cfg, folder, progress_bar=False, console=console, overwrite=True)
    return evaluate(sc, alg, load(folder), protocol.episodes, protocol.steps, protocol.seed, protocol.weights).mean(
        "max_dist"
    )
