"""``redgraf benchmark``'s and ``redgraf tasks``' reports: tables, ``report.md`` and rliable's figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.io import atomic_write
from redgraf_env.plotting import save_figure
from redgraf_env.train.benchmark import BenchmarkResult
from redgraf_env.train.report import fmt, markdown_table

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


TASK_COLUMNS = (
    "id",
    "filter",
    "codec",
    "instances",
    "agents",
    "obs (agent / joint)",
    "act",
    "horizon",
    "floor (attack)",
    "reference (attack)",
    "zero",
    "uniform",
    "random",
)
"""The tasks table: raw figures of the floor and the reference, and the normalised scores of the attackers that
learned nothing (zero: the zero action; uniform: uniformly random actions; random: the paper's random attack)."""


def _task_cells(r: dict) -> list[str]:
    def named(value, attack) -> str:
        return "-" if value is None else f"{value:.4g} ({attack})"

    return [
        r["id"],
        r["algorithm"],
        r["codec"],
        r["instances"],
        str(r["agents"]),
        f"{r['obs_size']} / {r['joint_obs_size']}",
        str(r["action_size"]),
        str(r["horizon"]),
        named(r["floor"], r["floor_attack"]),
        named(r["reference"], r["reference_attack"]),
        *(fmt(r[f"{k}_score"], 2, "-") for k in ("zero_action", "random_action", "random")),
    ]


def tasks_table(rows: list[dict]) -> Table:
    """The registered tasks (``redgraf_env.train.benchmark.task_rows``) as a table."""
    table = Table(
        title="redgraf_env tasks: score = steady max_i ||x_i - x*||, normalised (0 = floor, 1 = reference); the last "
        "three columns: what attackers that learned nothing score"
    )
    for col in TASK_COLUMNS:
        table.add_column(col, justify="left" if col in ("id", "filter", "codec") else "right", no_wrap=True)
    for r in rows:
        table.add_row(*_task_cells(r))
    return table


def markdown_tasks(rows: list[dict]) -> str:
    """The tasks table in markdown (the README's)."""
    return "\n".join(markdown_table(TASK_COLUMNS, [[f"`{r['id']}`", *_task_cells(r)[1:]] for r in rows]))


def _ci(value: float, ci: list[float]) -> str:
    return f"{value:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def markdown(payload: dict, figures: bool = True) -> str:
    """The benchmark's results as a markdown table: per algorithm the IQM and optimality gap with their CIs, and the
    mean normalised score per task, then the tasks' floors and references and the learning curves (``curve_lines``;
    ``figures``: with a link to ``curves.png``)."""
    tasks, algos = payload["tasks"], payload["algos"]
    lines = [
        f"# Benchmark: {len(tasks)} tasks, seeds {payload['seeds']}, {payload['timesteps']:,} steps per run",
        "",
        "Normalised score (raw - floor) / (reference - floor) of steady max_i ||x_i - x*|| (0 = the floor: the paper's "
        "random attack in v1 tasks, the strongest attacker that learned nothing in v2 ones; 1 = the strongest "
        "reference attack, or on the `small` tasks the exact optimum, which nothing can exceed); IQM and optimality gap over all runs and tasks with 95% stratified-bootstrap CIs "
        "(rliable). `zero action`: what the policy's zero action scores (in v1 tasks: its residual base), the "
        "starting point learning is measured from.",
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
    lines.append("| zero action | - | - | " + " | ".join(_zero(payload)) + " |")
    lines += [
        "",
        "| task | floor (attack) | reference (attack) | zero action | random actions | random attack |",
        "|---|---|---|---|---|---|",
    ]
    exact = any(r.get("strongest_attack") for r in payload["reference"].values())
    if exact:
        lines[-2:] = [lines[-2] + " strongest known attack (score) |", lines[-1] + "---|"]
    for t, r in payload["reference"].items():
        score = r.get("strongest_score")  # None where the reference is the strongest attack itself
        strongest = f" {r.get('strongest_attack') or r['reference_attack']} ({1.0 if score is None else score:.3f}) |"
        lines.append(
            f"| {t} | {r['floor']:.4g} ({r['floor_attack']}) | {r['reference']:.4g} ({r['reference_attack']}) | "
            f"{r['zero_action_score']:.3f} | {r['random_action_score']:.3f} | {r['random_score']:.3f} |"
            + (strongest if exact else "")
        )
    lines += ["", *curve_lines(payload, figures)]
    pi = payload["probability_of_improvement"]
    if pi:
        lines += ["", "| P(X > Y) | [95% CI] |", "|---|---|"]
        lines += [f"| {k.replace(',', ' > ')} | {_ci(v['p'], v['ci'])} |" for k, v in pi.items()]
    return "\n".join(lines) + "\n"


CURVE_ROWS = 5
"""Evaluation points of the learning curves that ``report.md`` tabulates (the figure has them all)."""


def curve_lines(payload: dict, figures: bool = True) -> list[str]:
    """The learning curves (with ``figures``, a link to ``curves.png``) and, at ``CURVE_ROWS`` evenly spaced
    evaluations, their IQMs."""
    curves = payload["curves"]
    algos = list(curves)
    points = min(len(c["steps"]) for c in curves.values())
    rows = sorted({round(k * (points - 1) / (CURVE_ROWS - 1)) for k in range(CURVE_ROWS)})
    lines = [
        "Learning curves: the normalised score of the training callback's evaluations (on the training instances, "
        "so the last point need not equal the test score above) against steps; IQM over seeds and tasks, 95% "
        "bootstrap band" + ("; in the figure, the dashed line is the zero action's IQM." if figures else "."),
        "",
        *(["![learning curves](curves.png)", ""] if figures else []),
        "| steps | " + " | ".join(algos) + " |",
        "|---|" + "---|" * len(algos),
    ]
    for k in rows:
        cells = [_ci(curves[a]["iqm"][k], [curves[a]["ci"][0][k], curves[a]["ci"][1][k]]) for a in algos]
        lines.append(f"| {curves[algos[0]]['steps'][k]:,.0f} | " + " | ".join(cells) + " |")
    return lines


def _zero(payload: dict) -> list[str]:
    """The zero action's normalised score per task."""
    return [f"{payload['reference'][t]['zero_action_score']:.3f}" for t in payload["tasks"]]


def table(payload: dict) -> Table:
    table = Table(title="benchmark: normalised scores (0 = floor, 1 = strongest reference attack)")
    for col in ("algo", "IQM [95% CI]", "optimality gap [95% CI]", *payload["tasks"]):
        table.add_column(col, justify="right", no_wrap=True)
    for name, a in payload["algos"].items():
        table.add_row(
            name,
            _ci(a["iqm"], a["ci"]),
            _ci(a["optimality_gap"], a["optimality_gap_ci"]),
            *(f"{v:.3f}" for v in a["per_task_mean"]),
        )
    table.add_row("zero action", "-", "-", *_zero(payload))
    return table


def figures(payload: dict, matrices: dict[str, np.ndarray], out: Path) -> list[Path]:
    """``intervals.png`` (IQM and optimality gap with CIs), ``profiles.png`` (performance profiles with bands), ``curves.png`` (learning curves, ``curve_lines``) and,
    with two algorithms or more, ``improvement.png`` (probability of improvement), through rliable's plot_utils."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter
    from rliable import plot_utils

    from redgraf_env.statistics import iqm, performance_profile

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
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, c in payload["curves"].items():
        (line,) = ax.plot(c["steps"], c["iqm"], label=name)
        ax.fill_between(c["steps"], c["ci"][0], c["ci"][1], color=line.get_color(), alpha=0.2)
    zero = [payload["reference"][t]["zero_action_score"] for t in payload["tasks"]]
    ax.axhline(iqm(zero), color="k", lw=0.8, ls="--", label="zero action")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:g}k"))
    ax.set(xlabel="training steps", ylabel="normalised score (IQM)", title="learning curves (training evaluations)")
    ax.legend(loc="best")
    paths.append(save_figure(fig, out / "curves.png", bbox_inches="tight"))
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
