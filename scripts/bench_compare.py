"""A/B speed of ``Simulator.step`` between two checkouts, in alternating fresh processes (drift hits both alike).

    python scripts/bench_compare.py OLD_CHECKOUT NEW_CHECKOUT [--rounds 5] [--batch 1,64,1024] [--algorithms ...]

e.g. ``git worktree add /tmp/base 58ec5de && python scripts/bench_compare.py /tmp/base .``. Each round runs one
process per checkout; each process times every (algorithm, batch) on the paper scenario (seed 44) like
``redgraf bench`` (one thread, tuned allocator, median of 5 repeats of at least 0.2 s). Prints medians over rounds and
the new/old ratio.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path


def worker(checkout: str, algorithms: list[str], batches: list[int]) -> dict[str, float]:
    """Env-steps per second of every (algorithm, batch), importing redgraf_env from ``checkout``."""
    sys.path.insert(0, checkout)
    import numpy as np

    import redgraf_env

    if not Path(redgraf_env.__file__).resolve().is_relative_to(Path(checkout).resolve()):
        raise SystemExit(f"imported {redgraf_env.__file__}, not the checkout {checkout}")
    from redgraf_env.allocator import tune_allocator
    from redgraf_env.scenario import make_scenario
    from redgraf_env.simulator import Simulator, random_messages

    tune_allocator()
    scenario = make_scenario("paper", seed=44)
    out = {}
    for alg in algorithms:
        for batch in batches:
            sim = Simulator([scenario] * batch, alg)
            rng = np.random.default_rng(0)
            state = sim.init(rng)
            messages = random_messages(sim, state, rng)
            sim.step(state, messages, rng)
            samples = []
            for _ in range(5):
                n, start = 0, time.perf_counter()
                while time.perf_counter() - start < 0.2:
                    sim.step(state, messages, rng)
                    n += 1
                samples.append((time.perf_counter() - start) / n)
            out[f"{alg}@{batch}"] = batch / statistics.median(samples)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--batch", default="1,64,1024")
    parser.add_argument("--algorithms", default="cwtm,sdfd,sdmmfd,dgd")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    algorithms, batches = args.algorithms.split(","), [int(b) for b in args.batch.split(",")]
    if args.worker:
        print(json.dumps(worker(args.old, algorithms, batches)))
        return
    runs: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
    for r in range(args.rounds):
        for side in ("old", "new"):
            cmd = [sys.executable, __file__, getattr(args, side), "-", "--worker", "--batch", args.batch]
            cmd += ["--algorithms", args.algorithms]
            runs[side].append(json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout))
            print(f"round {r + 1}/{args.rounds}: {side} done", file=sys.stderr)
    print(f"{'':14s}{'old':>10s}{'new':>10s}  ratio   (env-steps/s, medians of {args.rounds} rounds)")
    for key in runs["old"][0]:
        old = statistics.median(run[key] for run in runs["old"])
        new = statistics.median(run[key] for run in runs["new"])
        print(f"{key:14s}{old:10,.0f}{new:10,.0f}  {new / old:5.2f}x")


if __name__ == "__main__":
    main()
