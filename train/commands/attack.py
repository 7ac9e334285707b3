"""``redgraf attack``: evaluate attacks on one filter: steady-state table, curves, JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "attack"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("attack", help="evaluate attacks on one filter: steady-state table, curves, JSON")
    parser.add_argument("--algorithm", default="cwtm", type=o.filter_name, help=o.ALGORITHM_HELP)
    parser.add_argument(
        "--attack",
        default="all",
        help="comma-separated attack names; 'all' = every attack but 'whitebox' (e.g. all,whitebox)",
    )
    o.add_scenario(parser)
    parser.add_argument("--episodes", type=o.count(1), default=16, help="evaluation episodes")
    parser.add_argument("--steps", type=o.count(1), default=300, help="steps per episode")
    parser.add_argument("--seed", type=o.count(0), default=44, help="instance and evaluation seed")
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--plot", type=Path, default=None, help="folder for attacks_<algorithm>.png")
    o.add_instance(parser)
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.attack import attack, attack_names
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.attack import write_report
    from redgraf_env.train.specs import InstanceRef, Protocol

    console = make_console()
    names = attack_names(args.attack)
    result = attack(args.algorithm, InstanceRef.from_args(args), Protocol.from_args(args), names, console)
    write_report(result, console, args.plot)
    write_json(args.json_path, result.payload, console)
