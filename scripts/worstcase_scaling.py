"""How far the exact worst case scales: solve time, proven gap and model size against n, F and T.

    .venv/bin/python scripts/worstcase_scaling.py --n 4,5,6,8 --horizon 2,3,4 --time-limit 120 --json docs/results/worstcase_scaling.json

Prints a markdown table (the docs' scaling table) and writes the rows as JSON. The filter ``--algorithm`` (CWTM by
default), objective max_i |x_i[T] - x*|, the ``small`` scenario with instance and x[0] seed ``--seed``, uniform
weights.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from redgraf_env.io import atomic_write, to_json
from redgraf_env.scenario import make_scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator
from redgraf_env.train.output import provenance
from redgraf_env.worstcase import worst_case


def ints(text: str) -> list[int]:
    return [int(t) for t in text.split(",") if t.strip()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=ints, default=[4, 5, 6, 8])
    parser.add_argument("--F", type=ints, default=[1])
    parser.add_argument("--horizon", type=ints, default=[2, 3, 4])
    parser.add_argument("--algorithm", default="cwtm")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    print("| n | F | T | binaries | rows | seconds | status | optimum | proven upper bound | gap | replay - optimum |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.n:
        for F in args.F:
            sc = make_scenario("small", seed=args.seed, n=n, F=F)
            x0 = (
                Simulator(sc, args.algorithm, weights="uniform")
                .init(derive_rng(args.seed, "init", args.algorithm))
                .x[0]
            )
            for T in args.horizon:
                wc = worst_case(sc, args.algorithm, x0, T, time_limit=args.time_limit)
                status = "optimal" if "Optimal" in wc.status else "time limit"
                row = {
                    "n": n,
                    "F": F,
                    "T": T,
                    **wc.sizes,
                    "seconds": wc.seconds,
                    "status": status,
                    "optimum": wc.optimum,
                    "upper": wc.upper,
                    "gap": wc.gap,
                    "replay_error": wc.replay - wc.optimum,
                }
                rows.append(row)
                print(
                    f"| {n} | {F} | {T} | {wc.sizes['binaries']} | {wc.sizes['rows']} | {wc.seconds:.1f} | {status} | "
                    f"{wc.optimum:.6g} | {wc.upper:.6g} | {wc.gap:.1e} | {row['replay_error']:.1e} |",
                    flush=True,
                )
    if args.json is not None:
        command = "python " + " ".join(["scripts/worstcase_scaling.py", *__import__("sys").argv[1:]])
        prov = {
            **provenance(),
            "command": command,
            "date": time.strftime("%Y-%m-%d", time.gmtime()),
            "cores": os.cpu_count(),
        }
        result = {"algorithm": args.algorithm, "seed": args.seed, "rows": rows}
        atomic_write(args.json, to_json({"provenance": prov, "result": result}))


if __name__ == "__main__":
    main()
