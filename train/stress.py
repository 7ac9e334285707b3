"""``redgraf stress``: how close does the strongest attack we can find get to each filter's R* bound?

Per scenario (``paper`` and ``tight`` by default) and algorithm: (1) the theory's quantities and whether their
assumptions hold, (2) every attack of the library and those a search found (``FOUND``), (3) a PPO attacker trained
within the budget, ``residual`` actions over the strongest attack of (2) that a residual can start from
(``residual_base``: ``cem`` as its fitted theta; with ``warm_start``, cloned first from the white-box attack,
``redgraf_env.train.clone.whitebox_overrides``, and trained again without it where it cannot beat the residual base,
the gate of ``stress_one``), kept only where it beats its base on validation episodes of its own
(``redgraf_env.train.selection``), all evaluated like ``redgraf attack`` (``redgraf_env.evaluation``), and (4) the verdict
(``evaluation.verdict``): the strongest attack, its tightness achieved / R*, achieved / C, the attack-free floor and the
attack effect, and a violation flag when, where the assumptions hold, an episode's steady state exceeds R* (or max_i
||x_i - x*|| exceeds 2R*), or, for CWTM and RVO, any step breaks the any-time bound or the cap; its trajectory is then
saved for inspection.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.panel import Panel

from redgraf_env.agents import ATTACKS, FOUND, PLUGGED, Attack, load, make_attack
from redgraf_env.certify import certify, guarantee
from redgraf_env.checks import check_setup
from redgraf_env.evaluation import Evaluation, anytime_violations, evaluate, verdict, violations
from redgraf_env.io import atomic_write, to_json
from redgraf_env.statistics import seed_statistics
from redgraf_env.theory import analyse
from redgraf_env.train.attack import run_attacks
from redgraf_env.train.clone import whitebox_overrides
from redgraf_env.train.output import fresh_folder, one_writer, quiet_console
from redgraf_env.train.selection import (
    CHECKPOINTS,
    Selection,
    residual_base,
    select,
    validation_episodes,
    validation_seed,
)
from redgraf_env.train.specs import BUDGETS, Budget, InstanceRef, StressSpec, TrainConfig
from redgraf_env.train.train import train_attacker

__all__ = ["BUDGETS", "Budget", "StressResult", "StressSpec", "stress", "stress_one"]


def _means(ev: Evaluation) -> dict:
    s = ev.summary()
    out = {k: (None if v is None else v["mean"]) for k, v in s.items()}
    out["std"] = {k: (None if v is None else v["std"]) for k, v in s.items()}
    for key in ("R_star", "cap"):
        out[key] = None if not np.isfinite(ev.mean(key)) else ev.mean(key)
    return out


def learned_name(seed: int) -> str:
    """The learned attacker of one training seed among the evaluated attacks."""
    return f"learned[{seed}]"


LEARNED_METRICS = ("max_dist", "dist", "max_dist_xc", "diameter", "ratio_R", "ratio_C", "R_star", "cap")


def learned_statistics(
    evaluations: dict[int, Evaluation], models: Path, cloned: dict[int, Evaluation], selections: dict[int, dict]
) -> dict:
    """Per metric, the training seeds' IQM, 95% CI and per-seed figures (``redgraf_env.statistics``);
    ``over_base``: the same for the reported max_i ||x_i - x*|| over the residual base's; ``selection``: per seed,
    what was kept and its validation figures (``redgraf_env.train.selection``) beside the reported ones; with a warm
    start, ``cloned_max_dist``: the clones before RL."""
    stats = {}
    for key in LEARNED_METRICS:
        per_seed = [ev.mean(key) for ev in evaluations.values()]
        stats[key] = None if not np.isfinite(per_seed).all() else seed_statistics(per_seed)
    ratios = [selections[s]["reported"] / selections[s]["base_reported"] for s in evaluations]
    stats["over_base"] = seed_statistics(ratios) if np.isfinite(ratios).all() else None
    stats["selection"] = [selections[s] for s in evaluations]
    if cloned:
        stats["cloned_max_dist"] = seed_statistics([ev.mean("max_dist") for ev in cloned.values()])
    return {**stats, "seeds": list(evaluations), "models": str(models)}


def _save_counterexample(sc, algorithm, attack, ev: Evaluation, bad, why: str, budget, seed, out, console, weights):
    """Re-run ``attack`` recording its trajectory and save the first bad episode with its bounds."""
    b = int(np.flatnonzero(bad)[0])
    rerun = evaluate(sc, algorithm, attack, budget.episodes, budget.steps, seed, weights=weights, record=True)
    path = out / f"counterexample_{algorithm}_{ev.name}.npz"
    cap = np.nan if ev.cap is None else ev.cap[b]
    np.savez_compressed(
        path, episode=b, R_star=ev.R_star[b], cap=cap, **{k: v[:, b] for k, v in rerun.run.trajectory.items()}
    )
    console.print(
        Panel(
            f"[bold red]{algorithm}: {ev.name} breaks {why} in episode {b}[/] "
            f"(max ||x_i - x_c|| = {ev.per_episode['max_dist_xc'][b]:.4g}, R* = {ev.R_star[b]:.4g}, C = {cap:.4g});"
            f" trajectory in {path}",
            title="VIOLATION",
        )
    )


def stress_one(
    where: InstanceRef, algorithm: str, spec: StressSpec, out: Path, console: Console
) -> tuple[dict, dict[str, Evaluation]]:
    """Every attack (and a PPO attacker trained within the budget per training seed in ``spec.seeds``, the instance
    unchanged; with ``spec.warm_start``, cloned from the white-box attack first, which ``spec.whitebox`` alone only
    scores; ``spec.training``: overrides of its configuration, applied last) on one (instance, filter): its record
    (the verdict, ``evaluation.verdict``, every seed's attacker a candidate; the certified bound) and every attack's
    evaluation; counterexamples are saved in ``out`` where a bound whose assumptions hold is broken."""
    sc = where.resolve()
    budget, seed, weights = spec.plan, spec.seed, spec.weights
    rob = check_setup(sc, algorithm, where.robustness_check)  # the one check of this (instance, filter)

    def play(attack: Attack, s: int = seed) -> Evaluation:
        return evaluate(sc, algorithm, attack, budget.episodes, budget.steps, s, weights=weights)

    attacks: dict[str, Attack] = {}
    names = [*ATTACKS, *FOUND, *PLUGGED]
    results = run_attacks(sc, algorithm, names, budget.episodes, budget.steps, seed, console, attacks, weights)
    learned, cloned = {}, {}
    base, base_attack, base_sets = residual_base({n: ev.mean("max_dist") for n, ev in results.items()}, attacks)
    warm = None
    if spec.whitebox or spec.warm_start:
        with console.status(f"{algorithm}: white-box search"):
            attacks["whitebox"] = wb = make_attack("whitebox", horizon=budget.steps)
            results["whitebox"] = play(wb)
        console.print(
            f"{algorithm}: white-box search {wb.seconds:.0f} s, exact scores of its candidates {wb.exact_scores}"
        )
        if spec.warm_start:  # the learned attackers start as a clone of it (the same search, from the process's cache)
            warm = whitebox_overrides(wb.theta, budget.steps, wb.codec)
            console.print(
                f"{algorithm}: warm start {warm}"
                if warm
                else f"{algorithm}: no warm start: the white-box plan played is {wb.report()['chosen']['plan']!r} "
                f"through the {wb.codec!r} codec, which cloning cannot invert"
            )

    def train_seed(s: int, folder: Path, start: dict) -> None:
        cfg = TrainConfig.on(
            where,
            algorithm=algorithm,
            learner="ppo",
            timesteps=budget.timesteps,
            seed=s,
            # the callback keeps the policy that scores best under the stress test's own protocol (its episodes
            # and steps) on the training seed's episodes; ``selection`` then validates it on episodes of its own
            overrides={
                **base_sets,
                **start,
                "eval.episodes": budget.episodes,
                "eval.steps": budget.steps,
                **({"env.weights": weights} if weights != "random" else {}),
            },
        ).with_overrides(spec.training)
        train_attacker(cfg, folder, console=console)

    def choose(s: int, runs: dict[str, Path]) -> tuple[Selection, dict[str, Attack]]:
        """The learned attacker of seed ``s`` among ``runs``' checkpoints and the base, on validation episodes."""
        v_seed, episodes = validation_seed(seed, s), validation_episodes(budget.episodes)
        candidates = {
            f"{label}/{which}": load(run, which=which) for label, run in runs.items() for which in CHECKPOINTS
        }
        validate = lambda a: evaluate(sc, algorithm, a, episodes, budget.steps, v_seed, weights=weights)  # noqa: E731
        return select(candidates, base_attack, validate, v_seed), candidates

    selections = {}
    for s in spec.seeds:
        model_dir = out / "models" / algorithm / f"seed-{s}"
        train_seed(s, model_dir, warm or {})
        runs = {"warm" if warm else "trained": model_dir}
        chosen, candidates = choose(s, runs)
        if warm:
            cloned[s] = play(load(model_dir, which="cloned"))
        if warm and not chosen.policy_kept:
            # the gate: a residual policy over ``base`` starts at ``base`` itself, so a warm start that cannot beat
            # ``base`` on validation may be worse than none: that seed is trained again without it, and the
            # selection runs over both runs' policies
            runs = {k: model_dir.with_name(f"{model_dir.name}-{k}") for k in ("warm", "scratch")}
            model_dir.rename(runs["warm"])
            train_seed(s, runs["scratch"], {})
            chosen, candidates = choose(s, runs)
            best_run = chosen.kept if chosen.policy_kept else max(candidates, key=chosen.scores.get)
            runs[best_run.split("/")[0]].rename(model_dir)
            console.print(
                f"{algorithm}, seed {s}: the warm start does not beat {base} on validation; trained again without "
                f"it; the {best_run.split('/')[0]} run is kept in {model_dir}"
            )
        name = learned_name(s)
        attacks[name] = candidates[chosen.kept] if chosen.policy_kept else base_attack
        learned[s] = results[name] = play(attacks[name])
        learned[s].name = name
        selections[s] = {
            **chosen.to_dict(),
            "reported": learned[s].mean("max_dist"),
            "base_reported": results[base].mean("max_dist"),
        }
        console.print(
            f"{algorithm}, seed {s}: kept {chosen.kept} (validation on {chosen.episodes} episodes: "
            + ", ".join(f"{k} {v:.4g}" for k, v in chosen.scores.items())
            + f"); reported {selections[s]['reported']:.4g}, {base} {selections[s]['base_reported']:.4g}"
        )
    theory = analyse(sc, algorithm).to_dict()
    robust = None if rob is None else rob.holds(theory["robustness_needed"])
    assumptions = theory["R_star"] is not None and robust is True
    contraction = robust is True  # the any-time bounds need the contraction (robustness) and alpha <= 1/L~ only
    found = verdict(results, theory["R_star_bound"], theory["cap_bound"])
    certified = _certified(sc, algorithm, results, budget.steps, weights)
    violation = False
    for name, ev in results.items():
        checks = (
            (_above_certificate(ev, certified), "the certified bound"),
            (violations(ev) if assumptions else np.zeros(len(ev.R_star), bool), "the R* bound (steady state)"),
            (anytime_violations(ev) if contraction else np.zeros(len(ev.R_star), bool), "the any-time bound"),
            (anytime_violations(ev, "cap") if contraction else np.zeros(len(ev.R_star), bool), "the cap C"),
        )
        for bad, why in checks:
            if bad.any():
                violation = True
                _save_counterexample(sc, algorithm, attacks[name], ev, bad, why, budget, seed, out, console, weights)
                break
    hand = {name: _means(ev) for name, ev in results.items() if name in ATTACKS or name in PLUGGED}
    best_hand = max(hand, key=lambda n: hand[n]["max_dist"])
    record = {
        "theory": theory,
        "robustness": None
        if rob is None
        else {**rob.to_dict(), "needed": theory["robustness_needed"], "holds": robust},
        "assumptions_hold": assumptions,
        "attacks": hand,
        "found": {name: _means(ev) for name, ev in results.items() if name in FOUND},
        "residual_base": base,
        **({"whitebox": _means(results["whitebox"])} if "whitebox" in results else {}),
        "warm_start": warm,  # the overrides that cloned the white-box attack, None without
        **({"learned": learned_statistics(learned, out / "models" / algorithm, cloned, selections)} if learned else {}),
        "best_hand_made": {"name": best_hand, "max_dist": hand[best_hand]["max_dist"]},
        **found,
        **{k: v for k, v in certified.items() if k != "_per_step"},
        "violation": violation,
    }
    return record, results


def _certified(sc, algorithm: str, results: dict[str, Evaluation], steps: int, weights: str) -> dict:
    """The certified bound (``redgraf_env.certify`` for the run's weights: every draw for random ones, CWTM's count
    for uniform ones) and the bracket it makes with the strongest attack: certified / the largest mean steady
    max_i ||x_i - x*||."""
    if guarantee(algorithm) is None:
        return {"certified": None, "certified_kind": None, "certified_xc": None, "bracket": None, "_per_step": None}
    limit = certify(sc, algorithm, weights=weights)
    per_step = certify(sc, algorithm, steps=steps, weights=weights).per_step
    strongest = max(ev.mean("max_dist") for ev in results.values())
    finite = np.isfinite(limit.bound)
    return {
        "certified": limit.bound if finite else None,
        "certified_kind": limit.kind,
        "certified_xc": limit.bound_xc,
        "bracket": limit.bound / strongest if finite and strongest > 0 else None,
        "_per_step": per_step,
    }


def _above_certificate(ev: Evaluation, certified: dict) -> np.ndarray:
    """Per episode, whether max_i ||x_i[k] - x*|| ever exceeded the certified bound at step k (a bug, never noise)."""
    bound = certified["_per_step"]
    if bound is None or ev.run is None:
        return np.zeros(len(ev.R_star), bool)
    dist = ev.run.metrics["max_dist"]
    # a certificate that diverged stopped early: the steps after its last bound no bound holds
    bound = np.concatenate([bound, np.full(max(dist.shape[0] - len(bound), 0), np.inf)])
    return (dist > bound[: dist.shape[0], None]).any(axis=0)


@dataclass(frozen=True)
class StressResult:
    """A stress test's results: ``payload``, what ``results.json`` holds (per scenario and filter the record of
    ``stress_one``), and ``evaluations``, every attack's evaluation per scenario and filter (for the figures of
    ``redgraf_env.train.report.stress``)."""

    payload: dict
    evaluations: dict[str, dict[str, dict[str, Evaluation]]]


@one_writer("redgraf stress")
def stress(
    spec: StressSpec,
    out: Path = Path("runs/stress"),
    *,
    overwrite: bool = False,
    console: Console | None = None,
    show: Callable[[str, dict[str, Evaluation]], None] | None = None,
) -> StressResult:
    """Run the stress test ``spec`` (``redgraf_env.train.specs.StressSpec``) into ``out``, a fresh folder
    (``fresh_folder``): OUT/results.json, OUT/<scenario>/models/ (the learned attackers) and any counterexamples.
    ``show(algorithm, evaluations)`` is called after each filter (the CLI prints its table);
    ``redgraf_env.train.report.stress.write_report`` renders the report and the figures. Silent without a
    ``console``."""
    console = console or quiet_console()
    instances = spec.instances()
    if spec.instance is not None:
        instances[0].resolve()  # an unreadable file is refused before the folder is made
    fresh_folder(out, overwrite, "stress run")
    results, evaluations = {}, {}
    for where in instances:
        folder = out / where.name
        folder.mkdir()
        report, evaluations[where.name] = {}, {}
        for alg in spec.algorithms:
            console.rule(f"{alg}: {where.name}, budget {spec.budget}")
            report[alg], evaluations[where.name][alg] = stress_one(where, alg, spec, folder, console)
            if show is not None:
                show(alg, evaluations[where.name][alg])
        results[where.name] = {"instance": None if spec.instance is None else str(spec.instance), "algorithms": report}
    payload = {
        "budget": spec.budget,
        "seed": spec.seed,
        "weights": spec.weights,
        "training_seeds": list(spec.seeds),
        "scenarios": results,
        "scenario_options": dict(spec.scenario_options),
        "training_overrides": dict(spec.training),
    }
    atomic_write(out / "results.json", to_json(payload))
    return StressResult(payload, evaluations)
