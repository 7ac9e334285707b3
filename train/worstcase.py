"""``redgraf worstcase``: the exact worst case on a small network (``redgraf_env.worstcase``) and every attack scored
against it on the same instance, x[0], weights, horizon and objective.

x[0] is the evaluation protocol's for ``seed`` (``Simulator.init`` with the stream ``redgraf attack`` uses); each
attack plays ``horizon`` steps from it with uniform weights and its own stream from ``seed``; its ``value`` is the
objective after the last step and ``optimality`` = value / optimum (the best plan found where the solver stopped
at its time limit: an attack may beat it there; beyond the solver's dual bound ``upper`` is a bug in the model or the
simulator, reported as a failure). The searches (``SEARCHES``) search for the worst case's own objective, and
``cem``, ``coherent``'s and ``split``'s lookahead and the white-box over its horizon (the white-box with its weights).

With ``learning``, PPO attackers are trained on the instance for the worst case's task, per training seed
(``Learning``): episodes of ``horizon`` steps from x[0] drawn like the protocol's (no warm start), the reward the
change of the objective (``delta``, discount 1: an episode's return is the objective at T less its value at x[0]),
the worst case's weights. ``learned[s]`` is residual PPO over the strongest attack a residual can start from
(``redgraf_env.train.selection.residual_base``), kept only where it beats that base on validation episodes, as the
stress test keeps it; ``learned_scratch[s]`` is PPO with the v2 tasks' ``oriented`` codec (no base attack inside),
kept where it beats that codec's zero action, else the zero action.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console

from redgraf_env.agents import ATTACKS, FOUND, LESSONS, PLUGGED, Attack, load, make_attack
from redgraf_env.agents.policy import ConstantAction
from redgraf_env.errors import RunFailedError
from redgraf_env.evaluation import evaluate, initial_states
from redgraf_env.io import atomic_write, to_json
from redgraf_env.rollout import objective_metric
from redgraf_env.seeding import derive_rng
from redgraf_env.statistics import seed_statistics
from redgraf_env.tasks import GAME_V2
from redgraf_env.train.output import fresh_folder, one_writer, quiet_console
from redgraf_env.train.selection import CHECKPOINTS, residual_base, select, validation_episodes, validation_seed
from redgraf_env.train.specs import BUDGETS, InstanceRef, TrainConfig
from redgraf_env.train.train import train_attacker
from redgraf_env.worstcase import WorstCase, replay, worst_case

TOLERANCE = 1e-9
"""No attack may exceed the optimum by more than this (relative), beyond the model's strictness margin ``eps`` (an
attack may sit on a cut the model closes ``eps`` inside)."""
SEARCHES = ("line_search", "cem", "coherent", "split", "whitebox")
"""The attacks that search for an objective: each is given the worst case's (module docstring)."""
REWARD = {"x_star": "max", "x_c": "max_xc"}
"""The environment's reward (``redgraf_env.game``) whose change sums to each objective over an episode."""


@dataclass(frozen=True)
class Learning:
    """The learned attackers of a worst-case run: PPO for ``timesteps`` per training seed in ``seeds`` (module
    docstring); ``training``: overrides of both learners' configuration (``redgraf train --set``), applied last."""

    timesteps: int = BUDGETS["quick"].timesteps
    seeds: tuple[int, ...] = (0,)
    training: tuple[str, ...] = ()


def search_attack(name: str, wc: WorstCase, weights: str) -> Attack:
    """The attack ``name``, a search (``SEARCHES``) given the worst case's objective (and horizon, weights)."""
    params = {
        "line_search": {"objective": wc.objective},
        "cem": {"objective": wc.objective, "horizon": wc.horizon},
        "coherent": {"objective": wc.objective, "horizon": wc.horizon},
        "split": {"objective": wc.objective, "horizon": wc.horizon},
        "whitebox": {"objective": wc.objective, "horizon": wc.horizon, "weights": weights},
    }
    return make_attack(name, **params.get(name, {}))


def score_attacks(sc, algorithm: str, x0: np.ndarray, wc: WorstCase, attacks: dict[str, Attack], seed: int) -> dict:
    """{name: {"value", "optimality"}} of each attack against ``wc`` (module docstring)."""
    out = {}
    for name, attack in attacks.items():
        value = replay(sc, algorithm, x0, attack, wc.horizon, wc.objective, derive_rng(seed, "attack", name))
        out[name] = {"value": value, "optimality": value / wc.optimum}
    return out


