"""What every view shares: seeding, per-network info dicts, rendering."""

from __future__ import annotations

import warnings

import numpy as np
from gymnasium.utils import seeding

from redgraf_env.errors import ConfigurationError
from redgraf_env.game import Game, GameState


def require_base(game: Game) -> None:
    """A ``residual`` codec needs its base attack as a value (``base=``); the constructors that take names build it
    (``redgraf_env.parallel_env``, ``make_vec_env``, ``gymnasium.make``)."""
    if game.options.action_mode == "residual" and game.base is None:
        raise ConfigurationError(
            f"action_mode='residual' refines a base attack ({game.options.base_attack!r}), given as a value: pass "
            "base=redgraf_env.agents.make_attack(...), or build the environment with redgraf_env.parallel_env, "
            "redgraf_env.make_vec_env or gymnasium.make, which build it from base_attack"
        )


def seeded_rng(seed: int | None) -> np.random.Generator:
    """The game's generator for ``reset(seed=...)``: Gymnasium's ``np_random`` (OS entropy when ``seed`` is None)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
        raise ConfigurationError(f"a seed must be a non-negative integer, got {seed!r}")
    rng, _ = seeding.np_random(None if seed is None else int(seed))
    return rng


def no_options(options: dict | None) -> None:
    """Reset options are accepted (the frameworks' API tests pass some) but none exists: warn that they are ignored."""
    if options:
        warnings.warn(
            f"reset options {sorted(options)} are ignored: every option is fixed when the environment is made",
            UserWarning,
            stacklevel=3,
        )


def info_dicts(info: dict[str, np.ndarray], n: int) -> list[dict[str, float]]:
    """One dict per network (``n`` of them), the same keys for every network (NaN where a value does not apply)."""
    keys = list(info)
    if not keys:
        return [{} for _ in range(n)]
    columns = [np.asarray(info[k], dtype=np.float64).tolist() for k in keys]
    return [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]


def render(game: Game, state: GameState | None, mode: str | None, b: int = 0) -> np.ndarray | None:
    """``rgb_array``: the frame of network ``b``; ``human``: shown through matplotlib when a display exists."""
    if mode is None or state is None:
        return None
    from redgraf_env.plotting import render_game, show_frame

    frame = render_game(game, state, b)
    if mode == "human":
        show_frame(frame)
        return None
    return frame


def agent_names(game: Game) -> list[str]:
    """``byzantine_<node>`` for a fixed instance, ``byzantine_<k>`` (k-th Byzantine node) with fresh instances."""
    if game.fixed is None:
        return [f"byzantine_{k}" for k in range(game.n_agents)]
    return [f"byzantine_{int(v)}" for v in game.fixed.agent_nodes[0]]
