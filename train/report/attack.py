"""``redgraf attack``'s report: the attacks ranked in a table, the searches' choices, and the curves figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.evaluation import Evaluation, strength
from redgraf_env.plotting import save_figure
from redgraf_env.rollout import TAIL
from redgraf_env.train.attack import AttackResult


def write_report(result: AttackResult, console: Console, plot: Path | None = None) -> None:
    """Print the ranked table, what each search played and, where R* does not apply, why; with ``plot``, write
    ``plot/attacks_<algorithm>.png``."""
    algorithm, results = result.payload["algorithm"], result.evaluations
    console.print(ranked_table(algorithm, results))
    for ev in results.values():
        if ev.details:
            chosen = ev.details["chosen"]
            console.print(
                f"{ev.name}: search {ev.details['seconds']:.0f} s; played: {chosen['plan']}"
                f"{' (optimised)' if chosen['optimised'] else ' (its starting point)'}; exact scores of the candidates: "
                + ", ".join(
                    f"{c['plan']}{'*' if c['optimised'] else ''} {c['exact_score']:.3f}"
                    for c in ev.details["candidates"]
                )
            )
    theory = result.payload["theory"]
    if theory["R_star"] is None:
        console.print(theory["reason"])
    if plot is not None:
        figure = attack_figure(algorithm, results, plot / f"attacks_{algorithm}.png", where=result.payload["scenario"])
        console.print(f"wrote {figure}")


def ranked_table(algorithm: str, results: dict[str, Evaluation], title: str | None = None) -> Table:
    """The attacks ranked by ``strength``; a test-accuracy column on learning tasks with a held-out set."""
    table = Table(title=title or f"{algorithm}: steady state (last {TAIL:.0%} of steps), mean ± std over episodes")
    columns = {
        "max|x_i-x*|": "max_dist",
        "|xbar-x*|": "dist",
        "max|x_i-x_c|": "max_dist_xc",
        "/R*": "ratio_R",
        "/C": "ratio_C",
        "diameter": "diameter",
    }
    if any("accuracy" in ev.per_episode for ev in results.values()):
        columns["test acc."] = "accuracy"
    for col in ("#", "attack", *columns):
        table.add_column(col, justify="right", no_wrap=True)
    order = sorted(results.values(), key=lambda e: -strength(e))
    fmt = lambda s: "n/a" if s is None else f"{s['mean']:.3g}±{s['std']:.1g}"  # noqa: E731
    for rank, ev in enumerate(order, 1):
        s = ev.summary()
        table.add_row(str(rank), ev.name, *(fmt(s.get(key)) for key in columns.values()))
    return table


ALWAYS_DRAWN = ("none", "random", "learned", "whitebox")
"""Curves drawn in every attack figure beside the strongest attacks, when they were run (``learned[seed]`` too)."""


def _finite_mean(values: list[float]) -> float:
    """Mean of the finite values, NaN when there is none (R* and C where the theory gives them)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def attack_figure(
    algorithm: str, results: dict[str, Evaluation], path: Path, top: int | None = None, where: str | None = None
) -> Path:
    """Curves (mean over episodes) of max_i ||x_i - x*|| and max_i ||x_i - x_c|| of the ``top`` strongest attacks
    (``evaluation.strength``) and of ``ALWAYS_DRAWN``, on axes fitted to the curves; 2R*, R* and C as lines where they
    fall on the axes, as a note where they are off-scale. The learned and white-box attackers are dashed, so that one
    that plays its base attack's messages does not hide the base's curve. ``where`` names the instance."""
    import matplotlib.pyplot as plt

    ranked = sorted(results.values(), key=lambda e: -strength(e))
    order = ranked[:top] + [e for e in ranked[top:] if e.name.split("[")[0] in ALWAYS_DRAWN] if top else ranked
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    R, C = (_finite_mean([ev.mean(key) for ev in order]) for key in ("R_star", "cap"))
    for ax, key, label, lines in (
        (axes[0], "max_dist", r"$\max_i \|x_i - x^*\|$", {"2R* (mean over these runs)": 2 * R}),
        (axes[1], "max_dist_xc", r"$\max_i \|x_i - x_c\|$", {"R* (mean over these runs)": R, "C": C}),
    ):
        curves = [ev.run.metrics[key].mean(axis=1) for ev in order]
        for idx, (ev, curve) in enumerate(zip(order, curves, strict=True)):
            style = dict(color="k", lw=1.6, ls=":") if ev.name == "none" else dict(color=f"C{idx % 10}", lw=1.2)
            if ev.name.startswith(("learned", "whitebox")):
                style.update(ls="--", lw=1.8)
            ax.plot(curve, label=ev.name, **style)
        ax.set_yscale("log")
        tail = np.concatenate([c[len(c) // 10 :] for c in curves]) if curves else np.ones(1)
        tail = tail[np.isfinite(tail) & (tail > 0)]
        low, high = (tail.min() / 1.5, tail.max() * 1.5) if tail.size else (1e-3, 1.0)
        ax.set_ylim(low, high)
        notes = []
        for (name, value), ls in zip(lines.items(), ("--", "-."), strict=False):
            if not np.isfinite(value):
                continue
            if low <= value <= high:
                ax.axhline(value, color="k", ls=ls, lw=1, label=name)
            else:
                notes.append(f"{name} = {value:.3g} (off-scale)")
        if notes:
            ax.text(0.02, 0.02, "; ".join(notes), transform=ax.transAxes, fontsize=8)
        ax.set_xlabel("step k")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].legend(fontsize=7, ncol=2)
    on = f" on {where}" if where else ""
    fig.suptitle(f"{algorithm}{on}: attacks" + ("" if np.isfinite(R) else " (R* does not apply here)"))
    fig.tight_layout()
    return save_figure(fig, path)
