"""``redgraf reproduce``: reproduce the paper's Section 6 experiment (Figure 3)."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "reproduce"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("reproduce", help="reproduce the paper's Section 6 experiment (Figure 3)")
    parser.add_argument("--alpha", type=o.floats, default=[0.02, 0.04], help="step sizes")
    parser.add_argument("--seed", type=o.count(0), default=44, help="scenario seed")
    parser.add_argument("--rounds", type=o.count(1), default=4, help="independent rounds, run as one batch")
    parser.add_argument("--steps", type=o.count(1), default=300, help="steps per round")
    parser.add_argument("--algorithms", type=o.filter_names, default=["sdmmfd", "sdfd", "cwtm", "rvo"])
    parser.add_argument("--weights", choices=["random", "uniform"], default="random")
    o.add_scenario(parser)
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="folder for the PNG figures")
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument(
        "--trace", type=Path, default=None, help="write DIR/<algorithm>.npz for round 0 of the first alpha"
    )
    o.add_instance(parser)
    parser.add_argument(
        "--fresh-init", action="store_true", help="draw x[0] even when the instance file carries initial states"
    )
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.reproduce import write_report
    from redgraf_env.train.reproduce import reproduce
    from redgraf_env.train.specs import InstanceRef

    console = make_console()
    result = reproduce(
        InstanceRef.from_args(args),
        args.alpha,
        rounds=args.rounds,
        steps=args.steps,
        algorithms=args.algorithms,
        weights=args.weights,
        trace=args.trace,
        fresh_init=args.fresh_init,
        console=console,
    )
    write_report(result, console, args.out)
    write_json(args.json_path, result.payload, console)
