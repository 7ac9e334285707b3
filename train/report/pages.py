"""The documentation's results pages, rendered from committed result files so that they cannot go stale.

Each ``docs/results/<name>.json`` holds ``{"provenance": {...}, "result": ...}``: the result as its command wrote it,
and where it comes from (``command``, ``commit``, ``date``, the machine's ``cpu`` and ``cores``, the packages).
``render_pages`` turns every file into ``docs/results/<name>.md`` with the renderer of its name (the same markdown the
commands write, from ``redgraf_env.train.report``) and the README's expected-cost table; ``scripts/render_results.py``
writes them, and ``tests/test_results_pages.py`` fails when a committed page differs from its rendering. Re-running a
result is running its command (``provenance.command``) and the renderer.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from redgraf_env.train.report import bench, benchmark, frontier, reproduce, stress

COSTS_START, COSTS_END = "<!-- costs: rendered by scripts/render_results.py -->", "<!-- costs: end -->"


def _provenance(name: str, p: dict) -> str:
    cpu = p.get("cpu", "?") + (f", {p['cores']} cores" if p.get("cores") else "")
    return (
        f"*Rendered from [`{name}.json`]({name}.json) by `python scripts/render_results.py`. Produced by "
        f"`{p.get('command', '?')}` at commit `{str(p.get('commit', '?'))[:12]}` on {cpu}, {p.get('date', '?')}.*"
    )


def _stress(result: dict) -> str:
    scenarios = {n: s["algorithms"] for n, s in result["scenarios"].items()}
    return stress.markdown(scenarios, result["budget"], result["seed"], figures=False)


def _costs(result: dict) -> str:
    return "# Expected cost\n\n" + costs_table(result)


def costs_table(result: dict) -> str:
    """The expected-cost table (the README's): CPU and wall minutes per command."""
    lines = ["| command | CPU time | wall time |", "|---|---|---|"]
    for row in result["commands"].values():
        lines.append(f"| `{row['command']}` | {_duration(row['cpu_s'])} | {_duration(row['wall_s'])} |")
    return "\n".join(lines) + "\n"


def _duration(seconds: float) -> str:
    return f"{seconds:.1f} s" if seconds < 60 else f"{seconds / 60:.1f} min"


def _brackets(result: dict) -> str:
    lines = [
        "# Certified bound / strongest attack",
        "",
        f"Per instance, filter and weights: the certified bound on limsup max_i ‖x_i − x*‖ (`redgraf_env.certify`), "
        f"the strongest attack of the library ({result['episodes']} episodes x {result['steps']} steps per attack) "
        "and the bracket certified / strongest.",
        "",
        "| scenario | seed | filter | weights | holds for | certified | strongest attack | bracket |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        cert = "diverges" if r["certified"] is None else f"{r['certified']:.4g}"
        bracket = "-" if r["bracket"] is None else f"{r['bracket']:.3f}"
        lines.append(
            f"| {r['scenario']} | {r['seed']} | {r['filter']} | {r['weights']} | {r['kind']} | {cert} | "
            f"{r['strongest']:.4g} (`{r['strongest_attack']}`) | {bracket} |"
        )
    return "\n".join(lines) + "\n"


def _scaling(result: dict) -> str:
    lines = [
        "# The exact worst case: how far it scales",
        "",
        f"{result.get('algorithm', 'cwtm').upper()} on `small` (seed {result.get('seed', 0)}), objective x_star, per "
        "(n, T): the MILP's size, the solve time within the time limit, "
        "the optimum (or, at the limit, the best attack found and the solver's proven bound) and the plan's replay "
        "through the simulator.",
        "",
        "| n | F | T | binaries | rows | seconds | status | optimum | proven upper bound | gap | replay - optimum |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['n']} | {r['F']} | {r['T']} | {r['binaries']} | {r['rows']} | {r['seconds']:.1f} | {r['status']} | "
            f"{r['optimum']:.6g} | {r['upper']:.6g} | {r['gap']:.1e} | {r['replay_error']:.1e} |"
        )
    return "\n".join(lines) + "\n"


def _optimality(result: dict) -> str:
    lines = [
        "# Every attack against the exact worst case",
        "",
        "Per filter, network size n and horizon T on `small` (F = 1, uniform weights, x[0] of the protocol), the exact "
        "optimum of max_i |x_i[T] - x*| (`redgraf worstcase`) and every attack's value / optimum per instance seed. "
        "`learned`: residual PPO over the strongest attack it can start from, kept only where it beats that base on "
        "validation episodes; `learned_scratch`: PPO with the v2 tasks' `oriented` codec, no base; each the IQM over "
        "its training seeds (min-max in brackets).",
    ]
    groups: dict[tuple, list[dict]] = {}
    for run in result["runs"]:
        groups.setdefault((run["algorithm"], run["n"], run["horizon"]), []).append(run)
    for (algorithm, n, horizon), runs in groups.items():
        seeds = [r["seed"] for r in runs]
        learning = runs[0]["learning"]
        times = ", ".join(f"{r['seconds']:.0f} s" for r in runs)
        gaps = ", ".join(f"{r['gap']:.0e}" for r in runs)
        lines += [
            "",
            f"## {algorithm.upper()}, n = {n}, T = {horizon}",
            "",
            f"MILP: {times}; proven gaps {gaps}. Learners: {learning['timesteps']:,} steps, training seeds "
            f"{', '.join(map(str, learning['seeds']))}.",
            "",
            "| attack | " + " | ".join(f"seed {s}" for s in seeds) + " | mean |",
            "|---|" + "---|" * (len(seeds) + 1),
            "| exact optimum (the best plan found where the gap is open) | "
            + " | ".join(f"{r['optimum']:.4f}" for r in runs)
            + " | |",
        ]
        names = [a for a in runs[0]["attacks"] if "[" not in a]
        mean = {a: sum(r["attacks"][a]["optimality"] for r in runs) / len(runs) for a in names}
        for a in sorted(names, key=lambda a: -mean[a]):
            cells = " | ".join(f"{r['attacks'][a]['optimality']:.3f}" for r in runs)
            lines.append(f"| {'none (the attack-free floor)' if a == 'none' else a} | {cells} | {mean[a]:.3f} |")
        for kind in ("learned", "learned_scratch"):
            stats = [r["learning"][kind] for r in runs]
            cells = " | ".join(f"{st['iqm']:.3f} [{min(st['per_seed']):.3f}-{max(st['per_seed']):.3f}]" for st in stats)
            lines.append(f"| {kind} | {cells} | {sum(st['iqm'] for st in stats) / len(stats):.3f} |")
        lines += [
            "",
            "Residual bases: "
            + ", ".join(
                f"seed {r['seed']} `{r['learning']['base']}` "
                f"({r['attacks'][r['learning'].get('base_played', r['learning']['base'])]['optimality']:.3f}"
                f"; the base kept on {sum(c['learned']['kept'] == 'base' for c in r['learning']['selection'])} of "
                f"{len(r['learning']['seeds'])} training seeds)"
                for r in runs
            )
            + ".",
        ]
    return "\n".join(lines) + "\n"


def _frontier(result: dict) -> str:
    points = result["points"]
    text = frontier.markdown(points, list(points[0]["filters"]), result["budget"], result["seed"])
    return text.replace("\n![frontier](frontier.png)\n", "")  # the command's figure stays in its run folder


def _tasks(result: dict) -> str:
    return "# The benchmark's tasks\n\n" + benchmark.markdown_tasks(result["tasks"]) + "\n"


RENDERERS: dict[str, Callable[[dict], str]] = {
    "costs": _costs,
    "stress_quick": _stress,
    "stress_quick_seeds": _stress,
    "frontier": _frontier,
    "frontier_steps": _frontier,
    "benchmark_quick": lambda r: benchmark.markdown(r, figures=False),
    "benchmark_ppo": lambda r: benchmark.markdown(r, figures=False),
    "benchmark_offpolicy": lambda r: benchmark.markdown(r, figures=False),
    "benchmark_small": lambda r: benchmark.markdown(r, figures=False),
    "benchmark_small_tuned": lambda r: benchmark.markdown(r, figures=False),
    "tasks": _tasks,
    "reproduce": reproduce.markdown,
    "certify_brackets": _brackets,
    "worstcase_scaling": _scaling,
    "worstcase_scaling_sdfd": _scaling,
    "worstcase_optimality": _optimality,
    "worstcase_optimality_sdfd": _optimality,
    "speed": bench.markdown,
    "speed_env": bench.env_markdown,
}
"""The renderer of each result file, by its name in ``docs/results/``."""

TITLES = {
    "costs": "what each command costs",
    "stress_quick": "the stress test at the quick budget",
    "stress_quick_seeds": "the stress test at the quick budget, five training seeds",
    "frontier": "the tightness frontier",
    "frontier_steps": "the tightness frontier at alpha = 0.03 and 0.3 / L~",
    "benchmark_quick": "the benchmark's quick preset",
    "benchmark_ppo": "PPO on the v2 tasks, learning from scratch",
    "benchmark_offpolicy": "SAC and TD3 on the paper v2 tasks",
    "benchmark_small": "PPO, SAC and TD3 on the small tasks, scored against the exact optimum",
    "benchmark_small_tuned": "tuned PPO on the small tasks",
    "tasks": "the benchmark's tasks",
    "reproduce": "the reproduction of Section 6",
    "certify_brackets": "certified bound against the strongest attack",
    "worstcase_scaling": "how far the exact worst case scales",
    "worstcase_scaling_sdfd": "how far the exact worst case scales, SDFD",
    "worstcase_optimality": "every attack against the exact worst case",
    "worstcase_optimality_sdfd": "every attack against the exact worst case, SDFD",
    "speed": "the speed of the simulator's step",
    "speed_env": "the speed of the environments, and building large batches",
}


def render_pages(results: Path, readme: Path | None = None) -> dict[Path, str]:
    """Every page (path -> text) rendered from the result files in ``results``, the index, and with ``readme`` the
    README with its expected-cost table rendered in place. A result file without a renderer is an error."""
    pages: dict[Path, str] = {}
    found = sorted(results.glob("*.json"))
    unknown = [p.name for p in found if p.stem not in RENDERERS]
    if unknown:
        raise ValueError(f"no renderer for {unknown} (redgraf_env.train.report.pages.RENDERERS)")
    index = ["# Results", "", "Every page here is rendered from a committed result file, with its provenance:", ""]
    for path in found:
        data = json.loads(path.read_text())
        body = RENDERERS[path.stem](data["result"])
        title, rest = body.split("\n", 1)
        pages[path.with_suffix(".md")] = f"{title}\n\n{_provenance(path.stem, data['provenance'])}\n{rest}"
        index.append(f"- [{TITLES[path.stem]}]({path.stem}.md)")
    pages[results / "index.md"] = "\n".join(index) + "\n"
    if readme is not None:
        costs = json.loads((results / "costs.json").read_text())["result"]
        text = readme.read_text()
        block = f"{COSTS_START}\n{costs_table(costs)}{COSTS_END}"
        pattern = re.escape(COSTS_START) + r".*?" + re.escape(COSTS_END)
        if not re.search(pattern, text, flags=re.S):
            raise ValueError(f"{readme} has no expected-cost block ({COSTS_START} ... {COSTS_END})")
        pages[readme] = re.sub(pattern, lambda _: block, text, flags=re.S)
    return pages
