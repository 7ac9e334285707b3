"""``redgraf worstcase``: the exact worst case on a small network (a MILP) and every attack scored against it."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "worstcase"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "worstcase", help="the exact worst case on a small network (a MILP) and every attack scored against it"
    )
    parser.add_argument("--algorithm", default="cwtm", choices=["cwtm", "rvo"], help="the filter (modelled exactly)")
    o.add_scenario(parser)
    parser.set_defaults(scenario="small")
    parser.add_argument("--seed", type=o.count(0), default=0, help="instance and x[0] seed")
    parser.add_argument("--horizon", type=o.count(1), default=4, help="steps T of the attack")
    parser.add_argument("--objective", choices=["x_star", "x_c"], default="x_star", help="max_i |x_i[T] - x*| or - x_c")
    parser.add_argument("--weights", choices=["uniform"], default="uniform")
    parser.add_argument("--time-limit", type=o.positive, default=600.0, help="seconds for the MILP")
    parser.add_argument("--attack", default="all", help="attacks to score: comma-separated names, or 'all'")
    parser.add_argument("--out", type=Path, default=Path("runs/worstcase"))
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a worst-case run")
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.agents import FOUND, LESSONS
    from redgraf_env.train.attack import attack_names
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.worstcase import write_report
    from redgraf_env.train.specs import InstanceRef
    from redgraf_env.train.worstcase import worstcase

    console = make_console()
    names = attack_names(args.attack) + ([*FOUND, *LESSONS] if args.attack == "all" else [])
    payload = worstcase(
        args.algorithm,
        InstanceRef.from_args(args),
        args.horizon,
        args.objective,
        args.weights,
        args.out,
        time_limit=args.time_limit,
        attacks=names,
        overwrite=args.overwrite,
        console=console,
    )
    write_report(payload, args.out, console)
    write_json(args.json_path, payload, console)
