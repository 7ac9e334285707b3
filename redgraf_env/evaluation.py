"""The evaluation protocol that ``redgraf train`` (its callback), ``redgraf attack``, ``redgraf stress`` and the
environments' ``ratio_R`` share.

An attack is run for ``episodes`` networks of one instance from the same initial states (drawn from ``seed``), for
``steps`` steps; each metric's steady state is its mean over the last 10% of the steps (``rollout.steady``). R* per
episode is the theory's radius with the contraction centre estimated from the episode's final state (c* for CWTM and
RVO, the regular nodes' mean y for SDFD/SDMMFD: y[inf]): R* = radius_factor * max_R ||x_c - x_i*||
(``theory.radius_factor``); NaN where R* does not apply.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redgraf_env.rollout import Rollout, rollout, steady
from redgraf_env.scenario import Scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator, regular_max_dist
from redgraf_env.theory import radius_factor

METRICS = ("dist", "max_dist", "max_dist_xc", "diameter")


@dataclass
class Evaluation:
    """One attack's result: steady-state values per episode and the run itself."""

    name: str
    per_episode: dict[str, np.ndarray]  # metric -> (episodes,), ratio_R all-NaN where R* does not apply
    run: Rollout
    R_star: np.ndarray  # (episodes,) NaN where it does not apply
    details: dict | None = None  # what a searching attack reports about its search (``attack.report()``)

    def summary(self) -> dict:
        """Per metric {"mean", "std"} over the episodes with a finite value (None when there is none)."""
        out = {}
        for key, values in self.per_episode.items():
            finite = values[np.isfinite(values)]
            out[key] = None if finite.size == 0 else {"mean": float(finite.mean()), "std": float(finite.std())}
        return out


def r_star_per_episode(sim: Simulator, run: Rollout) -> np.ndarray:
    """R* of each episode (module docstring), x_c from the final state; NaN where R* does not apply."""
    net = sim.net
    factor = np.array([radius_factor(s, sim.algorithm.name, sim.alpha) for s in net.scenarios])
    x_c = sim.contraction_centre(run.final)
    return factor * regular_max_dist(net.local_minimisers, x_c, net.regular)


def evaluate(
    scenario: Scenario,
    algorithm: str,
    attack,
    episodes: int,
    steps: int,
    seed: int,
    weights: str = "random",
    record: bool = False,
    progress=None,
) -> Evaluation:
    """Run ``attack`` (``attack(sim, state, rng) -> Messages``) on ``episodes`` copies of ``scenario``; x[0] comes from
    ``seed`` alone, so every attack starts from the same states."""
    sim = Simulator([scenario] * episodes, algorithm, weights=weights)
    start = sim.init(derive_rng(seed, "init", algorithm))
    run = rollout(
        sim, attack, steps, derive_rng(seed, "attack", attack.name), state=start, record=record, progress=progress
    )
    R = r_star_per_episode(sim, run)
    per = {key: steady(run.metrics[key]) for key in METRICS}
    per["ratio_R"] = per["max_dist_xc"] / R
    report = getattr(attack, "report", None)
    return Evaluation(attack.name, per, run, R, report() if callable(report) else None)


def violations(ev: Evaluation) -> np.ndarray:
    """Episodes whose steady state breaks the bound where R* applies: max_i ||x_i - x_c|| > R* or
    max_i ||x_i - x*|| > 2R* (per episode, boolean)."""
    R = ev.R_star
    return np.isfinite(R) & ((ev.per_episode["max_dist_xc"] > R) | (ev.per_episode["max_dist"] > 2 * R))


def strongest_attack(results: dict[str, Evaluation]) -> Evaluation:
    """The attack with the largest mean steady-state max_i ||x_i - x_c||."""
    return max(results.values(), key=lambda ev: np.nanmean(ev.per_episode["max_dist_xc"]))
