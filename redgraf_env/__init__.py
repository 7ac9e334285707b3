"""redgraf-env: Byzantine-resilient distributed optimisation (REDGRAF) as a batched simulator and RL environments.

``import redgraf_env`` registers ``redgraf_env/REDGRAF-v1`` with Gymnasium (``gymnasium.make``: one network, one
policy for every Byzantine node; ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``: a batch of
networks advanced together) and in PettingZoo's parallel registry, and the benchmark's tasks (``redgraf_env.tasks``:
``redgraf_env/SDMMFD-paper-v1`` and the others, every option frozen) the same way. It has no other effect: the names
below are imported on first use.

The public API (``__all__``): the environments (``parallel_env``, ``make_vec_env``; ``task=`` builds a benchmark
task), the simulator and the evaluation protocol (``Simulator``, ``evaluate``, ``make_scenario``, ``analyse``), the
attacks (``make_attack``, ``load``: a trained attacker), your own parts (``register_filter``, ``register_attack``,
``register_scenario``, ``load_plugins``; ``Algorithm``, ``ScenarioSpec``, ``Attack``) and the experiments as library
calls with typed settings (``train_attacker(TrainConfig(...), out)``, ``stress(StressSpec(...), out)``;
``InstanceRef``, ``Protocol``), which return their results and print nothing unless given a console.

This file is the package's front door, outside its layers (``tests/test_layers.py``): it names every layer's public
parts and imports none of them until one is used.
"""

from __future__ import annotations

import importlib

import gymnasium
import pettingzoo

from redgraf_env.tasks import TASKS

_PUBLIC = {
    "parallel_env": "redgraf_env.agents.envs",
    "make_vec_env": "redgraf_env.agents.envs",
    "EnvOptions": "redgraf_env.game",
    "Simulator": "redgraf_env.simulator",
    "evaluate": "redgraf_env.evaluation",
    "make_scenario": "redgraf_env.scenario",
    "ScenarioSpec": "redgraf_env.scenario",
    "register_scenario": "redgraf_env.scenario",
    "Algorithm": "redgraf_env.algorithms",
    "register_filter": "redgraf_env.algorithms",
    "analyse": "redgraf_env.theory",
    "load_plugins": "redgraf_env.plugins",
    "Attack": "redgraf_env.agents",
    "make_attack": "redgraf_env.agents",
    "register_attack": "redgraf_env.agents",
    "load": "redgraf_env.agents",
    "InstanceRef": "redgraf_env.train.specs",
    "Protocol": "redgraf_env.train.specs",
    "TrainConfig": "redgraf_env.train.specs",
    "StressSpec": "redgraf_env.train.specs",
    "train_attacker": "redgraf_env.train.train",
    "stress": "redgraf_env.train.stress",
}


def __getattr__(name: str):
    """A public name, imported from its module on first use."""
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'redgraf_env' has no attribute {name!r}")


ENTRY_POINTS = "redgraf_env.agents.envs"
"""Where the registered ids are built (their names resolved, a ``residual`` codec's base attack made)."""


def _register(gym_id: str, max_episode_steps: int, kwargs: dict) -> None:
    gymnasium.register(
        gym_id,
        entry_point=f"{ENTRY_POINTS}:gymnasium_env",
        vector_entry_point=f"{ENTRY_POINTS}:gymnasium_vector_env",
        max_episode_steps=max_episode_steps,
        kwargs=kwargs,
    )
    pettingzoo.register("parallel", gym_id, entry_point=f"{ENTRY_POINTS}:parallel_env", kwargs=kwargs)


_register("redgraf_env/REDGRAF-v1", 100, {})
for _task in TASKS.values():  # the benchmark's tasks (redgraf_env.tasks): every option frozen, overrides refused
    _register(_task.gym_id, _task.horizon, {"task": _task.id})

__all__ = ["TASKS", *_PUBLIC]
