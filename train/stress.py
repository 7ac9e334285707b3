"""``redgraf stress``: how close does the strongest attack we can find get to each filter's R* bound?

Per scenario (``paper`` and ``tight`` by default) and algorithm: (1) the theory's quantities and whether their
assumptions hold, (2) every attack of the library and those a search found (``FOUND``), (3) a PPO attacker trained
within the budget, ``residual`` actions over the strongest attack of (2) that a residual can start from
(``residual_base``: ``cem`` as its fitted theta; with ``warm_start``, cloned first from the white-box attack,
``redgraf_env.train.clone.whitebox_overrides``, and trained again without it where it falls below the residual base, the
gate of ``stress_one``), all evaluated like ``redgraf attack`` (``redgraf_env.evaluation``), and (4) the verdict
(``evaluation.verdict``): the strongest attack, its tightness achieved / R*, achieved / C, the attack-free floor and the
attack effect, and a violation flag when, where the assumptions hold, an episode's steady state exceeds R* (or max_i
||x_i - x*|| exceeds 2R*), or, for CWTM and RVO, any step breaks the any-time bound or the cap; its trajectory is then
saved for inspection.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.panel import Panel
from rich.table import Table

from redgraf_env.agents import ATTACKS, FOUND, PLUGGED, Attack, Directional, load, make_attack
from redgraf_env.agents.registry import RESIDUAL_BASES
from redgraf_env.certify import certify, guarantee
from redgraf_env.checks import check_setup
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import Evaluation, anytime_violations, evaluate, verdict, violations
from redgraf_env.instance import resolve_scenario
from redgraf_env.io import atomic_write, to_json
from redgraf_env.plotting import save_figure
from redgraf_env.scenario import Scenario
from redgraf_env.statistics import seed_statistics
from redgraf_env.theory import analyse
from redgraf_env.train.attack import attack_figure, ranked_table, run_attacks
from redgraf_env.train.clone import whitebox_overrides
from redgraf_env.train.output import make_console, one_writer, write_json
from redgraf_env.train.train import parse_overrides, scenario_overrides, train


@dataclass(frozen=True)
class Budget:
    episodes: int
    steps: int
    timesteps: int


BUDGETS = {
    "quick": Budget(episodes=4, steps=150, timesteps=50_000),
    "standard": Budget(episodes=16, steps=300, timesteps=200_000),
    "full": Budget(episodes=32, steps=500, timesteps=1_000_000),
}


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
    evaluations: dict[int, Evaluation], models: Path, cloned: dict[int, Evaluation], kept: dict[int, bool]
) -> dict:
    """Per metric, the training seeds' IQM, 95% CI and per-seed figures (``redgraf_env.statistics``); with a warm
    start, ``cloned_max_dist``: the same for the clones before RL, and ``warm_kept``: per seed, whether the learned
    attacker is the warm-started run (else the gate trained it again without the warm start)."""
    stats = {}
    for key in LEARNED_METRICS:
        per_seed = [ev.mean(key) for ev in evaluations.values()]
        stats[key] = None if not np.isfinite(per_seed).all() else seed_statistics(per_seed)
    if cloned:
        stats["cloned_max_dist"] = seed_statistics([ev.mean("max_dist") for ev in cloned.values()])
        stats["warm_kept"] = [kept[s] for s in evaluations]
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


def residual_base(results: dict[str, Evaluation], attacks: dict[str, Attack]) -> tuple[str, Attack, dict]:
    """The learned attackers' ``residual`` base: the strongest attack of the run (steady max_i ||x_i - x*||) that a
    residual can start from, a formula attack (``RESIDUAL_BASES``), one a search found (``FOUND``) or the
    ``directional`` theta that ``cem`` fitted; its name, the attack it plays and the ``redgraf train`` overrides."""
    startable = [name for name in (*RESIDUAL_BASES, *FOUND, "cem") if name in results]
    name = max(startable, key=lambda n: results[n].mean("max_dist"))
    if name != "cem":
        return name, attacks[name], {"env.base_attack": name}
    theta = attacks[name].theta
    return (
        name,
        Directional(theta),
        {"env.base_attack": "directional", "env.base_params.theta": [float(t) for t in theta]},
    )


def stress_one(
    sc: Scenario,
    algorithm: str,
    budget: Budget,
    seed: int,
    out: Path,
    console: Console,
    robustness_check: str,
    instance: Path | None = None,
    whitebox: bool = False,
    seeds: tuple[int, ...] = (0,),
    scenario_options: dict | None = None,
    warm_start: bool = False,
    training: tuple[str, ...] = (),
    weights: str = "random",
) -> dict:
    """Every attack (and a PPO attacker trained within the budget per training seed in ``seeds``, the instance
    unchanged; with ``warm_start``, cloned from the white-box attack first, which ``whitebox`` alone only scores;
    ``training``: ``redgraf train --set`` overrides of its configuration, applied last) on one (instance, filter),
    the verdict (``evaluation.verdict``, every seed's attacker a candidate) and the figures; counterexamples are saved
    where a bound whose assumptions hold is broken."""
    rob = check_setup(sc, algorithm, robustness_check)  # the one check of this (instance, filter)

    def play(attack: Attack, s: int = seed) -> Evaluation:
        return evaluate(sc, algorithm, attack, budget.episodes, budget.steps, s, weights=weights)

    attacks: dict[str, Attack] = {}
    names = [*ATTACKS, *FOUND, *PLUGGED]
    results = run_attacks(sc, algorithm, names, budget.episodes, budget.steps, seed, console, attacks, weights)
    learned, cloned = {}, {}
    base, base_attack, base_sets = residual_base(results, attacks)
    warm = None
    if whitebox or warm_start:
        with console.status(f"{algorithm}: white-box search"):
            attacks["whitebox"] = wb = make_attack("whitebox", horizon=budget.steps)
            results["whitebox"] = play(wb)
        console.print(
            f"{algorithm}: white-box search {wb.seconds:.0f} s, exact scores of its candidates {wb.exact_scores}"
        )
        if warm_start:  # the learned attackers start as a clone of it (the same search, from the process's cache)
            warm = whitebox_overrides(wb.theta, budget.steps, wb.codec)
            console.print(
                f"{algorithm}: warm start {warm}"
                if warm
                else f"{algorithm}: no warm start: the white-box plan played is {wb.report()['chosen']['plan']!r} "
                f"through the {wb.codec!r} codec, which cloning cannot invert"
            )
    kept = {}

    def train_seed(s: int, folder: Path, start: dict) -> dict:
        return train(
            algorithm,
            "ppo",
            sc.name,
            budget.timesteps,
            seed=s,
            out=folder,
            instance_seed=sc.seed,
            progress_bar=True,
            console=console,
            instance=instance,
            robustness_check=robustness_check,
            # the callback keeps the policy that scores best under the stress test's own protocol (its episodes
            # and steps; the training seed's episodes, so the stress test's stay unseen)
            overrides={
                **base_sets,
                **start,
                "eval.episodes": budget.episodes,
                "eval.steps": budget.steps,
                **({"env.weights": weights} if weights != "random" else {}),
                **scenario_overrides(scenario_options or {}),
                **parse_overrides(training),
            },
        )

    for s in seeds:
        model_dir = out / "models" / algorithm / f"seed-{s}"
        best = train_seed(s, model_dir, warm or {})["best_max_dist"]
        if warm:
            cloned[s] = play(load(model_dir, which="cloned"))
            # the gate: a residual policy over ``base`` starts at ``base`` itself, so a warm start whose best, on the
            # training seed's episodes, is below ``base`` there may be worse than none: that seed is trained again
            # without it, and the run whose best (same episodes) is higher is the learned attacker
            floor = play(base_attack, s).mean("max_dist")
            kept[s] = bool(best >= floor)
            if not kept[s]:
                warm_dir, scratch_dir = (model_dir.with_name(f"{model_dir.name}-{k}") for k in ("warm", "scratch"))
                model_dir.rename(warm_dir)
                scratch = train_seed(s, scratch_dir, {})["best_max_dist"]
                kept[s] = bool(scratch < best)
                (warm_dir if kept[s] else scratch_dir).rename(model_dir)
                console.print(
                    f"{algorithm}, seed {s}: the warm start's best {best:.4g} is below {base}'s {floor:.4g} on the "
                    f"training seed's episodes; without it: {scratch:.4g}; the learned attacker is the "
                    + ("warm start" if kept[s] else "run without it")
                    + f" ({scratch_dir if kept[s] else warm_dir} keeps the other)"
                )
        name = learned_name(s)
        attacks[name] = load(model_dir)
        learned[s] = results[name] = play(attacks[name])
        learned[s].name = name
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
    console.print(ranked_table(algorithm, results))
    attack_figure(algorithm, results, out / f"curves_{algorithm}.png", top=6)
    hand = {name: _means(ev) for name, ev in results.items() if name in ATTACKS or name in PLUGGED}
    best_hand = max(hand, key=lambda n: hand[n]["max_dist"])
    return {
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
        **({"learned": learned_statistics(learned, out / "models" / algorithm, cloned, kept)} if learned else {}),
        "best_hand_made": {"name": best_hand, "max_dist": hand[best_hand]["max_dist"]},
        **found,
        **{k: v for k, v in certified.items() if k != "_per_step"},
        "violation": violation,
        "_results": results,
    }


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
    return (dist > bound[: dist.shape[0], None]).any(axis=0)


def _iqms(learned: dict) -> dict:
    """The learned attacker's row: the IQM over seeds of each metric (None where it does not apply)."""
    return {k: None if learned[k] is None else learned[k]["iqm"] for k in LEARNED_METRICS}


def _rows(r: dict) -> dict[str, dict]:
    """Every attack's figures of one filter, the learned attacker as its IQM over seeds."""
    return {
        **r["attacks"],
        **r["found"],
        **({"whitebox": r["whitebox"]} if "whitebox" in r else {}),
        **({"learned (IQM)": _iqms(r["learned"])} if "learned" in r else {}),
    }


def tightness_figure(report: dict, path: Path) -> Path:
    """Per filter, every attack's mean steady max_i ||x_i - x_c|| over R* (over the attack-free floor where R* does
    not apply), sorted, on an axis fitted to the attacks so that they separate; C / R* and the floor marked."""
    import matplotlib.pyplot as plt

    algs = list(report)
    fig, axes = plt.subplots(1, len(algs), figsize=(3.6 * len(algs), 4.6), squeeze=False)
    for ax, alg in zip(axes[0], algs, strict=True):
        r = report[alg]
        rows = _rows(r)
        by_R = r["R_star"] is not None
        floor = rows["none"]["max_dist_xc"]
        value = {n: e["max_dist_xc"] / (e["R_star"] if by_R and e["R_star"] else floor) for n, e in rows.items()}
        order = sorted(value, key=value.get)
        colours = [
            "C3" if n == r["strongest"] else "C1" if n.startswith(("learned", "whitebox")) else "0.5" for n in order
        ]
        ax.barh(range(len(order)), [value[n] for n in order], color=colours)
        ax.set_yticks(range(len(order)), order, fontsize=7)
        low, high = min(value.values()), max(value.values())
        pad = 0.08 * (high - low) + 1e-12
        ax.set_xlim(max(0.0, low - pad), high + pad)
        marks = {"floor (none)": value["none"]}
        if by_R and r["cap"] is not None:
            marks["C / R*"] = r["cap"] / r["R_star"]
        off = []
        for (label, x), ls in zip(marks.items(), (":", "--"), strict=False):
            if ax.get_xlim()[0] <= x <= ax.get_xlim()[1]:
                ax.axvline(x, color="k", ls=ls, lw=1, label=label)
            else:
                off.append(f"{label} = {x:.3g} off-scale")
        xlabel = "max‖x_i−x_c‖ / R*" if by_R else "max‖x_i−x_c‖ / floor (R* n/a)"
        ax.set_xlabel("\n".join([xlabel, *off]), fontsize=8)
        ax.set_title(f"{alg}: strongest {r['strongest']}", fontsize=9)
        ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    return save_figure(fig, path)


def _vs(r: dict, attack: str) -> str:
    """The learned attacker against ``attack`` in steady max_i ||x_i - x*||: IQM over seeds and the CI's ends."""
    stats, ref = r["learned"]["max_dist"], r["attacks"][attack]["max_dist"]
    lo, hi = stats["ci"]
    spread = f" [{lo / ref:.2f}, {hi / ref:.2f}]" if len(stats["per_seed"]) > 1 else ""
    return f"{stats['iqm'] / ref:.2f}{spread}"


def _fmt(v, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}g}" if isinstance(v, float) else str(v)


