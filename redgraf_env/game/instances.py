"""The networks a batch plays on, and the agent -> receiver -> slot maps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redgraf_env.errors import ConfigurationError
from redgraf_env.game.options import EnvOptions
from redgraf_env.instance import resolve_scenario
from redgraf_env.scenario import Scenario
from redgraf_env.simulator import (
    Simulator,
)
from redgraf_env.theory import radius_factor


@dataclass(frozen=True, eq=False)
class Instances:
    """The B networks being played, with the maps from an agent's action rows to the receivers' inbox slots."""

    sim: Simulator
    agent_nodes: np.ndarray  # (B, A) the Byzantine node of each agent
    regular_nodes: np.ndarray  # (B, R)
    receivers: np.ndarray  # (B, A, rows_max) regular out-neighbours, increasing, padded
    edges: tuple[np.ndarray, ...]  # (b, agent, row, receiver, slot) of every real Byzantine -> regular edge
    out_mask: np.ndarray  # (B, A, R) the agent's out-neighbours among the regular nodes
    visible: np.ndarray  # (B, A, R) regular nodes whose states the agent's receivers see
    r_star: np.ndarray  # (B,) radius of the minimum enclosing ball of the regular x_i*
    radius_factor: np.ndarray  # (B,) R* / r_c (NaN where R* does not apply)
    inbox: tuple[np.ndarray, ...]  # step's scratch (B, N, K, d) per channel: only the edges' slots are ever written

    @property
    def scenarios(self) -> tuple[Scenario, ...]:
        return self.sim.net.scenarios


def bind(sim: Simulator, max_receivers: int) -> Instances:
    """The maps for the networks of ``sim`` (receiver rows padded to ``max_receivers``)."""
    net, scenarios = sim.net, sim.net.scenarios
    B = net.batch
    agent_nodes = np.stack([np.flatnonzero(s.byzantine) for s in scenarios])
    regular_nodes = np.stack([np.flatnonzero(s.regular) for s in scenarios])
    adj = np.stack([s.graph.adjacency for s in scenarios])  # [b, i, j]: j -> i
    sends = np.take_along_axis(adj, agent_nodes[:, None, :], axis=2).transpose(0, 2, 1) & net.regular[:, None, :]
    if sends.sum(-1).max() > max_receivers:
        raise ConfigurationError(f"an agent has more than the game's {max_receivers} receiver rows")
    receivers = np.argsort(~sends, axis=-1, kind="stable")[..., :max_receivers]
    valid = np.take_along_axis(sends, receivers, axis=-1)
    nbr = np.take_along_axis(net.in_neighbours[:, :, 1:], receivers.reshape(B, -1)[..., None], axis=1)
    nbr = nbr.reshape(*receivers.shape, -1)  # (B, A, rows, K) senders of each receiver's slots
    real = net.slot_valid[:, :, 1:][np.arange(B)[:, None, None], receivers]
    slot = ((nbr == agent_nodes[:, :, None, None]) & real).argmax(-1)
    b, a, r = np.nonzero(valid)
    out_mask = np.take_along_axis(sends, regular_nodes[:, None, :], axis=2)
    adj_reg = np.take_along_axis(np.take_along_axis(adj, regular_nodes[:, :, None], 1), regular_nodes[:, None, :], 2)
    hears = (out_mask.astype(np.int64) @ adj_reg.astype(np.int64)) > 0
    alg = sim.algorithm
    return Instances(
        sim=sim,
        agent_nodes=agent_nodes,
        regular_nodes=regular_nodes,
        receivers=receivers,
        edges=(b, a, r, receivers[b, a, r], slot[b, a, r]),
        out_mask=out_mask,
        visible=out_mask | hears,
        r_star=np.array([s.r_star for s in scenarios]),
        radius_factor=np.array([radius_factor(s, alg, sim.alpha) for s in scenarios]),
        inbox=tuple(np.zeros((B, net.n, net.max_in_degree, net.d)) for _ in range(2 if sim.has_y else 1)),
    )


def scenario_of(options: EnvOptions, seed: int | None = None) -> Scenario:
    """The instance the options name (its robustness checked as ``options.robustness_check`` says): the instance file,
    or the named scenario with ``scenario_options`` drawn from ``seed`` (default ``instance_seed``)."""
    return resolve_scenario(
        options.scenario,
        options.instance_seed if seed is None else seed,
        options.instance,
        algorithm=options.algorithm,
        robustness_check=options.robustness_check,
        **options.scenario_options,
    )


def make_simulator(options: EnvOptions, scenarios: list[Scenario], pad: int | None) -> Simulator:
    return Simulator(scenarios, options.algorithm, weights=options.weights, pad_in_degree=pad)
