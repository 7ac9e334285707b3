"""``redgraf train``: train an SB3 attacker against one filter (resumable)."""

from __future__ import annotations

import argparse
from pathlib import Path

from redgraf_env.errors import ConfigurationError
from redgraf_env.train.commands import options as o

NAME = "train"


def add_parser(sub) -> argparse.ArgumentParser:
    parser = sub.add_parser("train", help="train an SB3 attacker against one filter (resumable)")
    parser.add_argument("--algorithm", type=o.filter_name, help=f"{o.ALGORITHM_HELP} (default cwtm)")
    parser.add_argument(
        "--algo", "--learner", dest="learner", choices=["ppo", "sac", "td3"], help="the SB3 learner (default ppo)"
    )
    parser.add_argument("--scenario", help="a named scenario (default paper)")
    parser.add_argument("--instance-seed", type=o.count(0), help="seed of the scenario instance (default 44)")
    parser.add_argument(
        "--timesteps",
        type=o.count(1),
        default=None,
        help="total training steps, a target counted from 0",
    )
    parser.add_argument("--n-envs", type=o.count(1), default=None, help="networks per batch (default: the config's)")
    parser.add_argument("--mode", choices=["joint", "shared"], default=None)
    parser.add_argument(
        "--task",
        default=None,
        help="a benchmark task id (redgraf tasks): replaces --algorithm, --scenario, the instance",
    )
    parser.add_argument("--seed", type=o.count(0), help="training seed (default 0)")
    parser.add_argument("--out", type=Path, default=Path("runs/train"))
    parser.add_argument("--config", type=Path, default=None, help="YAML merged over the algorithm's defaults")
    o.add_overrides(parser, "override, e.g. hyperparams.n_steps=64")
    parser.add_argument(
        "--engine", choices=["sb3", "rllib"], default="sb3", help="rllib: RLlib multi-agent PPO on --task (ray extra)"
    )
    parser.add_argument("--iterations", type=o.count(1), default=2, help="with --engine rllib: PPO iterations")
    parser.add_argument("--wandb", action="store_true", help="also log to Weights & Biases, offline (needs wandb)")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/checkpoints/latest")
    parser.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a run")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    o.add_instance(parser)
    o.add_allow_weak_graph(parser)
    return parser


def run(args: argparse.Namespace) -> None:
    if args.engine == "rllib":
        from redgraf_env.train.ray_engine import rllib_train

        if args.task is None:
            raise ConfigurationError("--engine rllib trains on a benchmark task: give --task (redgraf tasks)")
        rllib_train(args.task, args.iterations, args.seed, args.out)
    else:
        from redgraf_env.train.output import make_console
        from redgraf_env.train.specs import TrainConfig
        from redgraf_env.train.train import train_attacker

        cfg = TrainConfig(
            algorithm=args.algorithm,
            learner=args.learner,
            scenario=args.scenario,
            instance_seed=args.instance_seed,
            instance=args.instance,
            task=args.task,
            timesteps=args.timesteps,
            n_envs=args.n_envs,
            mode=args.mode,
            seed=args.seed,
            config_file=args.config,
            robustness_check=args.robustness_check,
        ).with_overrides(args.set)
        train_attacker(
            cfg,
            args.out,
            resume=args.resume,
            overwrite=args.overwrite,
            progress_bar=not args.no_progress,
            console=make_console(),
            wandb=args.wandb,
        )
