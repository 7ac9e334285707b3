"""``redgraf certify``'s report: every filter's certified bound beside R* and C, and the boxes' figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.train.certify import CertifyResult


def _cell(value: float | None) -> str:
    return "n/a" if value is None else "diverges" if not np.isfinite(value) else f"{value:.4g}"


def write_report(result: CertifyResult, console: Console, plot: Path | None = None) -> None:
    """Print the table; with ``plot``, write the figure of the boxes that hold every regular state there."""
    p = result.payload
    table = Table(
        title=f"certified bounds on {p['scenario']} (seed {p['seed']}), {p['weights']} weights: limsup max_i ||x_i - x*||"
    )
    for col in (
        "filter",
        "guarantee",
        "holds for",
        "certified",
        "certified (c*)",
        "R* (a priori)",
        "C (a priori)",
        "s",
    ):
        table.add_column(col, justify="right" if col not in ("filter", "guarantee", "holds for") else "left")
    for name, r in p["certificates"].items():
        table.add_row(
            name,
            r.get("guarantee") or "none",
            r.get("kind") or "-",
            _cell(r["certified"]),
            _cell(r.get("certified_xc")),
            _cell(r["R_star_bound"]),
            _cell(r["cap_bound"]),
            f"{r['seconds']:.2f}" if "seconds" in r else "-",
        )
    console.print(table)
    if plot is not None and result.certificates:
        from redgraf_env.plotting import certificate_figure, save_figure

        save_figure(
            certificate_figure(
                result.scenario,
                result.certificates,
                title=f"{p['scenario']}, seed {p['seed']}: boxes that hold every state",
            ),
            plot,
        )
        console.print(f"wrote {plot}")
