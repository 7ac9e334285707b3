"""redgraf-env: Byzantine-resilient distributed optimisation (REDGRAF) as a batched simulator and RL environments.

``import redgraf_env`` registers ``redgraf_env/REDGRAF-v0`` with Gymnasium (the joint single-agent view) and in
PettingZoo's parallel registry (``pettingzoo.make("parallel", "redgraf_env/REDGRAF-v0", algorithm=...)``);
``redgraf_env.parallel_env`` and ``redgraf_env.make_vec_env`` build the PettingZoo and SB3 views (``redgraf_env.envs``).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import pettingzoo

gymnasium.register("redgraf_env/REDGRAF-v0", entry_point="redgraf_env.envs:JointAttackEnv")
pettingzoo.register("parallel", "redgraf_env/REDGRAF-v0", entry_point="redgraf_env.envs:ParallelAttackEnv")


def parallel_env(algorithm: str = "cwtm", scenario: str = "paper", **options: Any):
    """The PettingZoo parallel environment; see ``redgraf_env.envs`` for the options."""
    from redgraf_env.envs import parallel_env as make

    return make(algorithm, scenario, **options)


def make_vec_env(
    n_envs: int, algorithm: str = "cwtm", scenario: str = "paper", mode: str = "joint", seed: int = 0, **options: Any
):
    """A native Stable-Baselines3 VecEnv over one batch; see ``redgraf_env.envs`` for the options."""
    from redgraf_env.envs import make_vec_env as make

    return make(n_envs, algorithm, scenario, mode=mode, seed=seed, **options)
