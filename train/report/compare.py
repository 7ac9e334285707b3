"""``redgraf compare``'s report: the ranked table and the heat map of every algorithm against every attack."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.plotting import save_figure
from redgraf_env.train.report import fmt


def write_report(payload: dict, console: Console, plot: Path | None = None) -> None:
    """Print the table; with ``plot``, write ``plot/compare.png``."""
    console.print(table(payload))
    if plot is not None:
        console.print(f"wrote {compare_figure(payload, plot / 'compare.png')}")


def table(payload: dict) -> Table:
    table = Table(title=f"{payload['scenario']}: {payload['metric']} by algorithm (ranked: most robust first)")
    learning = any("accuracy" in r for r in payload["algorithms"].values())
    extra = ("test acc. none", "lowest (by)") if learning else ()
    for col in ("#", "algorithm", "worst case", "by", "none", "random", "R* (a priori)", *extra):
        table.add_column(col, justify="right", no_wrap=True)
    for rank, alg in enumerate(payload["ranking"], 1):
        r = payload["algorithms"][alg]
        bound = fmt(r["R_star_bound"], missing="-") if r["R_star_bound"] is not None else r["bound"]
        acc = (
            (fmt(r["accuracy"].get("none"), missing="-"), f"{r['accuracy_lowest']:.3g} ({r['accuracy_lowest_by']})")
            if learning
            else ()
        )
        table.add_row(
            str(rank),
            alg,
            ("diverges" if r["diverged"] else fmt(r["worst"], missing="-")),
            r["worst_attack"],
            fmt(r["none"], missing="-"),
            fmt(r["random"], missing="-"),
            bound,
            *acc,
        )
    for alg, why in payload["skipped"].items():
        table.add_row("-", alg, "skipped", why.split(";")[0][:60], "", "", "", *[""] * len(extra))
    return table


def compare_figure(payload: dict, path: Path) -> Path:
    """A heat map of log10 steady max_i ||x_i - x*|| (algorithms ranked as the table x attacks), each cell labelled,
    the colours capped at the 90th percentile of the finite cells; a cell where the states diverged is the darkest,
    labelled "div"."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algs = payload["ranking"]
    attacks = list(payload["algorithms"][algs[0]]["attacks"])
    cells = [[payload["algorithms"][a]["attacks"][k] for k in attacks] for a in algs]
    grid = np.array([[np.inf if v is None else v for v in row] for row in cells], dtype=float)
    fig, ax = plt.subplots(figsize=(1.0 + 0.62 * len(attacks), 1.2 + 0.42 * len(algs)))
    finite = np.isfinite(grid)
    logs = np.log10(np.where(finite, grid, 1.0))
    top = float(np.percentile(logs[finite], 90))  # a diverging algorithm (DGD) would otherwise wash out every cell
    logs[~finite] = top
    image = ax.imshow(logs, cmap="magma_r", aspect="auto", vmax=top)
    for (i, j), v in np.ndenumerate(grid):
        dark = not np.isfinite(v) or image.norm(min(np.log10(v), top)) > 0.55
        label = f"{v:.2g}" if np.isfinite(v) else "div"
        ax.text(j, i, label, ha="center", va="center", fontsize=7, color="w" if dark else "k")
    ax.set_xticks(range(len(attacks)), attacks, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(algs)), algs, fontsize=8)
    fig.colorbar(image, ax=ax, label=r"$\log_{10}$ steady $\max_i \|x_i - x^*\|$ (capped at the 90th percentile)")
    ax.set_title(f"{payload['scenario']}: every algorithm x every attack (rows: most robust first)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
