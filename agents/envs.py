"""The environments with their parts built: the attack game (``redgraf_env.game``, where spaces, reward, start, end
and infos are documented) and its views (``redgraf_env.views``), made from names.

This is where a ``residual`` codec's base attack (``base_attack`` with ``base_params``) is built: the game below
knows attacks only as values. ``redgraf_env.parallel_env``, ``redgraf_env.make_vec_env`` and the registered
Gymnasium / PettingZoo ids (``redgraf_env/REDGRAF-v1`` and the benchmark's tasks) all come here.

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

from redgraf_env.agents.registry import BASES, make_attack
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import EnvOptions, resolve_options


def make_base(options: EnvOptions):
    """The ``residual`` codec's base attack: ``base_attack`` with its ``base_params`` (None for the other codecs,
    whose options are still checked)."""
    if options.base_attack not in BASES:
        raise ConfigurationError(f"option base_attack={options.base_attack!r} is not one of {BASES}")
    try:
        base = make_attack(options.base_attack, **options.base_params)
    except TypeError as e:
        raise ConfigurationError(
            f"option base_params={options.base_params!r} do not fit {options.base_attack!r}: {e}"
        ) from None
    return base if options.action_mode == "residual" else None


def _given(algorithm, scenario, options: dict[str, Any]) -> dict[str, Any]:
    """The options passed (a task refuses any of them: ``redgraf_env.game.resolve_options``)."""
    return {**{k: v for k, v in (("algorithm", algorithm), ("scenario", scenario)) if v is not None}, **options}


def _base(task: str | None, options: dict[str, Any]):
    return make_base(resolve_options(task, **options))


def parallel_env(algorithm=None, scenario=None, render_mode: str | None = None, task: str | None = None, **options):
    """The PettingZoo parallel environment (``redgraf_env.views.pettingzoo_env.ParallelAttackEnv``) against
    ``algorithm`` (a name or an ``Algorithm``; default cwtm) on ``scenario`` (a name or a ``ScenarioSpec``; default
    paper); ``task``: a benchmark task id (``SDMMFD-paper-v1``), whose options are all frozen (any option beside it is
    refused)."""
    from redgraf_env.views.pettingzoo_env import ParallelAttackEnv

    given = _given(algorithm, scenario, options)
    return ParallelAttackEnv(render_mode=render_mode, task=task, base=_base(task, given), **given)


def make_vec_env(
    n_envs: int,
    algorithm=None,
    scenario=None,
    mode: str = "joint",
    seed: int | None = 0,
    task: str | None = None,
    **options,
):
    """A native SB3 VecEnv of ``n_envs`` networks advanced as one batch (``redgraf_env.views.sb3_vec_env``), seeded
    with ``seed`` for its first ``reset()`` as ``VecEnv.seed`` does; ``algorithm``, ``scenario`` and ``task`` as in
    ``parallel_env``."""
    from redgraf_env.views.sb3_vec_env import AttackVecEnv

    given = _given(algorithm, scenario, options)
    venv = AttackVecEnv(n_envs, mode=mode, task=task, base=_base(task, given), **given)
    if seed is not None:
        venv.seed(seed)
    return venv


def gymnasium_env(render_mode: str | None = None, task: str | None = None, **options):
    """``gymnasium.make``'s entry point: ``redgraf_env.views.gymnasium_env.JointAttackEnv``."""
    from redgraf_env.views.gymnasium_env import JointAttackEnv

    return JointAttackEnv(render_mode=render_mode, task=task, base=_base(task, options), **options)


def gymnasium_vector_env(num_envs: int, task: str | None = None, **kwargs):
    """``gymnasium.make_vec``'s vector entry point: ``redgraf_env.views.gymnasium_env.AttackVectorEnv``."""
    from redgraf_env.views.gymnasium_env import VECTOR_ARGUMENTS, AttackVectorEnv

    options = {k: v for k, v in kwargs.items() if k not in VECTOR_ARGUMENTS}
    return AttackVectorEnv(num_envs, task=task, base=_base(task, options), **kwargs)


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


__all__ = ["BASES", "EnvOptions", "gymnasium_env", "gymnasium_vector_env", "make_base", "make_vec_env", "parallel_env"]
