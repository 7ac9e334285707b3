"""``redgraf tasks``: the benchmark's registered tasks: sizes, horizon, reference figures."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "tasks"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("tasks", help="the benchmark's registered tasks: sizes, horizon, reference figures")
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--markdown", action="store_true", help="print the table as markdown (the README's)")
    parser.add_argument(
        "--rl-zoo3",
        type=Path,
        default=None,
        metavar="DIR",
        help="also write rl_zoo3 hyperparameter files (ppo.yml, sac.yml, td3.yml, one entry per task) into DIR",
    )
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.benchmark import task_rows
    from redgraf_env.train.output import make_console, write_json
    from redgraf_env.train.report.benchmark import markdown_tasks, tasks_table

    console, rows = make_console(), task_rows()
    if args.markdown:
        print(markdown_tasks(rows))  # plain text: no console markup or wrapping
    else:
        console.print(tasks_table(rows))
    write_json(args.json_path, {"tasks": rows}, console)
    if args.rl_zoo3 is not None:
        from redgraf_env.train.zoo import write_zoo_files

        for path in write_zoo_files(args.rl_zoo3):
            console.print(f"wrote {path}")
