"""``redgraf compare``: every algorithm x the attack library on one instance: the most robust first."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "compare"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "compare", help="every algorithm x the attack library on one instance: the most robust first"
    )
    parser.add_argument("--algorithms", type=o.filter_names, default=None, help="default: every algorithm")
    parser.add_argument("--attack", default="all", help="comma-separated attack names, or 'all'")
    o.add_scenario(parser)
    parser.add_argument("--episodes", type=o.count(1), default=16)
    parser.add_argument("--steps", type=o.count(1), default=300)
    parser.add_argument("--seed", type=o.count(0), default=44, help="instance and evaluation seed")
    parser.add_argument(
        "--learned", type=o.count(0), default=0, help="also train a PPO attacker of N steps per algorithm"
    )
    parser.add_argument("--out", type=Path, default=Path("runs/compare"), help="folder of the learned attackers' runs")
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--plot", type=Path, default=None, help="folder for compare.png")
    o.add_instance(parser)
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.attack import attack_names
    from redgraf_env.train.compare import compare
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.compare import write_report
    from redgraf_env.train.specs import InstanceRef, Protocol

    console = make_console()
    payload = compare(
        InstanceRef.from_args(args),
        Protocol.from_args(args),
        args.algorithms,
        attack_names(args.attack),
        learned=args.learned,
        out=args.out,
        console=console,
    )
    write_report(payload, console, args.plot)
    write_json(args.json_path, payload, console)
