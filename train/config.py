"""A training run's configuration: the learner's YAML defaults (``configs/<learner>.yaml``), a user's YAML file and
overrides merged into one checked mapping (recorded as the run folder's ``config.yaml``).

Overrides are ``{"section.key": value}`` (typed values; what the library's callers build) or, at the command line's
edge only, ``key.sub=value`` strings (``--set``), read as YAML values by ``parse_overrides``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from redgraf_env.agents.policy import sb3_class
from redgraf_env.errors import ConfigurationError
from redgraf_env.train.clone import DEFAULTS as CLONE_DEFAULTS

CONFIG_DIR = Path(str(resources.files("redgraf_env.train").joinpath("configs")))
OFF_POLICY = ("sac", "td3")


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _read_yaml(path: Path, what: str) -> dict:
    """A YAML mapping from ``path``; a missing file, bad YAML or a non-mapping is a ConfigurationError naming it."""
    try:
        value = yaml.safe_load(Path(path).read_text())
    except OSError as err:
        raise ConfigurationError(f"{what} {path}: {err.strerror or err}") from None
    except yaml.YAMLError as err:
        raise ConfigurationError(f"{what} {path} is not valid YAML: {str(err).splitlines()[0]}") from None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigurationError(f"{what} {path} must hold a mapping of options, not a {type(value).__name__}")
    return value


RUN_KEYS = ("algorithm", "scenario", "seed", "instance_seed", "timesteps", "task")
"""Top-level configuration keys set from the command line beside the YAML's own."""
EVAL_KEYS = ("freq", "episodes", "steps", "instances")
"""``eval``: every ``freq`` steps the callback scores the policy on ``episodes`` x ``steps`` (steady max_i ||x_i -
x*||) and keeps the best; on the run's instance, or with ``fresh_instances`` and ``instances: K`` on K instances of the
training range (``redgraf_env.game.validation_scenarios``)."""

ACTOR_INITS = ("sb3", "zero")
"""``hyperparams.actor_init``: ``sb3``, SB3's own initialisation (PPO's action layer near zero, SAC's and TD3's
actors anywhere in the action box); ``zero``, the actor's output layer set to zero, so the untrained policy's
deterministic action is 0, in ``action_mode: residual`` the base attack itself (residual policy learning starts from
the base; SAC still explores round it)."""


def _check_keys(config: dict, defaults: dict) -> None:
    """Unknown keys, at the top level, under ``eval`` and ``normalize`` and among the SB3 algorithm's arguments, are a
    ConfigurationError naming them (``env`` is checked by EnvOptions)."""
    import inspect

    from stable_baselines3.common.vec_env import VecNormalize

    sections = {
        "": (config, set(defaults) | set(RUN_KEYS) | {"clone"}),
        "eval.": (config.get("eval") or {}, set(EVAL_KEYS)),
        "clone.": (config.get("clone") or {}, set(CLONE_DEFAULTS)),
        "normalize.": (config.get("normalize") or {}, set(inspect.signature(VecNormalize).parameters) - {"venv"}),
        "hyperparams.": (
            config.get("hyperparams") or {},
            set(inspect.signature(sb3_class(config["algo"])).parameters) - {"policy", "env"}
            | {"action_noise_std", "actor_init"},
        ),
    }
    if not isinstance(config.get("env", {}), dict):
        raise ConfigurationError(
            f"configuration key 'env' must be a mapping of environment options, got {config['env']!r}"
        )
    for prefix, (values, known) in sections.items():
        if not isinstance(values, dict):
            raise ConfigurationError(f"configuration key {prefix[:-1]!r} must be a mapping, got {values!r}")
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigurationError(
                f"unknown configuration keys {[prefix + k for k in unknown]}; valid ones are {sorted(known)}"
            )
    init = (config.get("hyperparams") or {}).get("actor_init", "sb3")
    if init not in ACTOR_INITS:
        raise ConfigurationError(f"hyperparams.actor_init must be one of {ACTOR_INITS}, got {init!r}")


