"""redgraf-env: Byzantine-resilient distributed optimisation (REDGRAF) as a batched simulator and RL environments.

``import redgraf_env`` registers ``redgraf_env/REDGRAF-v1`` with Gymnasium (``gymnasium.make``: one network, one
policy for every Byzantine node; ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``: a batch of
networks advanced together) and in PettingZoo's parallel registry; ``redgraf_env.parallel_env`` and
``redgraf_env.make_vec_env`` build the PettingZoo and SB3 views (``redgraf_env.envs``). The benchmark's tasks
(``redgraf_env.tasks``: ``redgraf_env/SDMMFD-paper-v1`` and the others, every option frozen) are registered the same
way; ``parallel_env(task=...)`` and ``make_vec_env(n, task=...)`` build them.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import gymnasium
import pettingzoo

from redgraf_env.kernel_cache import drop_stale_kernels


def _kernel_folders() -> list[Path]:
    """This package's folder and, where it lives elsewhere (an editable install), ``redgraf_env.agents``'s."""
    here = Path(__file__).parent
    agents = Path(next(iter(importlib.util.find_spec("redgraf_env.agents").submodule_search_locations)))
    return [here] if agents.resolve().is_relative_to(here.resolve()) else [here, agents]


drop_stale_kernels(_kernel_folders())  # before any kernel module is imported (redgraf_env.kernel_cache)

from redgraf_env.envs import make_vec_env, parallel_env  # noqa: E402
from redgraf_env.tasks import TASKS  # noqa: E402

gymnasium.register(
    "redgraf_env/REDGRAF-v1",
    entry_point="redgraf_env.views.gymnasium_env:JointAttackEnv",
    vector_entry_point="redgraf_env.views.gymnasium_env:AttackVectorEnv",
    max_episode_steps=100,
)
pettingzoo.register(
    "parallel", "redgraf_env/REDGRAF-v1", entry_point="redgraf_env.views.pettingzoo_env:ParallelAttackEnv"
)
for _task in TASKS.values():  # the benchmark's tasks (redgraf_env.tasks): every option frozen, overrides refused
    gymnasium.register(
        _task.gym_id,
        entry_point="redgraf_env.views.gymnasium_env:JointAttackEnv",
        vector_entry_point="redgraf_env.views.gymnasium_env:AttackVectorEnv",
        max_episode_steps=_task.horizon,
        kwargs={"task": _task.id},
    )
    pettingzoo.register(
        "parallel",
        _task.gym_id,
        entry_point="redgraf_env.views.pettingzoo_env:ParallelAttackEnv",
        kwargs={"task": _task.id},
    )

__all__ = ["TASKS", "make_vec_env", "parallel_env"]
