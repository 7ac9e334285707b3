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
    from redgraf_env.train.graph import graph_report

    graph_report(
        args.scenario,
        args.seed,
        args.time_limit,
        json_path=args.json_path,
        plot=args.plot,
        instance=args.instance,
        **dict(args.scenario_options),
    )
