"""``redgraf certify``: the certified bound on what any Byzantine behaviour can do (``redgraf_env.certify``), per
filter, beside the theory's R* and cap C, with the boxes that hold every regular state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.certify import certify, guarantee
from redgraf_env.instance import resolve_scenario
from redgraf_env.theory import analyse
from redgraf_env.train.output import make_console, write_json

DEFAULT_ALGORITHMS = ("cwtm", "sdmmfd", "sdfd", "rvo")


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else "diverges" if not np.isfinite(value) else f"{value:.4g}"


def certify_command(
    algorithms: list[str] | None = None,
    scenario: str = "paper",
    seed: int = 44,
    weights: str = "random",
    json_path: Path | None = None,
    plot: Path | None = None,
    instance: Path | None = None,
    robustness_check: str = "strict",
    console: Console | None = None,
    **overrides,
) -> dict:
    """Print and return the certificate of every filter (those without a guarantee are listed as not certified)."""
    console = console or make_console()
    results, boxes = {}, {}
    for name in algorithms or DEFAULT_ALGORITHMS:
        sc = resolve_scenario(scenario, seed, instance, algorithm=name, robustness_check=robustness_check, **overrides)
        theory = analyse(sc, name)
        entry = {"R_star_bound": theory.R_star_bound, "cap_bound": theory.cap_bound}
        if guarantee(name) is None:
            results[name] = {**entry, "certified": None, "reason": "no guarantee confines the filter's output"}
            continue
        cert = certify(sc, name, weights=weights)
        boxes[name] = cert
        results[name] = {**cert.summary(), **entry}
    table = Table(title=f"certified bounds on {scenario} (seed {seed}), {weights} weights: limsup max_i ||x_i - x*||")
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
    for name, r in results.items():
        table.add_row(
            name,
            r.get("guarantee") or "none",
            r.get("kind") or "-",
            _fmt(r["certified"]),
            _fmt(r.get("certified_xc")),
            _fmt(r["R_star_bound"]),
            _fmt(r["cap_bound"]),
            f"{r['seconds']:.2f}" if "seconds" in r else "-",
        )
    console.print(table)
    if plot is not None and boxes:
        from redgraf_env.plotting import certificate_figure, save_figure

        save_figure(certificate_figure(sc, boxes, title=f"{scenario}, seed {seed}: boxes that hold every state"), plot)
        console.print(f"wrote {plot}")
    payload = {"scenario": scenario, "seed": seed, "weights": weights, "certificates": results}
    write_json(json_path, payload, console)
    return payload
