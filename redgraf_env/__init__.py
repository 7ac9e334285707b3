"""redgraf-env: Byzantine-resilient distributed optimisation (REDGRAF) as a batched simulator and RL environments.

``import redgraf_env`` registers ``redgraf_env/REDGRAF-v1`` with Gymnasium (``gymnasium.make``: one network, one
policy for every Byzantine node; ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``: a batch of
networks advanced together) and in PettingZoo's parallel registry; ``redgraf_env.parallel_env`` and
``redgraf_env.make_vec_env`` build the PettingZoo and SB3 views (``redgraf_env.envs``).
"""

from __future__ import annotations

import gymnasium
import pettingzoo

from redgraf_env.envs import make_vec_env, parallel_env

gymnasium.register(
    "redgraf_env/REDGRAF-v1",
    entry_point="redgraf_env.views.gymnasium_env:JointAttackEnv",
    vector_entry_point="redgraf_env.views.gymnasium_env:AttackVectorEnv",
    max_episode_steps=100,
)
pettingzoo.register(
    "parallel", "redgraf_env/REDGRAF-v1", entry_point="redgraf_env.views.pettingzoo_env:ParallelAttackEnv"
)

__all__ = ["make_vec_env", "parallel_env"]
