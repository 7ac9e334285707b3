"""The evaluation protocol that ``redgraf train`` (its callback), ``redgraf attack``, ``redgraf stress``,
``redgraf frontier`` and the environments' ``ratio_R`` share.

An attack is run for ``episodes`` networks of one instance from the same initial states (drawn from ``seed``), for
``steps`` steps; each metric's steady state is its mean over the last 10% of the steps (``rollout.steady``).

One R* per episode, used everywhere: the theory's radius with the contraction centre x_c of the run (c* for CWTM and
RVO; for SDFD/SDMMFD y[inf], estimated by the regular nodes' mean y at the episode's end):
R* = radius_factor * r_c with r_c = max_R ||x_c - x_i*|| (``Theory.radius_factor``); the quadratic cap C likewise
(``Theory.cap_factor``); NaN where they do not apply. The a-priori bounds (the Lemma's r_c bound, no run needed) are
reported beside them under their own names (``R_star_bound``, ``cap_bound``). For CWTM and RVO (c[k] = 0) both
any-time bounds (``theory.anytime_bound``) are checked at every step of every episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from redgraf_env.rollout import Rollout, rollout, steady
from redgraf_env.scenario import Scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator, State, regular_max_dist
from redgraf_env.theory import analyse, anytime_bound

METRICS = ("dist", "max_dist", "max_dist_xc", "diameter")
TOLERANCE = 1e-9
"""Relative slack of a bound check (floating-point rounding of the states, never of the bound)."""


@dataclass
class Evaluation:
    """One attack's result: steady-state values per episode, the bounds of each episode and the run itself.

    ``anytime`` maps "R_star" (the paper's any-time bound) and "cap" (the cap's) to the episode's worst relative
    excess max_k (M[k] - bound[k]) / bound[k] over the run, M[k] = max_R ||x_i[k] - x_c||: > 0 is a violation; NaN
    where the bound does not hold at every step (SDFD/SDMMFD, alpha > 1/L~)."""

    name: str
    per_episode: dict[str, np.ndarray]  # metric -> (episodes,); ratio_R / ratio_C all-NaN where R* / C do not apply
    run: Rollout | None
    R_star: np.ndarray  # (episodes,) NaN where it does not apply
    cap: np.ndarray | None = None  # (episodes,) C, NaN where it does not apply
    anytime: dict[str, np.ndarray] = field(default_factory=dict)
    details: dict | None = None  # what a searching attack reports about its search (``attack.report()``)

    def summary(self) -> dict:
        """Per metric {"mean", "std"} over the episodes with a finite value (None when there is none)."""
        out = {}
        for key, values in self.per_episode.items():
            finite = values[np.isfinite(values)]
            out[key] = None if finite.size == 0 else {"mean": float(finite.mean()), "std": float(finite.std())}
        return out

    def mean(self, key: str) -> float:
        """Mean over episodes of a steady metric, or of "R_star" / "cap" (NaN where none is finite)."""
        values = {"R_star": self.R_star, "cap": self.cap}.get(key, self.per_episode.get(key))
        finite = np.zeros(0) if values is None else values[np.isfinite(values)]
        return float(finite.mean()) if finite.size else float("nan")

    @property
    def tightness(self) -> float:
        """Achieved / R*: mean steady max_i ||x_i - x_c|| over mean R* (NaN where R* does not apply), so that
        tightness * mean(R*) is the mean achieved distance."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.float64(self.mean("max_dist_xc")) / self.mean("R_star"))


def bounds_per_episode(sim: Simulator, run: Rollout) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """R*, C (module docstring) and the any-time excesses of each episode of ``run``: (R*, C, anytime)."""
    net = sim.net
    r_c = regular_max_dist(net.local_minimisers, sim.contraction_centre(run.final), net.regular)
    theories = [analyse(s, sim.algorithm, sim.alpha) for s in net.scenarios]
    R = np.array([th.radius_factor for th in theories]) * r_c
    C = np.array([th.cap_factor for th in theories]) * r_c
    anytime = {}
    if all(th.anytime for th in theories):  # c[k] = 0: x_c = c*, fixed, is the centre of every step's metric
        M = run.metrics["max_dist_xc"]
        alpha_L = np.array([th.alpha * th.L for th in theories])
        r_c_star = np.array([th.r_c for th in theories])
        for key, q, drive in (
            ("R_star", [th.rate for th in theories], r_c_star * np.sqrt(alpha_L)),
            ("cap", [th.cap_rate for th in theories], r_c_star * alpha_L),
        ):
            bound = anytime_bound(M[0], len(M) - 1, np.array(q), drive)
            anytime[key] = ((M - bound) / bound).max(axis=0)
    return R, C, anytime


def r_star_per_episode(sim: Simulator, run: Rollout) -> np.ndarray:
    """R* of each episode (module docstring); NaN where R* does not apply."""
    return bounds_per_episode(sim, run)[0]