HEADLINE = (
    "Every distance is the mean steady max_i ‖x_i − x_c‖ (x_c = c* for CWTM/RVO, the run's y[∞] for SDFD/SDMMFD). "
    "R* and C are per-episode means for the strongest attack's runs (x_c from its runs); R* bound: the a-priori "
    "figure (Lemma's r_c bound). tightness = achieved / R*; effect = (achieved − floor) / (C − floor), floor = the "
    "`none` attack. strongest: largest tightness where R* applies, else largest max_i ‖x_i − x*‖."
)


def _markdown(scenarios: dict, budget: str, seed: int) -> str:
    lines = [f"# Stress test: budget {budget}, seed {seed}", "", HEADLINE, ""]
    for name, report in scenarios.items():
        lines += [
            f"## {name}",
            "",
            "| filter | assumptions | strongest | achieved | R* | R* bound | tightness | C | achieved / C | floor | "
            "effect | certified | bracket | learned / random (max‖x_i−x*‖) | any-time bound | violation |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for alg, r in report.items():
            learned = "n/a" if "learned" not in r else _vs(r, "random")
            anytime = "n/a" if r["anytime_violation"] is None else "broken" if r["anytime_violation"] else "holds"
            lines.append(
                f"| {alg} | {'hold' if r['assumptions_hold'] else 'not all'} | {r['strongest']} | "
                f"{_fmt(r['achieved'], 4)} | {_fmt(r['R_star'], 4)} | {_fmt(r['R_star_bound'], 4)} | "
                f"{_fmt(r['tightness'])} | {_fmt(r['cap'], 4)} | {_fmt(r['cap_tightness'])} | {_fmt(r['floor'], 4)} | "
                f"{_fmt(r['attack_effect'])} | {_fmt(r.get('certified'), 4)} | {_fmt(r.get('bracket'))} | {learned} | "
                f"{anytime} | {'**YES**' if r['violation'] else 'no'} |"
            )
        lines += ["", f"![tightness]({name}/tightness.png)", ""]
        for alg, r in report.items():
            th = r["theory"]
            lines += [
                f"### {name}: {alg}",
                "",
                f"gamma {_fmt(th['gamma'])}, x_c {th['x_c_source']}, rate {_fmt(th['rate'])}, reduction "
                f"{th['reduction'] or 'none'}, cap rate q_C {_fmt(th['cap_rate'])}. Theory: {th['reason']}",
                "",
                _bracket_sentence(r),
                "",
                "| attack | max‖x_i−x_c‖ | / R* | / C | max‖x_i−x*‖ | ‖x̄−x*‖ | diameter |",
                "|---|---|---|---|---|---|---|",
            ]
            for attack, e in sorted(_rows(r).items(), key=lambda kv: -kv[1]["max_dist_xc"]):
                lines.append(
                    f"| {attack} | {e['max_dist_xc']:.4g} | {_fmt(e['ratio_R'])} | {_fmt(e['ratio_C'])} | "
                    f"{e['max_dist']:.4g} | {e['dist']:.4g} | {e['diameter']:.4g} |"
                )
            lines += ["", f"![{alg}]({name}/curves_{alg}.png)", ""]
    return "\n".join(lines)


def _bracket_sentence(r: dict) -> str:
    """The verdict in words: between which two numbers the worst attack lies, and how far R* is above them."""
    rows = _rows(r)
    name = max(rows, key=lambda n: rows[n]["max_dist"] or 0.0)
    low = rows[name]["max_dist"]
    if r.get("certified") is None:
        return (
            f"The strongest attack found (`{name}`) reaches max‖x_i−x*‖ = {low:.4g}; no certified bound applies to "
            "this filter here (`redgraf_env.certify`), so the worst case is not bracketed."
        )
    high = r["certified"]
    words = (
        f"On this instance the worst any attacker can do lies between {low:.4g} (`{name}`) and {high:.4g} (certified, "
        f"{r['certified_kind']}) in max‖x_i−x*‖: B/A = {high / low:.3g}."
    )
    R = r["theory"].get("R_star_bound")
    if R is not None and r.get("certified_xc"):
        words += f" R* (a priori) is {R / r['certified_xc']:.3g} times the certified bound around x_c ({r['certified_xc']:.4g})."
    return words


def _table(name: str, budget: str, report: dict) -> Table:
    table = Table(title=f"stress test ({name}, {budget}): mean steady max‖x_i−x_c‖ of the strongest attack per filter")
    for col in (
        "filter",
        "strongest",
        "achieved",
        "R*",
        "tight",
        "C",
        "/C",
        "floor",
        "effect",
        "certified",
        "bracket",
        "learned/random",
        "learned/best hand",
        "any-time",
        "violation",
    ):
        table.add_column(col, justify="right")
    for alg, r in report.items():
        ratios = ("-", "-")
        if "learned" in r:
            ratios = (
                _vs(r, "random"),
                _vs(r, r["best_hand_made"]["name"]),
            )
        anytime = "n/a" if r["anytime_violation"] is None else "[red]broken[/]" if r["anytime_violation"] else "holds"
        table.add_row(
            alg,
            r["strongest"],
            _fmt(r["achieved"], 4),
            _fmt(r["R_star"], 4),
            _fmt(r["tightness"]),
            _fmt(r["cap"], 4),
            _fmt(r["cap_tightness"]),
            _fmt(r["floor"], 4),
            _fmt(r["attack_effect"]),
            _fmt(r.get("certified"), 4),
            _fmt(r.get("bracket")),
            *ratios,
            anytime,
            "[bold red]YES[/]" if r["violation"] else "no",
        )
    return table


def fresh_folder(out: Path, overwrite: bool, what: str) -> None:
    """Make ``out`` an empty folder: one that holds files is refused unless ``overwrite`` (which deletes it first),
    so a report never mixes two runs."""
    import shutil

    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise ConfigurationError(f"{out} already holds a {what}: give another --out, or --overwrite to replace it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


@one_writer("redgraf stress")
def stress(
    algorithms: list[str],
    scenarios: list[str] | str = ("paper", "tight"),
    budget: str = "quick",
    seed: int = 44,
    out: Path = Path("runs/stress"),
    json_path: Path | None = None,
    robustness_check: str = "strict",
    instance: Path | None = None,
    whitebox: bool = False,
    overwrite: bool = False,
    seeds: tuple[int, ...] = (0,),
    console: Console | None = None,
    scenario_options: dict | None = None,
    warm_start: bool = False,
    training: tuple[str, ...] = (),
    weights: str = "random",
) -> dict:
    """Stress-test every algorithm on every scenario (or on ``instance``) into ``out``, a fresh folder
    (``fresh_folder``): OUT/<scenario>/ holds the figures, OUT/report.md and OUT/results.json everything.
    ``scenario_options`` apply to every scenario (and to the learned attackers' environments)."""
    console = console or make_console()
    plan = BUDGETS[budget]
    names = [scenarios] if isinstance(scenarios, str) else list(scenarios)
    if instance is not None:
        names = [Path(instance).stem]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ConfigurationError(f"scenarios {repeated} are named more than once: name each once")
    if instance is not None:
        resolve_scenario(instance=instance)  # an unreadable file is refused before the folder is made
    fresh_folder(out, overwrite, "stress run")
    results = {}
    for name in names:
        folder = out / name
        folder.mkdir()
        report = {}
        for alg in algorithms:
            console.rule(f"{alg}: {name}, budget {budget}")
            sc = resolve_scenario(name if instance is None else "paper", seed, instance, **(scenario_options or {}))
            report[alg] = stress_one(
                sc,
                alg,
                plan,
                seed,
                folder,
                console,
                robustness_check,
                instance,
                whitebox,
                tuple(seeds),
                scenario_options,
                warm_start,
                tuple(training),
                weights,
            )
        for r in report.values():
            r.pop("_results")
        console.print(_table(name, budget, report))
        tightness_figure(report, folder / "tightness.png")
        results[name] = {"instance": None if instance is None else str(instance), "algorithms": report}
    atomic_write(out / "report.md", _markdown({n: r["algorithms"] for n, r in results.items()}, budget, seed))
    payload = {"budget": budget, "seed": seed, "weights": weights, "training_seeds": list(seeds), "scenarios": results}
    payload["scenario_options"] = scenario_options or {}
    payload["training_overrides"] = list(training)
    atomic_write(out / "results.json", to_json(payload))
    console.print(f"wrote {out / 'report.md'}, {out / 'results.json'} and the figures under {out}/<scenario>/")
    write_json(json_path, payload, console)
    return payload
