"""The attack interface: ``attack(sim, state, rng) -> Messages``, or a ``target`` per channel."""

from __future__ import annotations

import numpy as np

from redgraf_env.agents.view import View, to_slots
from redgraf_env.simulator import Messages, Simulator, State


class Attack:
    """Base class. Subclasses implement ``target(sim, view, channel, rng)`` -> (B, N, d) or (B, N, K, d) messages,
    or override ``__call__``. ``reset`` is called at the start of every episode."""

    name = "attack"

    def reset(self, sim: Simulator, state: State, rng: np.random.Generator) -> None:
        """Start of an episode (stateful attacks reset here)."""

    def target(self, sim: Simulator, view: View, channel: str, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator) -> Messages:
        def channel(values: np.ndarray, name: str) -> np.ndarray:
            out = self.target(sim, View.of(sim, values), name, rng)
            return to_slots(sim, out) if out.ndim == 3 else out

        return Messages(channel(state.x, "x"), channel(state.y, "y") if sim.has_y else None)
