"""The bracket of each filter: the certified bound (``redgraf_env.certify``) over the strongest attack of the library
(steady max_i ||x_i - x*||), per scenario and weights. Writes docs/results/certify_brackets.json (rendered by
scripts/render_results.py).

Run: ``.venv/bin/python scripts/certify_brackets.py [--steps 300 --episodes 4]``.
"""

from __future__ import annotations

import argparse
import os
import time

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
    parser.add_argument("--json", default="docs/results/certify_brackets.json")
    args = parser.parse_args()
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
    command = f"python scripts/certify_brackets.py --steps {args.steps} --episodes {args.episodes}"
    prov = {
        **provenance(),
        "command": command,
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "cores": os.cpu_count(),
    }
    result = {"steps": args.steps, "episodes": args.episodes, "rows": rows}
    atomic_write(args.json, to_json({"provenance": prov, "result": result}))
    console.print(f"wrote {args.json}; render it with scripts/render_results.py")


if __name__ == "__main__":
    main()
