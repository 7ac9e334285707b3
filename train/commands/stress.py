"""``redgraf stress``: stress-test each filter's R* bound with every attack and a learned one."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "stress"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("stress", help="stress-test each filter's R* bound with every attack and a learned one")
    parser.add_argument("--algorithms", type=o.filter_names, default=["cwtm", "sdfd", "sdmmfd", "rvo"])
    parser.add_argument(
        "--scenario",
        type=o.scenario_names,
        default=["paper", "tight"],
        help="named scenarios, comma-separated",
    )
    o.add_scenario_options(parser)
    parser.add_argument("--budget", choices=["quick", "standard", "full"], default="quick")
    parser.add_argument(
        "--weights",
        choices=["random", "uniform"],
        default="random",
        help="averaging weights of every run (the certified bound is the one for these weights)",
    )
    parser.add_argument("--seed", type=o.count(0), default=44, help="instance seed, also of the evaluation")
    parser.add_argument(
        "--seeds", type=o.seeds, default=[0], help="training seeds of the learned attacker, e.g. 0,1,2,3,4"
    )
    parser.add_argument("--out", type=Path, default=Path("runs/stress"))
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--whitebox", action="store_true", help="also run the white-box attack (minutes per filter)")
    parser.add_argument(
        "--warm-start",
        action="store_true",
        help="clone the white-box attack into the learned attackers before RL (runs it, as --whitebox)",
    )
    o.add_overrides(
        parser, "override of the learned attackers' training configuration, applied last, e.g. env.action_mode=rank"
    )
    parser.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a stress run")
    o.add_instance(parser)
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.config import parse_overrides
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.attack import ranked_table
    from redgraf_env.train.report.stress import write_report
    from redgraf_env.train.specs import StressSpec
    from redgraf_env.train.stress import stress

    console = make_console()
    spec = StressSpec(
        algorithms=tuple(args.algorithms),
        scenarios=tuple(args.scenario),
        budget=args.budget,
        seed=args.seed,
        seeds=tuple(args.seeds),
        weights=args.weights,
        whitebox=args.whitebox,
        warm_start=args.warm_start,
        training=parse_overrides(args.set),
        instance=args.instance,
        scenario_options=dict(args.scenario_options),
        robustness_check=args.robustness_check,
    )
    result = stress(
        spec, args.out, overwrite=args.overwrite, console=console, show=lambda a, r: console.print(ranked_table(a, r))
    )
    write_report(result, args.out, console)
    write_json(args.json_path, result.payload, console)
