"""Every attack, the white-box and the learned attackers against the exact worst case, on small networks.

    .venv/bin/python scripts/worstcase_optimality.py --json docs/results/worstcase_optimality.json

Runs ``redgraf_env.train.worstcase.worstcase`` (what ``redgraf worstcase --learned`` runs) on each case of
``--cases`` (filter:n:T, on the ``small`` scenario, seeds ``--seeds``), PPO attackers trained for ``--timesteps`` per
training seed of ``--training-seeds``, and writes every run's JSON (the plans left out) into one result file, which
``scripts/render_results.py`` renders as ``docs/results/worstcase_optimality.md``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console

from redgraf_env.io import atomic_write, to_json
from redgraf_env.train.output import provenance
from redgraf_env.train.specs import InstanceRef
from redgraf_env.train.worstcase import Learning, worstcase


def ints(text: str) -> tuple[int, ...]:
    return tuple(int(t) for t in text.split(",") if t.strip())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="cwtm:8:4,cwtm:5:6,rvo:8:8", help="filter:n:T, comma-separated")
    parser.add_argument("--seeds", type=ints, default=(1, 2, 3), help="instance and x[0] seeds")
    parser.add_argument("--timesteps", type=int, default=200_000)
    parser.add_argument("--training-seeds", type=ints, default=(0, 1, 2))
    parser.add_argument("--time-limit", type=float, default=600.0)
    parser.add_argument("--json", type=Path, required=True)
    args = parser.parse_args()
    console, runs = Console(stderr=True), []
    learning = Learning(args.timesteps, args.training_seeds)
    for case in args.cases.split(","):
        algorithm, n, horizon = case.split(":")
        for seed in args.seeds:
            where = InstanceRef(scenario="small", seed=seed, options={"n": int(n)})
            with tempfile.TemporaryDirectory() as scratch:
                payload = worstcase(
                    algorithm, where, int(horizon), out=Path(scratch) / "run", time_limit=args.time_limit,
                    learning=learning, console=console,
                )  # fmt: skip
            runs.append({k: v for k, v in payload.items() if k != "plan"})
            best = max((a for a in payload["attacks"] if "[" not in a), key=lambda a: payload["attacks"][a]["value"])
            console.print(
                f"{case} seed {seed}: optimum {payload['optimum']:.6g} ({payload['seconds']:.0f} s); strongest "
                f"{best} {payload['attacks'][best]['optimality']:.4f}; learned IQM "
                f"{payload['learning']['learned']['iqm']:.4f}, from scratch {payload['learning']['learned_scratch']['iqm']:.4f}"
            )
    prov = {
        **provenance(),
        "command": shlex.join(["python", "scripts/worstcase_optimality.py", *sys.argv[1:]]),
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "cores": os.cpu_count(),
    }
    atomic_write(args.json, to_json({"provenance": prov, "result": {"runs": runs}}))


if __name__ == "__main__":
    main()
