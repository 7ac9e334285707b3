"""``redgraf graph``'s report: the graph's sizes, its certified robustness against each filter's need, the render."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.table import Table

from redgraf_env.train.graph import NEEDS, GraphResult


def write_report(result: GraphResult, console: Console, plot: Path | None = None) -> None:
    """Print the graph's figures and the table of what each filter needs; with ``plot``, render the network."""
    p, rob, g = result.payload, result.robustness, result.scenario.graph
    deg = p["in_degree"]
    console.print(
        f"[bold]{result.label}[/]: N = {g.n}, {p['edges']} directed edges "
        f"({'undirected' if g.undirected else 'directed'}), in-degree min {deg['min']} / mean {deg['mean']:.1f} / "
        f"max {deg['max']}, Byzantine {p['byzantine']} (F = {result.scenario.F})"
    )
    exact = f"exactly {rob.lower}" if rob.exact else f"between {rob.lower} and {rob.upper}"
    console.print(f"robustness: {exact} ({rob.method}, {rob.seconds:.1f} s); " + "; ".join(rob.notes))
    table = Table(title="robustness the theory needs")
    for col in ("algorithm", "needed", "holds", "condition"):
        table.add_column(col)
    for alg in NEEDS:
        need = p["requirements"][alg.name]
        mark = {True: "[green]yes[/]", False: "[red]no[/]", None: "[yellow]uncertified[/]"}[need["holds"]]
        table.add_row(alg.name, str(need["needed"]), mark, alg.robustness_condition)
    console.print(table)
    if plot is not None:
        from redgraf_env.plotting import network_figure, save_figure

        save_figure(network_figure(result.scenario, title=f"{result.label}: {exact}-robust"), plot, dpi=120)
        console.print(f"wrote {plot}")
