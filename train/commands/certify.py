"""``redgraf certify``: a certified bound on what any Byzantine behaviour can do, per filter."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "certify"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("certify", help="a certified bound on what any Byzantine behaviour can do, per filter")
    parser.add_argument(
        "--algorithms",
        type=o.filter_names,
        default=None,
        help="filters, comma-separated (default cwtm,sdmmfd,sdfd,rvo)",
    )
    o.add_scenario(parser)
    parser.add_argument("--seed", type=o.count(0), default=44, help="scenario seed")
    parser.add_argument(
        "--weights", choices=["random", "uniform"], default="random", help="averaging weights the bound holds for"
    )
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--plot", type=Path, default=None, help="PNG file for the boxes that hold every state")
    o.add_instance(parser)
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.certify import certify_filters
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.certify import write_report
    from redgraf_env.train.specs import InstanceRef

    console = make_console()
    result = certify_filters(InstanceRef.from_args(args), args.algorithms, args.weights)
    write_report(result, console, args.plot)
    write_json(args.json_path, result.payload, console)
