"""``redgraf worstcase``: the exact worst case on a small network (a MILP) and every attack scored against it."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.rollout import OBJECTIVES
from redgraf_env.train.commands import options as o

NAME = "worstcase"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "worstcase", help="the exact worst case on a small network (a MILP) and every attack scored against it"
    )
    parser.add_argument(
        "--algorithm", default="cwtm", choices=["cwtm", "rvo", "sdfd"], help="the filter (modelled exactly)"
    )
    o.add_scenario(parser)
    parser.set_defaults(scenario="small")
    parser.add_argument("--seed", type=o.count(0), default=0, help="instance and x[0] seed")
    parser.add_argument("--horizon", type=o.count(1), default=4, help="steps T of the attack")
    parser.add_argument("--objective", choices=list(OBJECTIVES), default="x_star", help="max_i |x_i[T] - x*| or - x_c")
    parser.add_argument("--weights", choices=["uniform"], default="uniform")
    parser.add_argument("--time-limit", type=o.positive, default=600.0, help="seconds for the MILP")
    parser.add_argument("--attack", default="all", help="attacks to score: comma-separated names, or 'all'")
    parser.add_argument(
        "--learned",
        action="store_true",
        help="also train PPO attackers for this worst case and score them: residual over the strongest base "
        "(learned[s]) and from scratch (learned_scratch[s])",
    )
    parser.add_argument("--timesteps", type=o.count(1), default=None, help="PPO steps per learned attacker")
    parser.add_argument("--seeds", type=o.seeds, default=[0], help="training seeds of the learned attackers")
    o.add_overrides(parser, "override of both learners' configuration")
    parser.add_argument("--out", type=Path, default=Path("runs/worstcase"))
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a worst-case run")
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.attack import attack_names
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.worstcase import write_report
    from redgraf_env.train.specs import InstanceRef
    from redgraf_env.train.worstcase import Learning, worstcase

    console = make_console()
    names = None if args.attack == "all" else attack_names(args.attack)  # all: the library, its searches, white-box
    payload = worstcase(
        args.algorithm,
        InstanceRef.from_args(args),
        args.horizon,
        args.objective,
        args.weights,
        args.out,
        time_limit=args.time_limit,
        attacks=names,
        learning=Learning(args.timesteps or Learning.timesteps, tuple(args.seeds), tuple(args.set))
        if args.learned
        else None,
        overwrite=args.overwrite,
        console=console,
    )
    write_report(payload, args.out, console)
    write_json(args.json_path, payload, console)
