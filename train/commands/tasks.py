"""``redgraf tasks``: the benchmark's registered tasks: sizes, horizon, reference figures."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "tasks"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("tasks", help="the benchmark's registered tasks: sizes, horizon, reference figures")
    parser.add_argument("--json", type=Path, default=None, dest="json_path")
    parser.add_argument("--markdown", action="store_true", help="print the table as markdown (the README's)")
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.benchmark import tasks_table

    tasks_table(json_path=args.json_path, markdown=args.markdown)