COUNTS = {
    "": {"timesteps": 1, "n_envs": 1, "checkpoint_freq": 1},
    "eval.": {"freq": 1, "episodes": 1, "steps": 1},
    "hyperparams.": {"n_steps": 1, "batch_size": 1, "n_epochs": 1, "buffer_size": 1, "learning_starts": 0},
}
"""Integer settings and their least values."""
POSITIVE = ("learning_rate", "gamma", "tau", "gae_lambda", "clip_range", "vf_coef", "max_grad_norm")
"""Hyperparameters that are finite numbers > 0 (SB3 accepts some out-of-range values and trains on NaN)."""


def check_values(config: dict) -> None:
    """Each count an integer of at least its least value (``COUNTS``), each of ``POSITIVE`` a finite number > 0,
    every other numeric hyperparameter finite, ``policy_kwargs.net_arch`` positive layer widths: a ConfigurationError
    naming the key and what is allowed, before anything is built."""
    hyper = config.get("hyperparams") or {}
    for prefix, counts in COUNTS.items():
        values = {"": config, "eval.": config.get("eval") or {}, "hyperparams.": hyper}[prefix]
        for key, low in counts.items():
            if key in values:
                v = values[key]
                if isinstance(v, bool) or not isinstance(v, int) or v < low:
                    raise ConfigurationError(f"{prefix}{key} must be an integer >= {low}, got {v!r}")
    for key, v in hyper.items():
        number = isinstance(v, int | float) and not isinstance(v, bool)
        if key in POSITIVE and not (number and np.isfinite(v) and v > 0):
            raise ConfigurationError(f"hyperparams.{key} must be a finite number > 0, got {v!r}")
        if number and not np.isfinite(v):
            raise ConfigurationError(f"hyperparams.{key} must be finite, got {v!r}")
    arch = (hyper.get("policy_kwargs") or {}).get("net_arch", [64])
    if isinstance(arch, dict):
        layers = [w for part in arch.values() for w in (part if isinstance(part, list) else [part])]
    else:
        layers = arch if isinstance(arch, list) else None
    if layers is None or not all(isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in layers):
        raise ConfigurationError(
            f"hyperparams.policy_kwargs.net_arch must list layer widths (integers >= 1), or map pi/vf (qf) to such "
            f"lists, got {arch!r}"
        )


Overrides = Mapping[str, Any] | Sequence[str]
"""Changes to a run's configuration: {"section.key": value} (typed values; the library's callers), or the command
line's ``key.sub=value`` strings (``--set``, read as YAML values by ``parse_overrides``)."""


def eval_every(timesteps: int) -> dict[str, int]:
    """The override that evaluates a run of ``timesteps`` steps at least four times (at most every 10,000 steps)."""
    return {"eval.freq": min(10_000, max(timesteps // 4, 1))}


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``key.sub=value`` strings (``--set``) as {"key.sub": value}, each value read as YAML (a later key wins)."""
    out: dict[str, Any] = {}
    for item in items:
        if not isinstance(item, str) or "=" not in item:
            raise ConfigurationError(f"overrides look like key.sub=value, got {item!r}")
        key, value = item.split("=", 1)
        out[key] = _scalar(value)
    return out


def load_config(learner: str, config_file: Path | None = None, overrides: Overrides = ()) -> dict:
    """The learner's YAML defaults, merged with ``config_file`` and the ``overrides`` (``Overrides``, applied in
    order); unknown keys are refused (``_check_keys``)."""
    path = CONFIG_DIR / f"{learner}.yaml"
    if not path.exists():
        raise ConfigurationError(
            f"no configuration for {learner!r}; available: {sorted(p.stem for p in CONFIG_DIR.glob('*.yaml'))}"
        )
    defaults = _read_yaml(path, "configuration")
    config = _merge(defaults, _read_yaml(config_file, "--config")) if config_file is not None else dict(defaults)
    changes = overrides if isinstance(overrides, Mapping) else parse_overrides(overrides)
    for key, value in changes.items():
        node: dict = config
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigurationError(f"override {key}={value!r}: {p!r} is not a section")
        node[leaf] = value
    _check_keys(config, defaults)
    return config


def scenario_overrides(options: dict) -> dict[str, Any]:
    """The overrides that give a run's environment these scenario options (``EnvOptions.scenario_options``)."""
    return {f"env.scenario_options.{key}": value for key, value in options.items()}


def _scalar(text: str) -> Any:
    """A YAML value; numbers such as ``1e-3`` (a string in YAML 1.1) become floats."""
    value = yaml.safe_load(text)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value
