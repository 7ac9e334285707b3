"""``redgraf bench``: simulator steps per second."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "bench"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("bench", help="simulator steps per second")
    parser.add_argument("--algorithms", type=o.filter_names, default=["cwtm", "sdfd", "sdmmfd", "rvo"])
    parser.add_argument("--batch", type=o.ints, default=[1, 64, 1024])
    parser.add_argument("--weights", choices=["random", "uniform"], default="random")
    parser.add_argument("--repeats", type=o.count(1), default=None, help="timed repeats (7; 3 with --env)")
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--env", action="store_true", help="benchmark the RL environments and PPO instead")
    parser.add_argument("--ppo-steps", type=o.count(1), default=16_384, help="timed PPO steps per run (with --env)")
    parser.add_argument(
        "--build-envs", type=o.ints, default=[4096], help="batch sizes whose build and reset are timed (with --env)"
    )
    parser.add_argument(
        "--no-tune", action="store_true", help="leave glibc's allocator untuned (see redgraf_env.allocator)"
    )
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.bench import bench, bench_env
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.bench import build_table, env_table, table

    console = make_console()
    if args.env:
        repeats = args.repeats or 3
        payload = bench_env(args.algorithms[0], args.batch, args.ppo_steps, repeats, args.build_envs, console)
        console.print(env_table(payload))
        if payload["ppo"]["supersuit"]:
            console.print(f"native / SuperSuit = {payload['ppo']['native'] / payload['ppo']['supersuit']:.2f}x")
        console.print(build_table(payload))
    else:
        payload = bench(args.algorithms, args.batch, weights=args.weights, repeats=args.repeats or 7, console=console)
        console.print(table(payload))
    write_json(args.json_path, payload, console)
