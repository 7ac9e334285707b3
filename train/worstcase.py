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

from redgraf_env.agents import ATTACKS, FOUND, LESSONS, PLUGGED, make_attack
from redgraf_env.errors import RunFailedError
from redgraf_env.io import atomic_write, to_json
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator
from redgraf_env.train.output import fresh_folder, one_writer, quiet_console
from redgraf_env.train.specs import InstanceRef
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
    overwrite: bool = False,
    console: Console | None = None,
) -> dict:
    """Solve the worst case on ``where`` (x[0] and the attacks' streams from ``where.seed``), score ``attacks``
    (default: the library, ``box_corner`` and ``coherent``) and write ``out/worstcase.json``; returns the JSON
    payload (``redgraf_env.train.report.worstcase`` renders it). A model that is not the filter (an attack above the
    optimum, or a plan that does not replay to it) is a ``RunFailedError``. Silent without a ``console``."""
    console = console or quiet_console()
    seed = where.seed
    sc = where.resolve(algorithm)
    fresh_folder(out, overwrite, "worst-case run")
    x0 = Simulator(sc, algorithm, weights=weights).init(derive_rng(seed, "init", algorithm)).x[0]
    with console.status(f"{algorithm}: solving the {horizon}-step worst case (n = {sc.n}, F = {sc.F})"):
        wc = worst_case(sc, algorithm, x0, horizon, objective, weights, time_limit)
    scores = score_attacks(sc, algorithm, x0, wc, attacks or [*ATTACKS, *FOUND, *LESSONS, *PLUGGED], seed)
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
    }
    atomic_write(out / "worstcase.json", to_json(payload))
    beyond = {n: s["value"] for n, s in scores.items() if s["value"] > wc.optimum * (1 + TOLERANCE)}
    if beyond or abs(wc.replay - wc.optimum) > TOLERANCE * max(1.0, wc.optimum):
        raise RunFailedError(
            f"the model is not the filter: attacks {beyond} exceed the optimum {wc.optimum!r}, or its plan replays to "
            f"{wc.replay!r} (a bug in redgraf_env.worstcase or the simulator)"
        )
    return payload
