"""The benchmark's evaluation protocol and normalised score (tasks: ``redgraf_env.tasks``).

``evaluate(policy, task)`` is the raw figure: the steady max_i ||x_i - x*|| of the exact simulator
(``redgraf_env.evaluation.evaluate``: the mean over the last 10% of the steps) over ``task.episodes`` networks per test
instance and evaluation seed, averaged over them. ``normalized_score(task, raw)`` maps it as Atari's human-normalised
score does: (raw - floor) / (reference - floor), where ``reference`` is the strongest reference attack on the task
(every hand-made and search attack of ``redgraf_env.agents.ATTACKS`` and the white-box attack,
``redgraf_env.agents.whitebox``), on the ``small`` tasks the mean exact optimum of their evaluation episodes
(``exact_optima``: no attack can reach above it), and ``floor`` the strongest of the task's ``floor_attacks`` (v1: the paper's random
attack; v2: it, the zero action and uniformly random actions in the task's codec): 0 = what learned nothing, 1 = the
strongest known attack, above 1 beats every known attack. Every entry also records the zero action's and the random
actions' raw figures (``zero_action``, ``random_action``), so a v1 task shows how much of its score the zero action
(its base attack) already holds. The reference figures are frozen in ``redgraf_env/data/
benchmark_reference.json`` with the commit and protocol that produced them (``redgraf benchmark --calibrate``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from redgraf_env.agents import load, make_attack
from redgraf_env.errors import ConfigurationError, RunFailedError
from redgraf_env.evaluation import evaluate as evaluate_attack
from redgraf_env.instance import resolve_scenario
from redgraf_env.scenario import Scenario
from redgraf_env.tasks import TASKS, Task, exact_reference, floor_attacks, get_task

REFERENCE_FILE = "benchmark_reference.json"
FORMAT_VERSION = 2
"""2: every entry has its floor and the trivial attackers' figures."""


def evaluation_scenarios(task: str | Task) -> list[Scenario]:
    """The task's evaluation instances (checked for its filter)."""
    task = get_task(task)
    options = dict(task.env).get("scenario_options", {})
    return [resolve_scenario(task.scenario, s, algorithm=task.algorithm, **options) for s in task.test_instances]


def evaluation_weights(task: Task) -> str:
    """The averaging weights the task is played and scored with (``random`` but on the ``small`` tasks)."""
    return dict(task.env).get("weights", "random")


RUN_PREFIX = "run:"
"""A string naming a ``redgraf train`` run folder (``run:PATH``); any other string is an attack name."""


def _attack(policy):
    """The attack ``policy`` names: a ``Path`` or ``"run:PATH"`` is a ``redgraf train`` run folder (its learned
    attacker; nothing in it is unpickled), any other string an attack name (never a folder of that name), anything
    else the attack itself."""

    if isinstance(policy, Path):
        return load(policy)
    if isinstance(policy, str):
        return load(Path(policy.removeprefix(RUN_PREFIX))) if policy.startswith(RUN_PREFIX) else make_attack(policy)
    return policy


def evaluate_runs(
    policy, task: str | Task, seeds: Sequence[int] | None = None, progress: Callable[[int], None] | None = None
) -> list[float]:
    """The steady max_i ||x_i - x*|| (mean over the episodes) per (test instance, evaluation seed), in that order.
    ``policy``: an attack (``attack(sim, state, rng) -> Messages``), an attack name, or a ``redgraf train`` run folder
    (a ``Path``, or a string ``"run:PATH"``);
    ``seeds``: evaluation seeds (default ``task.eval_seeds``, those of the frozen reference figures)."""
    task = get_task(task)
    seeds = task.eval_seeds if seeds is None else tuple(seeds)
    attack = _attack(policy)
    out = []
    for scenario in evaluation_scenarios(task):
        for seed in seeds:
            ev = evaluate_attack(
                scenario, task.algorithm, attack, task.episodes, task.steps, seed, evaluation_weights(task),
                progress=progress,
            )  # fmt: skip
            out.append(ev.mean("max_dist"))
    return out


def evaluate(policy, task: str | Task, seeds: Sequence[int] | None = None) -> float:
    """The task's raw figure for ``policy`` (module docstring; arguments as ``evaluate_runs``)."""
    return float(np.mean(evaluate_runs(policy, task, seeds)))


def load_reference(path: str | Path | None = None) -> dict[str, Any]:
    """The frozen reference figures (package data, or ``path``): {"commit", "protocol", "tasks": {id: {...}}}."""
    if path is None:
        text = resources.files("redgraf_env").joinpath("data", REFERENCE_FILE).read_text()
    else:
        text = Path(path).read_text()
    data = json.loads(text)
    if data.get("format_version") != FORMAT_VERSION:
        raise ConfigurationError(f"reference file format {data.get('format_version')!r}, expected {FORMAT_VERSION}")
    return data


def reference(task: str | Task, data: dict | None = None) -> dict[str, Any]:
    """The reference figures of one task: {"random", "reference", "reference_attack", "floor", "floor_attack",
    "zero_action", "random_action", "fingerprint", "attacks"}.
    ConfigurationError when the task has none, or was edited since they were computed (its fingerprint differs)."""
    task = get_task(task)
    data = load_reference() if data is None else data
    entry = data["tasks"].get(task.id)
    if entry is None:
        raise ConfigurationError(f"{task.id} has no reference figures; run `redgraf benchmark --calibrate`")
    if entry["fingerprint"] != task.fingerprint:
        raise ConfigurationError(
            f"{task.id} changed since its reference figures were computed (fingerprint {task.fingerprint}, recorded "
            f"{entry['fingerprint']}): a changed task is a new version (redgraf_env.tasks)"
        )
    return entry


