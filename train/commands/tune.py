"""``redgraf tune``: Optuna search over an SB3 algorithm's hyperparameters on one benchmark task."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.errors import ConfigurationError
from redgraf_env.train.commands import options as o

NAME = "tune"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("tune", help="Optuna search over an SB3 algorithm's hyperparameters on one benchmark task")
    parser.add_argument("--task", required=True, type=o.task_names, help="a task id or name")
    parser.add_argument("--algo", default="ppo", choices=["ppo", "sac", "td3"])
    parser.add_argument("--trials", type=o.count(1), default=20, help="trials this worker runs")
    parser.add_argument("--timesteps", type=o.count(1), default=50_000, help="training steps per trial")
    parser.add_argument(
        "--storage", default=None, help="an Optuna storage URL shared by workers, e.g. sqlite:///tune.db"
    )
    parser.add_argument("--study-name", default=None, help="default: <task>-<algo>")
    parser.add_argument("--seed", type=o.count(0), default=0, help="sampler and training seed")
    parser.add_argument("--out", type=Path, default=Path("runs/tune"), help="folder of the trials' runs")
    parser.add_argument("--write", type=Path, default=None, help="the tuned YAML (default OUT/tuned.yaml)")
    parser.add_argument(
        "--pruner", choices=["median", "none"], default="median", help="none: every trial runs to its end"
    )
    return parser


def run(args: argparse.Namespace) -> None:
    from redgraf_env.train.tune import tune

    if len(args.task) != 1:
        raise ConfigurationError(f"--task names one task, got {args.task}")
    tune(
        args.task[0],
        args.algo,
        args.trials,
        args.timesteps,
        args.out,
        args.storage,
        args.study_name,
        args.seed,
        args.write,
        pruner=args.pruner,
    )
