"""``redgraf benchmark``: train SB3 algorithms on benchmark tasks over seeds; normalised scores."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "benchmark"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("benchmark", help="train SB3 algorithms on benchmark tasks over seeds; normalised scores")
    parser.add_argument(
        "--tasks",
        type=o.task_names,
        default=None,
        help="task ids, names or globs (default: the v2 tasks, *-v2; --quick: two)",
    )
    parser.add_argument(
        "--algos", type=o.algos, default=None, help="SB3 algorithms (default ppo,sac,td3; --quick: ppo,td3)"
    )
    parser.add_argument("--seeds", type=o.seeds, default=None, help="training seeds (default 0-4; --quick: 0-2)")
    parser.add_argument(
        "--timesteps", type=o.count(1), default=None, help="steps per run (default 200,000; --quick 4,096)"
    )
    parser.add_argument("--quick", action="store_true", help="a smoke preset that finishes in minutes")
    parser.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds another benchmark")
    parser.add_argument(
        "--calibrate", action="store_true", help="recompute the tasks' reference figures (package data) instead"
    )
    parser.add_argument("--engine", choices=["local", "ray"], default="local", help="ray: the runs as Ray Tune trials")
    parser.add_argument(
        "--address", default=None, help="with --engine ray: a Ray cluster to join (default: a local Ray)"
    )
    parser.add_argument(
        "--concurrent", type=o.count(1), default=None, help="runs trained at a time (default 1; --engine ray: 2 trials)"
    )
    parser.add_argument(
        "--tuned", action="store_true", help="use train/configs/tuned/<task>-<algo>.yaml where it exists"
    )
    parser.add_argument("--no-whitebox", action="store_true", help="with --calibrate: leave the white-box attack out")
    parser.add_argument("--reference-out", type=Path, default=None, help="with --calibrate: the file to write")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="with --calibrate: take the attacks' figures from a task of the same filter, instances and protocol",
    )
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.tasks import latest
    from redgraf_env.train.benchmark import PACKAGE_REFERENCE, QUICK, STANDARD, benchmark, calibrate
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.benchmark import write_report

    if args.calibrate:
        tasks = latest() if args.tasks is None else args.tasks
        calibrate(tasks, args.reference_out or PACKAGE_REFERENCE, whitebox=not args.no_whitebox, reuse=args.reuse)
        return
    preset, console = QUICK if args.quick else STANDARD, make_console()
    result = benchmark(
        args.tasks or preset["tasks"],
        args.algos or preset["algos"],
        args.seeds or preset["seeds"],
        args.timesteps or preset["timesteps"],
        args.out,
        overwrite=args.overwrite,
        console=console,
        tuned=args.tuned,
        engine=args.engine,
        address=args.address,
        concurrent=args.concurrent,
    )
    write_report(result, args.out, console)
    write_json(args.json_path, result.payload, console)
