"""``redgraf graph``: a scenario's graph: degrees, certified robustness, each algorithm's needs."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "graph"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("graph", help="a scenario's graph: degrees, certified robustness, each algorithm's needs")
    o.add_scenario(parser)
    parser.add_argument("--seed", type=o.count(0), default=44, help="scenario seed")
    parser.add_argument("--time-limit", type=o.positive, default=120.0, help="seconds for the robustness MILP")
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--plot", type=Path, default=None, help="PNG file for a render of the network")
    o.add_instance(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.graph import graph
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.graph import write_report
    from redgraf_env.train.specs import InstanceRef

    console = make_console()
    result = graph(InstanceRef.from_args(args), args.time_limit, console)
    write_report(result, console, args.plot)
    write_json(args.json_path, result.payload, console)
