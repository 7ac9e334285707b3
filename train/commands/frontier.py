"""``redgraf frontier``: sweep the conditioning and step size: where is R* tight, where do attacks act?."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.train.commands import options as o

NAME = "frontier"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser(
        "frontier", help="sweep the conditioning and step size: where is R* tight, where do attacks act?"
    )
    parser.add_argument(
        "--kappa", type=o.floats, default=[1.2, 2.0, 5.0, 20.0, 143.0], help="eigenvalue ranges [1, kappa]"
    )
    parser.add_argument("--alpha-fraction", type=o.floats, default=[0.1, 1.0], help="step sizes as fractions of 1/L~")
    parser.add_argument(
        "--algorithms", type=o.filter_names, default=["cwtm", "sdfd", "sdmmfd", "rvo"], help="filters, comma-separated"
    )
    parser.add_argument(
        "--budget", choices=["quick", "standard", "full"], default="quick", help="episodes x steps per attack"
    )
    parser.add_argument("--learned", action="store_true", help="also train a PPO attacker at every point (slow)")
    parser.add_argument(
        "--weights", choices=["random", "uniform"], default="random", help="averaging weights of every run"
    )
    parser.add_argument("--seed", type=o.count(0), default=44, help="instance seed")
    parser.add_argument("--out", type=Path, default=Path("runs/frontier"), help="a fresh folder for the run")
    parser.add_argument("--json", type=Path, default=None, dest="json_path", help="also write the JSON payload here")
    parser.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a frontier run")
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.frontier import frontier
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.attack import ranked_table
    from redgraf_env.train.report.frontier import write_report

    console = make_console()
    result = frontier(
        args.kappa,
        args.alpha_fraction,
        args.algorithms,
        args.budget,
        args.seed,
        args.out,
        learned=args.learned,
        robustness_check=args.robustness_check,
        overwrite=args.overwrite,
        console=console,
        weights=args.weights,
        show=lambda a, r: console.print(ranked_table(a, r)),
    )
    write_report(result, args.out, console)
    write_json(args.json_path, result.payload, console)