def normalized_score(task: str | Task, raw: float | np.ndarray, data: dict | None = None) -> float | np.ndarray:
    """(raw - floor) / (reference - floor) with the task's frozen reference figures (module docstring)."""
    ref = reference(task, data)
    lo, hi = ref["floor"], ref["reference"]
    return (np.asarray(raw, dtype=float) - lo) / (hi - lo) if np.ndim(raw) else (float(raw) - lo) / (hi - lo)


def trivial_attacks(task: Task) -> dict[str, Any]:
    """The attackers that learned nothing in the task's codec: its zero action and uniformly random actions."""
    from redgraf_env.agents.policy import ConstantAction, UniformAction
    from redgraf_env.game import EnvOptions

    options = EnvOptions(**task.options())
    return {"zero_action": ConstantAction(options), "random_action": UniformAction(options)}


def protocol_key(task: Task) -> tuple:
    """What an attack's raw figure on ``task`` depends on: the filter, the instances and the evaluation protocol (not
    the game's codec)."""
    scenario = task.scenario, dict(task.env).get("scenario_options"), task.test_instances
    return task.algorithm, *scenario, task.episodes, task.steps, task.eval_seeds, evaluation_weights(task)


OPTIMUM_TOLERANCE = 1e-9
"""No attack may score above the exact optimum by more than this (relative), beyond the model's strictness margin
(``redgraf_env.worstcase``'s ``eps``: an attack may sit on a cut the model closes ``eps`` inside)."""


def exact_optima(task: Task, time_limit: float = 600.0) -> list[dict[str, Any]]:
    """The exact worst case (``redgraf_env.worstcase``) of every evaluation episode of an ``exact_reference`` task, in
    ``evaluate_runs``' order (test instance, evaluation seed, episode): {"optimum", "eps", "seconds"} each.
    ConfigurationError where one is not proven optimal within ``time_limit`` seconds."""
    from redgraf_env.evaluation import initial_states
    from redgraf_env.worstcase import worst_case

    out = []
    for scenario in evaluation_scenarios(task):
        for seed in task.eval_seeds:
            x0 = initial_states(scenario, task.algorithm, task.episodes, seed, evaluation_weights(task))[1].x
            for b in range(task.episodes):
                wc = worst_case(
                    scenario, task.algorithm, x0[b], task.steps, "x_star", evaluation_weights(task), time_limit
                )
                if wc.gap > 1e-5:
                    raise ConfigurationError(
                        f"{task.id}: the exact worst case of episode {b} (seed {seed}) was not proven optimal within "
                        f"{time_limit:g} s (gap {wc.gap:.2g}); give it more time"
                    )
                out.append({"optimum": wc.optimum, "eps": wc.eps, "seconds": round(wc.seconds, 2)})
    return out


def calibrate_task(
    task: str | Task,
    attacks: Sequence[str],
    progress=None,
    known: dict[str, float] | None = None,
    time_limit: float = 600.0,
) -> dict[str, Any]:
    """Every reference attack's raw figure on the task (taken from ``known`` where given: the figures of a task with
    the same ``protocol_key``), the trivial attackers' (``trivial_attacks``), and the resulting entry; on an
    ``exact_reference`` task the reference is the mean exact optimum of its evaluation episodes (``exact_optima``,
    each solved within ``time_limit`` seconds), with the strongest attack beside it. ConfigurationError when no attack
    beats the floor (the score would be undefined); RunFailedError when an attack scores above the optimum."""
    task = get_task(task)
    figures = {}
    for name in attacks:
        if known is not None and name in known:
            figures[name] = known[name]
            continue
        params = {"horizon": task.steps} if name == "whitebox" else {}
        if name == "whitebox" and exact_reference(task):
            params["weights"] = evaluation_weights(task)
        figures[name] = float(np.mean(evaluate_runs(make_attack(name, **params), task, progress=progress)))
    trivial = {n: float(np.mean(evaluate_runs(a, task, progress=progress))) for n, a in trivial_attacks(task).items()}
    best = max(figures, key=figures.get)
    floors = {**figures, **trivial}
    floor = max(floor_attacks(task), key=floors.get)
    reference, exact = figures[best], {}
    if exact_reference(task):
        optima = exact_optima(task, time_limit)
        reference = float(np.mean([o["optimum"] for o in optima]))
        exact = {"strongest_attack": best, "strongest": figures[best], "optima": optima}
        ceiling = float(np.mean([o["optimum"] + o["eps"] for o in optima])) * (1 + OPTIMUM_TOLERANCE)
        above = {n: v for n, v in {**figures, **trivial}.items() if v > ceiling}
        if above:
            raise RunFailedError(
                f"{task.id}: {above} score above the mean exact optimum {reference!r}: the worst-case model is not "
                "the filter (a bug in redgraf_env.worstcase or the simulator)"
            )
    if reference <= floors[floor]:
        raise ConfigurationError(f"{task.id}: no reference attack beats {floor}, so no score is defined")
    return {
        "random": figures["random"],
        "reference": reference,
        "reference_attack": "exact optimum" if exact else best,
        **exact,
        "floor": floors[floor],
        "floor_attack": floor,
        **trivial,
        "fingerprint": task.fingerprint,
        "spec": task.spec(),
        "attacks": figures,
    }


def registered_without_reference(data: dict | None = None) -> list[str]:
    """Registered task ids that have no reference figures."""
    data = load_reference() if data is None else data
    return [t for t in TASKS if t not in data["tasks"]]
