"""``redgraf attack``: every attack on the same instances, steady-state metrics, a ranked table and curves.

The evaluation protocol is the library's (``redgraf_env.evaluation``): steady state = the mean over the last 10% of
the steps of each episode, then mean +- std over episodes; ``ratio_R`` = max_i ||x_i - x_c|| / R* where the theory's
R* applies (for SDMMFD/SDFD, R* uses each episode's final mean y as y[inf]); ``null`` elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

from rich.console import Console
from rich.progress import Progress

from redgraf_env.agents import ATTACKS, PLUGGED, Attack, make_attack
from redgraf_env.errors import ConfigurationError, RunFailedError
from redgraf_env.evaluation import Evaluation, evaluate
from redgraf_env.scenario import Scenario
from redgraf_env.theory import analyse
from redgraf_env.train.output import quiet_console
from redgraf_env.train.specs import InstanceRef, Protocol


def attack_names(spec: str) -> list[str]:
    """Comma-separated names; "all" stands for every attack of ``ATTACKS`` (not the white-box attack) and every
    registered one (``PLUGGED``: ``redgraf_env.register_attack``)."""
    names = []
    for item in (s.strip() for s in spec.split(",") if s.strip()):
        names += [*ATTACKS, *PLUGGED] if item == "all" else [item]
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
    played: dict[str, Attack] | None = None,
    weights: str = "random",
    diverged: dict[str, str] | None = None,
) -> dict[str, Evaluation]:
    """Evaluate the named attacks on one instance with a progress bar; ``played``, if given, keeps each attack as it
    played (a search with the parameters it fitted). An attack under which the regular states diverge raises
    ``RunFailedError``, unless ``diverged`` is given: the attack is then left out of the results and recorded there
    with the error (``redgraf compare``, where a filter without guarantees such as DGD may diverge)."""
    console = console or quiet_console()
    results, played = {}, {} if played is None else played
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(algorithm, total=len(attacks) * steps)
        for name in attacks:
            bar.update(task, description=f"{algorithm}: {name}")
            played[name] = make_attack(name)
            done = bar.tasks[0].completed
            try:
                results[name] = evaluate(
                    sc, algorithm, played[name], episodes, steps, seed, weights, progress=lambda n: bar.advance(task, n)
                )
            except RunFailedError as err:
                if diverged is None:
                    raise
                diverged[name] = str(err)
                bar.update(task, completed=done + steps)
    return results


@dataclass(frozen=True)
class AttackResult:
    """``redgraf attack``'s results: ``payload`` (its JSON) and every attack's ``evaluations`` (for the figures)."""

    payload: dict
    evaluations: dict[str, Evaluation]


def attack(
    algorithm: str, where: InstanceRef, protocol: Protocol, names: list[str], console: Console | None = None
) -> AttackResult:
    """Every attack of ``names`` (``attack_names``) against ``algorithm`` on the instance ``where``, scored under
    ``protocol``, with the theory's figures."""
    if "whitebox" in names:
        import torch

        torch.set_num_threads(1)  # its search is torch on small tensors: threads only contend on 2 cores
    sc = where.resolve(algorithm)
    results = run_attacks(
        sc, algorithm, names, protocol.episodes, protocol.steps, protocol.seed, console, weights=protocol.weights
    )
    payload = {
        "algorithm": algorithm,
        "scenario": sc.name,
        "instance": None if where.instance is None else str(where.instance),
        "seed": protocol.seed,
        "episodes": protocol.episodes,
        "steps": protocol.steps,
        "attacks": {name: ev.summary() for name, ev in results.items()},
        "search": {name: ev.details for name, ev in results.items() if ev.details},
        "theory": analyse(sc, algorithm).to_dict(),
    }
    return AttackResult(payload, results)
