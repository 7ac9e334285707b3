"""``redgraf reproduce``'s report: the final-step table, the comparison with the authors' code where the instance
carries their results, and one convergence figure per alpha."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.table import Table

from redgraf_env.plotting import convergence_figure
from redgraf_env.train.reproduce import ReproduceResult


def write_report(result: ReproduceResult, console: Console, out: Path | None = None) -> None:
    """Print the tables; with ``out``, write ``out/reproduce_alpha<alpha>.png`` per alpha."""
    payload = result.payload
    _print_table(console, payload)
    if payload["reference"]:
        _print_comparison(console, payload)
    if out is None:
        return
    rounds = payload["settings"]["rounds"]
    for key, per_alg in result.curves.items():
        theirs = {alg: result.theirs[alg] for alg in payload["reference"].get(key, {})}
        path = convergence_figure(
            per_alg,
            f"{result.label}, alpha = {key} ({rounds} rounds, random attack"
            + (", dashed: the authors' code)" if theirs else ")"),
            out / f"reproduce_alpha{key}.png",
            reference=result.min_local,
            overlay=theirs,
            overlay_name="authors' code",
        )
        console.print(f"wrote {path}")


def _print_comparison(console: Console, payload: dict) -> None:
    for key, per_alg in payload["reference"].items():
        first = next(iter(per_alg.values()))
        rounds = first["dist"]["rounds"]
        table = Table(
            title=f"alpha {key}, k = {first['k']}: ours ({rounds[0]} rounds) against the authors' code ({rounds[1]} "
            "rounds) on the same instance: mean [10th, 90th percentile], Mann-Whitney p"
        )
        table.add_column("algorithm")
        for metric in ("dist", "gap", "diameter"):
            table.add_column(f"{metric}: ours", justify="right")
            table.add_column("theirs", justify="right")
            table.add_column("p", justify="right")
        fmt = lambda s: f"{s['mean']:.4f} [{s['p10']:.4f}, {s['p90']:.4f}]"  # noqa: E731
        for alg, c in per_alg.items():
            cells = []
            for metric in ("dist", "gap", "diameter"):
                m = c[metric]
                inside = "" if m["within_their_10_90"] else " [red](outside)[/]"
                cells += [fmt(m["ours"]) + inside, fmt(m["theirs"]), f"{m['mann_whitney_p']:.2g}"]
            table.add_row(alg, *cells)
        console.print(table)


def final_rows(payload: dict, missing: str) -> tuple[list[list[str]], dict[str, str]]:
    """The final-step table's rows (alpha, algorithm, the three metrics' mean ± std, R*, R* bound; ``missing`` where
    R* does not apply) and, per (algorithm, alpha) without R*, the theory's reason."""
    rows, notes = [], {}
    for key, per_alg in payload["results"].items():
        for alg, r in per_alg.items():
            th = payload["theory"][key][alg]
            if th["R_star"] is None:
                notes[f"{alg}, alpha {key}"] = th["reason"]
            cells = [f"{r[m]['mean']:.4f} ± {r[m]['std']:.4f}" for m in ("dist", "gap", "diameter")]
            rstar = missing if th["R_star"] is None else f"{th['R_star']:.4g}"
            bound = missing if th["R_star_bound"] is None else f"{th['R_star_bound']:.4g}"
            rows.append([key, alg, *cells, rstar, bound])
    return rows, notes


def _print_table(console: Console, payload: dict) -> None:
    s = payload["settings"]
    where = f"instance {s['instance']}" if s["instance"] else f"{s['scenario']} seed {s['seed']}"
    table = Table(
        title=f"Final step (k = {s['steps']}), mean ± std over {s['rounds']} rounds, {where}, initial states "
        f"{s['initial_states']}, Byzantine {s['byzantine']}"
    )
    for col in ("alpha", "algorithm", "||xbar - x*||", "f(xbar) - f*", "diameter", "R* (run's x_c)", "R* bound"):
        table.add_column(col, justify="left" if col == "algorithm" else "right")
    rows, notes = final_rows(payload, "n/a*")
    for row in rows:
        table.add_row(*row)
    ml = payload["min_local"]
    table.add_row("", "min_local", f"{ml['dist']:.4f}", f"{ml['gap']:.4f}", "", "", "", style="dim")
    console.print(table)
    console.print(
        "R* (run's x_c): x_c = c*, or y\\[inf] estimated by the regular nodes' final mean y over the rounds (SDFD/SDMMFD);"
        " R* bound: the a-priori figure from Lemma 'lem: radius-c''s r_c <= (sqrt(d) + 1) r*"
    )
    for where, why in notes.items():
        console.print(f"* {where}: {why}")


def markdown(payload: dict) -> str:
    """The final-step table in markdown, and the comparison with the authors' code where there is one."""
    s = payload["settings"]
    where = f"instance {s['instance']}" if s["instance"] else f"{s['scenario']} seed {s['seed']}"
    lines = [
        "# Reproduction of Section 6 (Figure 3)",
        "",
        f"Final step k = {s['steps']}, mean ± std over {s['rounds']} rounds, {where}, initial states "
        f"{s['initial_states']}, Byzantine nodes {s['byzantine']} sending the paper's random attack, {s['weights']} "
        "weights. R* (run's x_c): x_c = c*, or y[∞] estimated by the regular nodes' final mean y (SDFD/SDMMFD); R* "
        "bound: the a-priori figure; n/a where the theory's assumptions fail (the reason below).",
        "",
        "| alpha | algorithm | ‖x̄ − x*‖ | f(x̄) − f* | diameter | R* (run's x_c) | R* bound |",
        "|---|---|---|---|---|---|---|",
    ]
    rows, notes = final_rows(payload, "n/a")
    lines += [f"| {' | '.join(row)} |" for row in rows]
    ml = payload["min_local"]
    lines += [f"| | min_local | {ml['dist']:.4f} | {ml['gap']:.4f} | | | |", ""]
    lines += [f"- {where}: {why}" for where, why in notes.items()]
    for key, per_alg in payload["reference"].items():
        lines += ["", f"Against the authors' code at alpha {key} (mean [10th, 90th percentile], Mann-Whitney p):", ""]
        lines += ["| algorithm | metric | ours | theirs | p |", "|---|---|---|---|---|"]
        for alg, c in per_alg.items():
            for metric in ("dist", "gap", "diameter"):
                m = c[metric]
                o, th = m["ours"], m["theirs"]
                lines.append(
                    f"| {alg} | {metric} | {o['mean']:.4f} [{o['p10']:.4f}, {o['p90']:.4f}] | {th['mean']:.4f} "
                    f"[{th['p10']:.4f}, {th['p90']:.4f}] | {m['mann_whitney_p']:.2g} |"
                )
    return "\n".join(lines) + "\n"