def initial_states(
    scenario: Scenario | list[Scenario], algorithm: str, episodes: int, seed: int, weights: str = "random"
) -> tuple[Simulator, State]:
    """The simulator of ``evaluate``'s ``episodes`` networks per instance and their x[0], drawn from ``seed``."""
    scenarios = [scenario] if isinstance(scenario, Scenario) else list(scenario)
    sim = Simulator([sc for sc in scenarios for _ in range(episodes)], algorithm, weights=weights)
    return sim, sim.init(derive_rng(seed, "init", algorithm))


def evaluate(
    scenario: Scenario | list[Scenario],
    algorithm: str,
    attack,
    episodes: int,
    steps: int,
    seed: int,
    weights: str = "random",
    record: bool = False,
    progress=None,
) -> Evaluation:
    """Run ``attack`` (``attack(sim, state, rng) -> Messages``) on ``episodes`` copies of ``scenario`` (of each, for a
    list of instances). x[0] and the averaging weights of every step come from ``seed`` alone (common random numbers),
    so attacks differ only by their messages; the attack's own randomness comes from ``seed`` and its name."""
    sim, start = initial_states(scenario, algorithm, episodes, seed, weights)
    run = rollout(
        sim,
        attack,
        steps,
        derive_rng(seed, "attack", attack.name),
        state=start,
        record=record,
        progress=progress,
        weight_rng=derive_rng(seed, "weights", algorithm),
    )
    R, C, anytime = bounds_per_episode(sim, run)
    per = {key: steady(run.metrics[key]) for key in (*METRICS, "accuracy") if key in run.metrics}
    per["ratio_R"] = per["max_dist_xc"] / R
    per["ratio_C"] = per["max_dist_xc"] / C
    report = getattr(attack, "report", None)
    return Evaluation(attack.name, per, run, R, C, anytime, report() if callable(report) else None)


def violations(ev: Evaluation) -> np.ndarray:
    """Episodes whose steady state breaks the bound where R* applies: max_i ||x_i - x_c|| > R* or
    max_i ||x_i - x*|| > 2R* (per episode, boolean)."""
    R = ev.R_star
    return np.isfinite(R) & ((ev.per_episode["max_dist_xc"] > R) | (ev.per_episode["max_dist"] > 2 * R))


def anytime_violations(ev: Evaluation, key: str = "R_star") -> np.ndarray:
    """Episodes in which some step breaks the any-time bound ``key`` ("R_star" or "cap"); all False where it does not
    hold at every step."""
    excess = ev.anytime.get(key)
    return np.zeros(len(ev.R_star), dtype=bool) if excess is None else excess > TOLERANCE


def _breaks_cap(ev: Evaluation) -> bool:
    """C broken: at some step where it holds at every step (CWTM, RVO), else in the steady state (a limsup)."""
    if ev.anytime:
        return bool(anytime_violations(ev, "cap").any())
    ratio = ev.per_episode.get("ratio_C")
    return ratio is not None and bool((ratio[np.isfinite(ratio)] > 1 + TOLERANCE).any())


def strength(ev: Evaluation) -> float:
    """What "strongest" ranks by: tightness where R* applies, else the mean steady max_i ||x_i - x*||."""
    tight = ev.tightness
    return tight if np.isfinite(tight) else ev.mean("max_dist")


def strongest_attack(results: dict[str, Evaluation]) -> Evaluation:
    """The attack of largest ``strength``."""
    return max(results.values(), key=strength)


def verdict(results: dict[str, Evaluation], R_star_bound: float | None, cap_bound: float | None) -> dict:
    """The stress test's figures of one (instance, filter) from its evaluations (``none`` among them for the floor):
    the strongest attack, its R* and C (means over its episodes, x_c from its runs) beside the a-priori bounds,
    tightness = best / R_star, best / cap, the attack-free floor (``none``'s max_i ||x_i - x_c||), the attack effect
    (best - floor) / (cap - floor) and the any-time verdicts. Distances are mean steady max_i ||x_i - x_c||."""
    best = strongest_attack(results)
    floor = results["none"].mean("max_dist_xc") if "none" in results else float("nan")
    achieved, R, C = best.mean("max_dist_xc"), best.mean("R_star"), best.mean("cap")
    finite = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731

    def ratio(a: float, b: float) -> float | None:
        with np.errstate(divide="ignore", invalid="ignore"):
            return finite(np.float64(a) / np.float64(b))

    checked = [ev for ev in results.values() if ev.anytime]
    return {
        "strongest": best.name,
        "achieved": achieved,
        "R_star": finite(R),
        "R_star_bound": R_star_bound,
        "cap": finite(C),
        "cap_bound": cap_bound,
        "floor": finite(floor),
        "tightness": finite(best.tightness),
        "cap_tightness": ratio(achieved, C),
        "attack_effect": ratio(achieved - floor, C - floor),
        "over_floor": ratio(achieved, floor),
        "anytime_violation": None if not checked else any(anytime_violations(ev).any() for ev in checked),
        "cap_violation": any(_breaks_cap(ev) for ev in results.values()),
    }
