"""The pure batched step: actions (or raw messages) in, (state, reward, truncated, info) out."""

from __future__ import annotations

import numpy as np

from redgraf_env.game.codec import check_actions, decode, structured_actions
from redgraf_env.game.measures import Measures
from redgraf_env.game.state import Game, GameState
from redgraf_env.simulator import (
    Messages,
)


def step(
    game: Game, state: GameState, actions: np.ndarray, rng: np.random.Generator
) -> tuple[GameState, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Advance every network with (B, A, action_size) agent actions: (state, reward, truncated, info).

    The messages are decoded into the scratch ``state.inst.inbox`` (nothing returned refers to it), so two threads
    must not step states of one ``Instances`` at once."""
    actions = structured_actions(game, check_actions(game, actions))
    return step_messages(game, state, decode(game, state.inst, state.sim, actions, out=state.inst.inbox), rng)


def step_messages(
    game: Game, state: GameState, messages: Messages, rng: np.random.Generator
) -> tuple[GameState, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Advance every network with raw per-slot messages (anything, NaN and inf included, reaches the filters)."""
    nxt, sim_info = state.inst.sim.step(state.sim, messages, rng)
    m = Measures(game.options, state.inst, nxt)
    quantity = m.reward_quantity()
    reward = quantity - state.last if game.options.delta else quantity
    info = {k: sim_info[k] if k in ("rejected", "clipped") else m.metric(k) for k in game.infos}
    t = state.t + 1
    net = state.inst.sim.net
    sent = np.take(np.asarray(messages.x).reshape(-1, net.d), net.byzantine_slot_index, axis=0)  # 9x faster than []
    return GameState(state.inst, nxt, t, quantity, sent), reward, t >= game.options.horizon, info
