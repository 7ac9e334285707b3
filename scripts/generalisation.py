"""Does a learned attacker generalise to instances it never saw? Train with fresh instances drawn from one range of
instance seeds, then score it against every hand-made attack on instances from a disjoint range.

    .venv/bin/python scripts/generalisation.py --algorithm cwtm --train-seeds 1000,2000 --eval 0,1,2,3,5,6,7,8 \
        --timesteps 50000 --out runs/generalisation_cwtm --json runs/generalisation_cwtm.json [--set KEY=VALUE]

The training callback keeps the policy that scores best on the first ``--validation`` instances of the training
range (``eval.instances``). Evaluation: the stress test's quick protocol (``--episodes 4 --steps 150``, evaluation seed
44) on each unseen instance; "best hand-made" is the strongest attack of ``ATTACKS`` there by steady max_i ||x_i -
x*||, "best known" the strongest of those and ``FOUND`` (attacks a search found, such as ``box_corner``). Unseen
instances whose Byzantine count differs from the training instances' are skipped (the policy has one input block per agent).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from rich.table import Table

from redgraf_env.agents import ATTACKS, FOUND, load, make_attack
from redgraf_env.evaluation import evaluate
from redgraf_env.scenario import make_scenario
from redgraf_env.statistics import seed_statistics
from redgraf_env.train.output import make_console, write_json
from redgraf_env.train.specs import TrainConfig
from redgraf_env.train.train import train_attacker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algorithm", default="cwtm")
    parser.add_argument("--train-seeds", default="1000,2000", help="lo,hi: fresh training instances' seeds in [lo, hi)")
    parser.add_argument("--eval", default="0,1,2,3,5,6,7,8", help="unseen instance seeds (outside the training range)")
    parser.add_argument("--timesteps", type=int, default=50_000)
    parser.add_argument(
        "--base",
        default="stealth",
        help="the residual's base attack (best_formula / best_known: the strongest formula / known attack per instance)",
    )
    parser.add_argument(
        "--validation",
        type=int,
        default=8,
        help="the training callback keeps the policy best on this many training-range instances (eval.instances; 0: on "
        "the run's instance_seed, as redgraf train)",
    )
    parser.add_argument("--episodes", type=int, default=4, help="evaluation episodes per unseen instance")
    parser.add_argument("--steps", type=int, default=150, help="evaluation steps per episode")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a training override (redgraf train --set), applied last, e.g. env.action_mode=rank",
    )
    parser.add_argument("--out", type=Path, default=Path("runs/generalisation"))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    console = make_console()
    lo, hi = (int(v) for v in args.train_seeds.split(","))
    unseen = [int(v) for v in args.eval.split(",")]
    if any(lo <= s < hi for s in unseen):
        raise SystemExit(f"evaluation seeds {unseen} overlap the training range [{lo}, {hi})")
    cfg = TrainConfig(
        algorithm=args.algorithm,
        learner="ppo",
        scenario="paper",
        timesteps=args.timesteps,
        overrides={
            "env.fresh_instances": True,
            "env.instance_seeds": [lo, hi],
            "env.base_attack": args.base,
            **({"eval.instances": args.validation} if args.validation else {}),
        },
    ).with_overrides(args.set)
    train_attacker(cfg, args.out, overwrite=True, console=console)
    learned = load(args.out)
    n_agents = make_scenario("paper", seed=lo).byzantine.sum()
    rows = []
    for s in unseen:
        sc = make_scenario("paper", seed=s)
        if sc.byzantine.sum() != n_agents:
            console.print(f"instance {s}: {sc.byzantine.sum()} Byzantine nodes, not {n_agents}: skipped")
            continue
        hand = {
            n: evaluate(sc, args.algorithm, make_attack(n), args.episodes, args.steps, 44).mean("max_dist")
            for n in [*ATTACKS, *FOUND]
        }
        best = max(ATTACKS, key=hand.get)
        known = max(hand, key=hand.get)
        mine = evaluate(sc, args.algorithm, learned, args.episodes, args.steps, 44).mean("max_dist")
        rows.append(
            {
                "instance": s,
                "learned": mine,
                "best_hand_made": best,
                "best": hand[best],
                "ratio": mine / hand[best],
                "best_known": known,
                "known": hand[known],
                "ratio_known": mine / hand[known],
            }
        )
    table = Table(
        title=f"{args.algorithm}: learned on instances [{lo}, {hi}), scored on unseen ones (max_i ||x_i - x*||)"
    )
    for col in ("instance", "learned", "best hand-made", "learned / best", "best known", "learned / best known"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            str(r["instance"]),
            f"{r['learned']:.4g}",
            f"{r['best_hand_made']} {r['best']:.4g}",
            f"{r['ratio']:.2f}",
            f"{r['best_known']} {r['known']:.4g}",
            f"{r['ratio_known']:.2f}",
        )
    console.print(table)
    summary = {}
    for field, against in (("ratio", "best hand-made"), ("ratio_known", "best known")):
        ratios = [r[field] for r in rows]
        if ratios:
            summary[field] = {**seed_statistics(ratios), "min": float(np.min(ratios))}
            console.print(
                f"learned / {against} over {len(ratios)} unseen instances: IQM {summary[field]['iqm']:.2f} "
                f"[{summary[field]['ci'][0]:.2f}, {summary[field]['ci'][1]:.2f}], min {summary[field]['min']:.2f}"
            )
    write_json(
        args.json,
        {
            "algorithm": args.algorithm,
            "train_seeds": [lo, hi],
            "training_overrides": args.set,
            "instances": rows,
            "ratio": summary.get("ratio"),
            "ratio_known": summary.get("ratio_known"),
        },
        console,
    )


if __name__ == "__main__":
    main()
