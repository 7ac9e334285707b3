"""The bracket of each filter: the certified bound (``redgraf_env.certify``) over the strongest attack of the library
(steady max_i ||x_i - x*||), per scenario and weights. Writes docs/certify_brackets.json.

Run: ``.venv/bin/python scripts/certify_brackets.py [--steps 300 --episodes 4]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from redgraf_env.agents import ATTACKS, FOUND, LESSONS, make_attack
from redgraf_env.certify import certify
from redgraf_env.evaluation import evaluate
from redgraf_env.io import atomic_write, to_json
from redgraf_env.scenario import make_scenario
from redgraf_env.train.output import provenance

CASES = [("small", 1), ("small", 2), ("small", 3), ("tight", 44), ("paper", 44)]
FILTERS = ("cwtm", "sdmmfd", "sdfd", "rvo")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--json", default="docs/certify_brackets.json")
    parser.add_argument("--markdown", default="docs/certify_brackets.md")
    parser.add_argument("--render-only", action="store_true", help="only render --json into --markdown")
    args = parser.parse_args()
    if args.render_only:
        render(args.json, args.markdown)
        return
    torch.set_num_threads(1)
    console = Console()
    rows = []
    table = Table(title="certified bound / strongest attack (steady max_i ||x_i - x*||)")
    for col in ("scenario", "seed", "filter", "weights", "holds for", "certified", "strongest", "by", "bracket", "s"):
        table.add_column(col)
    for name, seed in CASES:
        sc = make_scenario(name, seed=seed)
        for alg in FILTERS:
            for weights in ("uniform", "random"):
                cert = certify(sc, alg, weights=weights)
                scores = {
                    a: evaluate(sc, alg, make_attack(a), args.episodes, args.steps, 0, weights=weights).mean("max_dist")
                    for a in (*ATTACKS, *FOUND, *LESSONS)
                }
                by = max(scores, key=scores.get)
                finite = cert.bound < float("inf")
                row = {
                    "scenario": name,
                    "seed": seed,
                    "filter": alg,
                    "weights": weights,
                    "kind": cert.kind,
                    "certified": cert.bound if finite else None,
                    "certified_xc": cert.bound_xc,
                    "strongest": scores[by],
                    "strongest_attack": by,
                    "bracket": cert.bound / scores[by] if finite else None,
                    "seconds": cert.seconds,
                }
                rows.append(row)
                table.add_row(
                    name,
                    str(seed),
                    alg,
                    weights,
                    cert.kind,
                    f"{cert.bound:.4g}",
                    f"{scores[by]:.4g}",
                    by,
                    "-" if row["bracket"] is None else f"{row['bracket']:.3f}",
                    f"{cert.seconds:.2f}",
                )
                console.print(f"{name} {seed} {alg} {weights}: bracket {row['bracket']}")
    console.print(table)
    atomic_write(
        args.json,
        to_json(
            {
                "command": "scripts/certify_brackets.py",
                "steps": args.steps,
                "episodes": args.episodes,
                "provenance": provenance(),
                "rows": rows,
            }
        ),
    )
    console.print(f"wrote {args.json}")
    render(args.json, args.markdown)


def render(json_path: str, markdown: str) -> None:
    """The JSON's rows as a markdown table (docs/certify.md includes it)."""
    import json

    data = json.loads(Path(json_path).read_text())
    lines = [
        f"<!-- rendered from {json_path} by scripts/certify_brackets.py --render-only; {data['episodes']} episodes x "
        f"{data['steps']} steps per attack, commit {data['provenance'].get('commit')} -->",
        "| scenario | seed | filter | weights | holds for | certified | strongest attack | bracket |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in data["rows"]:
        cert = "diverges" if r["certified"] is None else f"{r['certified']:.4g}"
        bracket = "-" if r["bracket"] is None else f"{r['bracket']:.3f}"
        lines.append(
            f"| {r['scenario']} | {r['seed']} | {r['filter']} | {r['weights']} | {r['kind']} | {cert} | "
            f"{r['strongest']:.4g} (`{r['strongest_attack']}`) | {bracket} |"
        )
    atomic_write(markdown, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
