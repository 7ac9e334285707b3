"""``redgraf benchmark``'s and ``redgraf tasks``' reports: tables, ``report.md`` and rliable's figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.io import atomic_write
from redgraf_env.plotting import save_figure
from redgraf_env.train.benchmark import BenchmarkResult
from redgraf_env.train.report import fmt

FEW_SEEDS = 5
"""Below this many seeds per (task, learner), a report warns that its confidence intervals say little."""


def few_runs_warning(payload: dict) -> str | None:
    """The warning for a benchmark whose CIs rest on fewer than ``FEW_SEEDS`` seeds per task, None otherwise."""
    seeds = len(payload["seeds"])
    if seeds >= FEW_SEEDS:
        return None
    return (
        f"Warning: {seeds} seed(s) per task; a 95% CI over so few runs says little (a narrow or zero-width interval "
        f"means the runs scored alike, not that the score is certain). Use {FEW_SEEDS} seeds or more to compare learners."
    )


def write_report(result: BenchmarkResult, out: Path, console: Console) -> None:
    """Write ``out/report.md`` and the figures, and print the table (and ``few_runs_warning``)."""
    atomic_write(out / "report.md", markdown(result.payload))
    figures(result.payload, result.matrices, out)
    console.print(table(result.payload))
    warning = few_runs_warning(result.payload)
    if warning:
        console.print(f"[yellow]{warning}[/]")
    console.print(f"report, figures and results in {out}")


def tasks_table(rows: list[dict]) -> Table:
    """The registered tasks (``redgraf_env.train.benchmark.task_rows``) as a table."""
    table = Table(title="redgraf_env tasks: score = steady max_i ||x_i - x*||, normalised (0 = random, 1 = reference)")
    for col in (
        "id",
        "filter",
        "instances",
        "agents",
        "obs (agent / joint)",
        "act / agent",
        "horizon",
        "random",
        "reference",
        "by",
    ):
        table.add_column(col, justify="right" if col not in ("id", "filter", "by") else "left", no_wrap=True)
    for r in rows:
        table.add_row(
            r["id"],
            r["algorithm"],
            r["instances"],
            str(r["agents"]),
            f"{r['obs_size']} / {r['joint_obs_size']}",
            str(r["action_size"]),
            str(r["horizon"]),
            fmt(r["random"], 4, "-"),
            fmt(r["reference"], 4, "-"),
            r["reference_attack"] or "-",
        )
    return table


def markdown_tasks(rows: list[dict]) -> str:
    """The tasks table in markdown (the README's)."""
    lines = [
        "| task | filter | instances | agents | obs (agent / joint) | action / agent | horizon | random | reference (attack) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ref = "-" if r["reference"] is None else f"{r['reference']:.4g} ({r['reference_attack']})"
        rnd = "-" if r["random"] is None else f"{r['random']:.4g}"
        lines.append(
            f"| `{r['id']}` | {r['algorithm']} | {r['instances']} | {r['agents']} | {r['obs_size']} / "
            f"{r['joint_obs_size']} | {r['action_size']} | {r['horizon']} | {rnd} | {ref} |"
        )
    return "\n".join(lines)


def _ci(value: float, ci: list[float]) -> str:
    return f"{value:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def markdown(payload: dict) -> str:
    """The benchmark's results as a markdown table: per algorithm the IQM and optimality gap with their CIs, and the
    mean normalised score per task."""
    tasks, algos = payload["tasks"], payload["algos"]
    lines = [
        f"# Benchmark: {len(tasks)} tasks, seeds {payload['seeds']}, {payload['timesteps']:,} steps per run",
        "",
        "Normalised score (raw - random) / (reference - random) of steady max_i ||x_i - x*|| (0 = the paper's random "
        "attack, 1 = the strongest reference attack); IQM and optimality gap over all runs and tasks with 95% "
        "stratified-bootstrap CIs (rliable).",
        "",
        *([f"**{w}**", ""] if (w := few_runs_warning(payload)) else []),
        "| algo | IQM [95% CI] | optimality gap [95% CI] | " + " | ".join(tasks) + " |",
        "|---|---|---|" + "---|" * len(tasks),
    ]
    for name, a in algos.items():
        cells = " | ".join(f"{v:.3f}" for v in a["per_task_mean"])
        lines.append(
            f"| {name} | {_ci(a['iqm'], a['ci'])} | {_ci(a['optimality_gap'], a['optimality_gap_ci'])} | {cells} |"
        )
    lines += ["", "| task | random | reference | reference attack |", "|---|---|---|---|"]
    for t, r in payload["reference"].items():
        lines.append(f"| {t} | {r['random']:.4g} | {r['reference']:.4g} | {r['reference_attack']} |")
    pi = payload["probability_of_improvement"]
    if pi:
        lines += ["", "| P(X > Y) | [95% CI] |", "|---|---|"]
        lines += [f"| {k.replace(',', ' > ')} | {_ci(v['p'], v['ci'])} |" for k, v in pi.items()]
    return "\n".join(lines) + "\n"


def table(payload: dict) -> Table:
    table = Table(title="benchmark: normalised scores (0 = random attack, 1 = strongest reference attack)")
    for col in ("algo", "IQM [95% CI]", "optimality gap [95% CI]", *payload["tasks"]):
        table.add_column(col, justify="right", no_wrap=True)
    for name, a in payload["algos"].items():
        table.add_row(
            name,
            _ci(a["iqm"], a["ci"]),
            _ci(a["optimality_gap"], a["optimality_gap_ci"]),
            *(f"{v:.3f}" for v in a["per_task_mean"]),
        )
    return table


def figures(payload: dict, matrices: dict[str, np.ndarray], out: Path) -> list[Path]:
    """``intervals.png`` (IQM and optimality gap with CIs), ``profiles.png`` (performance profiles with bands) and,
    with two algorithms or more, ``improvement.png`` (probability of improvement), through rliable's plot_utils."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    from redgraf_env.statistics import performance_profile

    algos = list(matrices)
    paths = []
    points = {a: np.array([payload["algos"][a]["iqm"], payload["algos"][a]["optimality_gap"]]) for a in algos}
    cis = {a: np.array([payload["algos"][a]["ci"], payload["algos"][a]["optimality_gap_ci"]]).T for a in algos}
    fig, _ = plot_utils.plot_interval_estimates(
        points, cis, ["IQM", "Optimality gap"], algorithms=algos, row_height=0.6, xlabel_y_coordinate=-0.6 / len(algos)
    )
    paths.append(save_figure(fig, out / "intervals.png", bbox_inches="tight"))
    top = max(1.5, max(float(m.max()) for m in matrices.values()))
    taus = np.linspace(min(0.0, min(float(m.min()) for m in matrices.values())), top, 61)
    profiles, bands = performance_profile(matrices, taus)
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=bands, ax=ax)
    ax.legend(ax.get_lines()[: len(algos)], algos, loc="upper right")
    ax.axvline(1.0, color="k", lw=0.8, ls="--")
    ax.set_title("performance profiles (1 = strongest reference attack)")
    paths.append(save_figure(fig, out / "profiles.png", bbox_inches="tight"))
    pairs = {
        f"{x},{y}": payload["probability_of_improvement"][f"{x},{y}"]
        for i, x in enumerate(algos)
        for y in algos[i + 1 :]
    }
    if pairs:
        fig = plot_utils.plot_probability_of_improvement(
            {k: v["p"] for k, v in pairs.items()}, {k: np.array(v["ci"]) for k, v in pairs.items()}
        )
        paths.append(
            save_figure(fig if hasattr(fig, "savefig") else fig.figure, out / "improvement.png", bbox_inches="tight")
        )
    return paths
