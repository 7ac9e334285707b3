"""``redgraf stress``: how close does the strongest attack we can find get to each filter's R* bound?

Per algorithm: (1) the theory's quantities and whether their assumptions hold, (2) every attack of the library,
(3) a PPO attacker trained within the budget, all evaluated like ``redgraf attack``, and (4) the verdict: the
strongest attack (largest steady-state max_i ||x_i - x_c||), its tightness max_i ||x_i - x_c|| / R*, and a violation
flag when, where every assumption of the theorem holds, an episode's steady state exceeds R* (or max_i ||x_i - x*||
exceeds 2R*); its trajectory is then saved for inspection.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from redgraf_env.agents import ATTACKS, load, make_attack
from redgraf_env.train.attack import attack_figure, ranked_table, run_attacks
from redgraf_env.train.output import make_console, write_json
from redgraf_env.train.train import train
from rich.console import Console
from rich.panel import Panel
from rich.table import Table

from redgraf_env.checks import check_setup
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import Evaluation, evaluate, strongest_attack, violations
from redgraf_env.instance import resolve_scenario
from redgraf_env.io import atomic_write, to_json
from redgraf_env.scenario import Scenario
from redgraf_env.theory import analyse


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
    return out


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
) -> dict:
    rob = check_setup(sc, algorithm, robustness_check)  # the one check of this (instance, filter)
    results = run_attacks(sc, algorithm, list(ATTACKS), budget.episodes, budget.steps, seed, console)
    model_dir = out / "models" / algorithm
    train(
        algorithm,
        "ppo",
        sc.name,
        budget.timesteps,
        seed=seed,
        out=model_dir,
        instance_seed=sc.seed,
        progress_bar=True,
        console=console,
        instance=instance,
        robustness_check=robustness_check,
    )
    learned = load(model_dir)
    results["learned"] = evaluate(sc, algorithm, learned, budget.episodes, budget.steps, seed)
    if whitebox:
        with console.status(f"{algorithm}: white-box search"):
            wb = make_attack("whitebox", horizon=budget.steps)
            results["whitebox"] = evaluate(sc, algorithm, wb, budget.episodes, budget.steps, seed)
        console.print(
            f"{algorithm}: white-box search {wb.seconds:.0f} s, exact scores of its candidates {wb.exact_scores}"
        )
    theory = analyse(sc, algorithm).to_dict()
    robust = None if rob is None else rob.holds(theory["robustness_needed"])
    assumptions = theory["R_star"] is not None and robust is True
    strongest = strongest_attack(results)
    tight = strongest.summary()["ratio_R"]
    violation = False
    for ev in results.values():
        bad = violations(ev)
        if assumptions and bad.any():
            violation = True
            b = int(np.flatnonzero(bad)[0])
            rerun = evaluate(
                sc,
                algorithm,
                learned if ev.name == "learned" else ATTACKS[ev.name](),
                budget.episodes,
                budget.steps,
                seed,
                record=True,
            )
            path = out / f"counterexample_{algorithm}_{ev.name}.npz"
            np.savez_compressed(
                path, episode=b, R_star=ev.R_star[b], **{k: v[:, b] for k, v in rerun.run.trajectory.items()}
            )
            console.print(
                Panel(
                    f"[bold red]{algorithm}: {ev.name} breaks the bound in episode {b}[/] "
                    f"(max ||x_i - x_c|| = {ev.per_episode['max_dist_xc'][b]:.4g}, R* = {ev.R_star[b]:.4g});"
                    f" trajectory in {path}",
                    title="VIOLATION",
                )
            )
    console.print(ranked_table(algorithm, results))
    attack_figure(algorithm, results, out / f"curves_{algorithm}.png", top=6)
    return {
        "theory": theory,
        "robustness": None
        if rob is None
        else {**rob.to_dict(), "needed": theory["robustness_needed"], "holds": robust},
        "assumptions_hold": assumptions,
        "attacks": {name: _means(ev) for name, ev in results.items() if name not in ("learned", "whitebox")},
        **({"whitebox": _means(results["whitebox"])} if whitebox else {}),
        "learned": {**_means(results["learned"]), "model": str(model_dir)},
        "strongest": strongest.name,
        "tightness": None if tight is None else tight["mean"],
        "violation": violation,
        "_results": results,
    }


def _entry(r: dict, name: str) -> dict:
    """One filter's figures of attack ``name`` (the learned and white-box attacks are kept apart from the rest)."""
    return r[name] if name in ("learned", "whitebox") else r["attacks"][name]