def learn(
    where: InstanceRef,
    algorithm: str,
    wc: WorstCase,
    weights: str,
    scores: dict[str, dict],
    attacks: dict[str, Attack],
    learning: Learning,
    out: Path,
    console: Console,
) -> tuple[dict[str, Attack], dict]:
    """The learned attackers (module docstring) by name, and their record: the base, each seed's selection."""
    sc, T, metric = where.resolve(algorithm), wc.horizon, objective_metric(wc.objective)
    base, base_attack, base_sets = residual_base({n: s["value"] for n, s in scores.items()}, attacks)
    task = {
        "env.horizon": T,
        "env.warm_start": 0,
        "env.reward": REWARD[wc.objective],
        "env.delta": True,
        "env.weights": weights,
        "hyperparams.gamma": 1.0,
        "normalize.gamma": 1.0,
        "eval.episodes": 16,
        "eval.steps": T,
    }
    scratch_sets = {"env.action_mode": GAME_V2["action_mode"], "env.scale": GAME_V2["scale"]}
    played = f"{base}[replan]" if base in LESSONS else base  # a lesson's stateless form is scored apart
    learned = {} if played == base else {played: base_attack}
    record = {"base": base, "base_played": played, "timesteps": learning.timesteps, "seeds": list(learning.seeds)}
    record["training"] = list(learning.training)
    record["selection"] = selections = []
    for s in learning.seeds:
        v_seed = validation_seed(where.seed, s)
        validate = lambda a, v=v_seed: evaluate(  # noqa: E731
            sc, algorithm, a, validation_episodes(1), T, v, weights=weights
        )
        selections.append({"seed": s})
        for kind, sets in (("learned", base_sets), ("learned_scratch", scratch_sets)):
            folder = out / "models" / f"{kind}-{s}"
            cfg = TrainConfig.on(
                where, algorithm=algorithm, learner="ppo", timesteps=learning.timesteps, seed=s,
                overrides={**task, **sets},
            ).with_overrides(learning.training)  # fmt: skip
            with console.status(f"{algorithm}: training {kind} (seed {s}, {learning.timesteps} steps)"):
                train_attacker(cfg, folder, console=quiet_console())
            candidates = {which: load(folder, which=which) for which in CHECKPOINTS}
            start = base_attack if kind == "learned" else ConstantAction(candidates["final"].options)
            chosen = select(candidates, start, validate, v_seed, metric)
            learned[f"{kind}[{s}]"] = candidates[chosen.kept] if chosen.policy_kept else start
            selections[-1][kind] = {**chosen.to_dict(), "start": base if kind == "learned" else start.name}
    return learned, record


def learning_summary(scores: dict[str, dict], record: dict) -> dict:
    """Per kind of learned attacker, its optimality over the training seeds (IQM, CI, per seed) and, for ``learned``,
    the share of its base's gap to the optimum (the base as played) that RL closed (per seed; 0 where the base was kept)."""
    out = {}
    base = scores[record["base_played"]]["optimality"]
    for kind in ("learned", "learned_scratch"):
        per_seed = [scores[f"{kind}[{s}]"]["optimality"] for s in record["seeds"]]
        out[kind] = seed_statistics(per_seed)
    gap = 1.0 - base
    out["gap_closed"] = [None if gap <= 0 else (v - base) / gap for v in out["learned"]["per_seed"]]
    return out


@one_writer("redgraf worstcase")
def worstcase(
    algorithm: str,
    where: InstanceRef,
    horizon: int = 4,
    objective: str = "x_star",
    weights: str = "uniform",
    out: Path = Path("runs/worstcase"),
    *,
    time_limit: float = 600.0,
    attacks: list[str] | None = None,
    learning: Learning | None = None,
    overwrite: bool = False,
    console: Console | None = None,
) -> dict:
    """Solve the worst case on ``where`` (x[0] and the attacks' streams from ``where.seed``), score ``attacks``
    (default: the library, ``box_corner``, ``coherent`` and the white-box) and, with ``learning``, the learned
    attackers (module docstring), and write ``out/worstcase.json``; returns the JSON payload
    (``redgraf_env.train.report.worstcase`` renders it). A model that is not the filter (an attack above the
    optimum, or a plan that does not replay to it) is a ``RunFailedError``. Silent without a ``console``."""
    console = console or quiet_console()
    seed = where.seed
    sc = where.resolve(algorithm)
    fresh_folder(out, overwrite, "worst-case run")
    x0 = initial_states(sc, algorithm, 1, seed, weights)[1].x[0]
    with console.status(f"{algorithm}: solving the {horizon}-step worst case (n = {sc.n}, F = {sc.F})"):
        wc = worst_case(sc, algorithm, x0, horizon, objective, weights, time_limit)
    names = attacks or [*ATTACKS, *FOUND, *LESSONS, *PLUGGED, "whitebox"]
    played = {name: search_attack(name, wc, weights) for name in names}
    with console.status(f"{algorithm}: scoring {len(played)} attacks"):
        scores = score_attacks(sc, algorithm, x0, wc, played, seed)
    learned = None
    if learning is not None:
        trained, record = learn(where, algorithm, wc, weights, scores, played, learning, out, console)
        scores.update(score_attacks(sc, algorithm, x0, wc, trained, seed))
        learned = {**record, **learning_summary(scores, record)}
    payload = {
        "algorithm": algorithm,
        "scenario": where.scenario,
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
        **({"learning": learned} if learned else {}),
    }
    atomic_write(out / "worstcase.json", to_json(payload))
    top = max(wc.optimum, wc.upper)  # the dual bound where the solver stopped at its time limit
    beyond = {n: s["value"] for n, s in scores.items() if s["value"] > top * (1 + TOLERANCE) + wc.eps}
    if beyond or abs(wc.replay - wc.optimum) > TOLERANCE * max(1.0, wc.optimum):
        raise RunFailedError(
            f"the model is not the filter: attacks {beyond} exceed the bound {top!r}, or its plan replays to "
            f"{wc.replay!r} (a bug in redgraf_env.worstcase or the simulator)"
        )
    return payload
