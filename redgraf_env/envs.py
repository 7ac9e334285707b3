"""The environments: the attack game (``redgraf_env.game``, where spaces, reward, start, end and infos are documented)
and its views (``redgraf_env.views``), made here.

>>> import redgraf_env
>>> env = redgraf_env.parallel_env("sdmmfd")  # PettingZoo, one agent per Byzantine node
>>> venv = redgraf_env.make_vec_env(64, "cwtm", mode="shared", seed=0)  # SB3 VecEnv, one batch of 64 networks
>>> venv.num_envs, venv.action_space.shape
(128, (2,))
>>> env = redgraf_env.parallel_env(task="SDMMFD-paper-v1")  # a benchmark task (redgraf_env.tasks), options frozen

Version history: v1 (this): flat action spaces, the ``oriented`` one-row actions and instance 44 by default, seeds
through ``reset``; v0 (removed): structured (A, rows, d_msg) actions, per-receiver ``box`` actions, instance 0.
"""

from __future__ import annotations

from typing import Any

from redgraf_env.game import EnvOptions


def _given(algorithm: str | None, scenario: str | None, options: dict[str, Any]) -> dict[str, Any]:
    """The options passed (a task refuses any of them: ``redgraf_env.game.resolve_options``)."""
    return {**{k: v for k, v in (("algorithm", algorithm), ("scenario", scenario)) if v is not None}, **options}


def parallel_env(
    algorithm: str | None = None,
    scenario: str | None = None,
    render_mode: str | None = None,
    task: str | None = None,
    **options: Any,
):
    """The PettingZoo parallel environment (``redgraf_env.views.pettingzoo_env.ParallelAttackEnv``) against
    ``algorithm`` (default cwtm) on ``scenario`` (default paper); ``task``: a benchmark task id
    (``SDMMFD-paper-v1``), whose options are all frozen (any option beside it is refused)."""
    from redgraf_env.views.pettingzoo_env import ParallelAttackEnv

    return ParallelAttackEnv(render_mode=render_mode, task=task, **_given(algorithm, scenario, options))


def make_vec_env(
    n_envs: int,
    algorithm: str | None = None,
    scenario: str | None = None,
    mode: str = "joint",
    seed: int | None = 0,
    task: str | None = None,
    **options: Any,
):
    """A native SB3 VecEnv of ``n_envs`` networks advanced as one batch (``redgraf_env.views.sb3_vec_env``), seeded
    with ``seed`` for its first ``reset()`` as ``VecEnv.seed`` does; ``algorithm``, ``scenario`` and ``task`` as in
    ``parallel_env``."""
    from redgraf_env.views.sb3_vec_env import AttackVecEnv

    venv = AttackVecEnv(n_envs, mode=mode, task=task, **_given(algorithm, scenario, options))
    if seed is not None:
        venv.seed(seed)
    return venv


def __getattr__(name: str):
    """The view classes, imported on first use (each needs its framework)."""
    views = {
        "ParallelAttackEnv": "pettingzoo_env",
        "JointAttackEnv": "gymnasium_env",
        "AttackVectorEnv": "gymnasium_env",
        "AttackVecEnv": "sb3_vec_env",
    }
    if name in views:
        import importlib

        return getattr(importlib.import_module(f"redgraf_env.views.{views[name]}"), name)
    raise AttributeError(name)


__all__ = ["EnvOptions", "make_vec_env", "parallel_env"]