def ratio_figure(report: dict, path: Path) -> Path:
    """Heat map of achieved steady-state max_i ||x_i - x_c|| / R* per filter (rows) and attack (columns)."""
    import matplotlib.pyplot as plt

    algs = list(report)
    names = [*ATTACKS, "learned", *(["whitebox"] if any("whitebox" in r for r in report.values()) else [])]
    grid = np.full((len(algs), len(names)), np.nan)
    for r, alg in enumerate(algs):
        for c, name in enumerate(names):
            entry = _entry(report[alg], name)
            grid[r, c] = np.nan if entry["ratio_R"] is None else entry["ratio_R"]
    fig, ax = plt.subplots(figsize=(1 + 0.6 * len(names), 1.2 + 0.6 * len(algs)))
    cmap = plt.get_cmap("magma").copy()
    cmap.set_bad("0.85")
    im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, aspect="auto")
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(algs)), algs)
    for r in range(len(algs)):
        for c in range(len(names)):
            text = "n/a" if np.isnan(grid[r, c]) else f"{grid[r, c]:.2g}"
            ax.text(
                c,
                r,
                text,
                ha="center",
                va="center",
                fontsize=6,
                color="w" if np.isfinite(grid[r, c]) and grid[r, c] < np.nanmax(grid) / 2 else "k",
            )
    fig.colorbar(im, ax=ax, label="max ||x_i - x_c|| / R*")
    ax.set_title("achieved / R* (n/a: R* does not apply)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _markdown(report: dict, scenario: str, budget: str, seed: int) -> str:
    lines = [f"# Stress test: {scenario} scenario, seed {seed}, budget {budget}", ""]
    lines += [
        "| filter | R* | assumptions | strongest | max ‖x_i−x_c‖ | tightness | learned | random | violation |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for alg, r in report.items():
        R = r["theory"]["R_star"]
        best = _entry(r, r["strongest"])
        R_text = "n/a" if R is None else f"{R:.4g}"
        tight = "n/a" if r["tightness"] is None else f"{r['tightness']:.3g}"
        lines.append(
            f"| {alg} | {R_text} | {'hold' if r['assumptions_hold'] else 'not all'} | {r['strongest']} | "
            f"{best['max_dist_xc']:.4g} | {tight} | {r['learned']['max_dist_xc']:.4g} | "
            f"{r['attacks']['random']['max_dist_xc']:.4g} | {'**YES**' if r['violation'] else 'no'} |"
        )
    lines += ["", "![achieved / R*](ratio.png)", ""]
    for alg, r in report.items():
        th, rob = r["theory"], r["robustness"] or {}
        fmt = lambda v: "n/a" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
        lines += [
            f"## {alg}",
            "",
            "| gamma | x_c | r_c | R* | 2R* | rate | reduction | robustness needed | certified |",
            "|---|---|---|---|---|---|---|---|---|",
            f"| {fmt(th['gamma'])} | {th['x_c_source']} | {fmt(th['r_c'])} | {fmt(th['R_star'])} | "
            f"{fmt(th['two_R_star'])} | {fmt(th['rate'])} | {th['reduction'] or 'none'} | "
            f"{th['robustness_needed']} | {rob.get('lower', '?')}..{rob.get('upper', '?')} "
            f"({'holds' if rob.get('holds') else 'not certified'}) |",
            "",
            f"Theory: {th['reason']}",
            "",
        ]
        lines += ["| attack | max ‖x_i−x*‖ | ‖x̄−x*‖ | max ‖x_i−x_c‖ | / R* | diameter |", "|---|---|---|---|---|---|"]
        rows = {**r["attacks"], **{k: r[k] for k in ("learned", "whitebox") if k in r}}
        for name, e in sorted(rows.items(), key=lambda kv: -kv[1]["max_dist"]):
            ratio = "n/a" if e["ratio_R"] is None else f"{e['ratio_R']:.3g}"
            lines.append(
                f"| {name} | {e['max_dist']:.4g} | {e['dist']:.4g} | {e['max_dist_xc']:.4g} | {ratio} | "
                f"{e['diameter']:.4g} |"
            )
        lines += ["", f"![{alg}](curves_{alg}.png)", ""]
    return "\n".join(lines)


def stress(
    algorithms: list[str],
    scenario: str = "paper",
    budget: str = "quick",
    seed: int = 44,
    out: Path = Path("runs/stress"),
    json_path: Path | None = None,
    robustness_check: str = "strict",
    instance: Path | None = None,
    whitebox: bool = False,
    overwrite: bool = False,
    console: Console | None = None,
) -> dict:
    """Stress-test every algorithm into ``out``, a fresh folder: one that holds files is refused unless ``overwrite``
    (which deletes it first), so a report never mixes two runs."""
    import shutil

    console = console or make_console()
    plan = BUDGETS[budget]
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise ConfigurationError(
                f"{out} already holds a stress run: give another --out, or --overwrite to replace it"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    report = {}
    for alg in algorithms:
        console.rule(f"{alg}: {scenario} scenario, budget {budget}")
        sc = resolve_scenario(scenario, seed, instance)
        report[alg] = stress_one(sc, alg, plan, seed, out, console, robustness_check, instance, whitebox)
    for r in report.values():
        r.pop("_results")
    table = Table(
        title=f"stress test ({scenario}, {budget}): strongest attack per filter; learned vs others: ratio of "
        "steady max|x_i-x*|"
    )
    for col in (
        "filter",
        "R*",
        "strongest",
        "max|x_i-x_c|",
        "/R*",
        "learned",
        "vs random",
        "vs best hand",
        "violation",
    ):
        table.add_column(col, justify="right")
    for alg, r in report.items():
        hand = max(r["attacks"].values(), key=lambda e: e["max_dist"])
        best = _entry(r, r["strongest"])
        R = r["theory"]["R_star"]
        table.add_row(
            alg,
            "n/a" if R is None else f"{R:.4g}",
            r["strongest"],
            f"{best['max_dist_xc']:.4g}",
            "n/a" if r["tightness"] is None else f"{r['tightness']:.3g}",
            f"{r['learned']['max_dist_xc']:.4g}",
            f"{r['learned']['max_dist'] / r['attacks']['random']['max_dist']:.2f}",
            f"{r['learned']['max_dist'] / hand['max_dist']:.2f}",
            "[bold red]YES[/]" if r["violation"] else "no",
        )
    console.print(table)
    ratio_figure(report, out / "ratio.png")
    atomic_write(out / "report.md", _markdown(report, scenario, budget, seed))
    payload = {
        "scenario": scenario if instance is None else None,
        "instance": None if instance is None else str(instance),
        "budget": budget,
        "seed": seed,
        "algorithms": report,
    }
    atomic_write(out / "results.json", to_json(payload))
    console.print(f"wrote {out / 'report.md'}, {out / 'results.json'}, {out / 'ratio.png'}")
    write_json(json_path, payload, console)
    return payload
