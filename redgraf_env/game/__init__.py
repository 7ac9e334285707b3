"""The attack game: Byzantine nodes as learnable agents, as a pure batched core that every view wraps.

## Description
A REDGRAF network runs ``algorithm`` (CWTM, SDFD, SDMMFD, RVO, or DGD as the unfiltered control) on an instance; its
Byzantine nodes are the agents. Every step each agent chooses the message it sends to each of its regular
out-neighbours (the x channel, and the y channel for SDFD/SDMMFD); the regular nodes filter, average and take a gradient
step (``Simulator.step``, Steps II-IV of Algorithmic Framework 1). The threat model is the paper's: omniscient
Byzantine agents that may tell every receiver something different. B networks advance together.

The core is functional, like gymnax: ``make_game(options, n_envs)`` builds the immutable ``Game`` (options, shapes,
the default instance); ``reset(game, rng)`` returns a ``GameState``; ``step(game, state, actions, rng)`` returns
``(state, reward, truncated, info)``; ``observe(game, state, joint)`` the observations; ``decode(game, inst, sim_state,
actions)`` the action codec. No function keeps hidden state (``step`` decodes into a scratch inbox of the ``Instances``
that nothing returned refers to): randomness comes only from the ``rng`` passed in. The
PettingZoo, Gymnasium and SB3 views (``redgraf_env.views``) only translate spaces, seeds and infos.

## Action Space
Per agent a flat ``Box(-1, 1, (rows * d_msg,), float32)``, which reads as ``rows`` rows of ``d_msg`` numbers
(``structured_actions`` / ``flat_actions`` convert): d_msg = d (x channel) or 2d (x then y). With ``per_receiver``
(off by default) one row per regular out-neighbour in increasing node order (rows = the most regular out-neighbours
of any agent, padding rows ignored); without, a single row that every receiver gets (rows = 1). How a row becomes a
message for receiver r, per coordinate, with S_r = r's regular in-neighbours plus r and mid_r, range_r their midpoint
and range:

| ``action_mode`` | message |
|---|---|
| ``oriented`` (default) | mid_r + (scale / 2) a s range_r, s = sign(mid_r - x*): +1 pushes away from x* |
| ``box`` | mid_r + (scale / 2) a range_r: uniform actions with scale 1.2 are exactly the paper's random attack |
| ``quantile`` | the (a+1)/2 quantile of S_r's values counted from the side of x* (+1: the value farthest out) |
| ``rank`` | as ``quantile``, at the nearest rank: one of S_r's values, so an attack that repeats an order statistic (``stealth`` on CWTM) is a row per receiver that small errors do not move |
| ``absolute`` | x* + radius r* a |
| ``residual`` | m_r + (scale / 2) a' s range_r, m_r what ``base_attack`` (``RESIDUAL_BASES``, ``FOUND_BASES`` and ``LESSON_BASES`` with their ``base_params`` (``redgraf_env.agents.registry``), or ``best_formula`` / ``best_known``: the strongest of them, or of every attack we know, per instance) sends r, a' = a outside a dead zone |a| <= ``DEAD_ZONE`` (rescaled), 0 inside: a = 0 is that attack |

Actions are clipped to [-1, 1]; a non-finite action or a wrong shape raises ``ValueError`` naming the agent.

## Observation Space
A float32 vector, clipped to +-``OBS_LIMIT``; per agent:

| slice | content | bounds |
|---|---|---|
| R d | (x_i - x*) / r* for the regular nodes i in increasing order | +-OBS_LIMIT |
| R d | (y_i - x*) / r* (SDFD/SDMMFD only) | +-OBS_LIMIT |
| R | the agent's regular out-neighbours (1) among the regular nodes | [0, 1] |
| 1 | t / horizon | [0, 1] |
| R | ``observation="local"`` only: the states the agent's receivers see (they read 0 elsewhere) | [0, 1] |

r* is the radius of the minimum enclosing ball of the regular local minimisers. The joint observation (one policy for
every agent) has the states once, then every agent's out-neighbour mask, the time, and the union of the visibility
masks.

## Rewards
Shared by all agents, of the next state: ``mean`` (default) mean_i ||x_i - x*|| / r*, ``max`` max_i of the same,
``max_xc`` max_i ||x_i - x_c|| / r* (the bound's own quantity, x_c as ``Simulator.contraction_centre``), ``centroid``
||xbar - x*|| / r*, ``gap`` f(xbar) - f*; ``delta=True`` rewards the change of that quantity instead (an episode's
return with discount 1 is then its last state's quantity less its first's).

## Starting State
x_i[0] ~ U(init_low, init_high)^d (U(-20, 20)^2 on ``paper``), y_i[0] = x_i*, then ``warm_start`` steps of the paper's
random attack, so that the agents act on the steady state the R* bound is about.

## Episode End
Termination: none. Truncation: after ``horizon`` agent steps.

## Instance
By default the ``paper`` scenario drawn from ``instance_seed`` = 44, the instance of every figure in the README; an
instance file (``instance``, see ``redgraf_env.instance``) or a fresh instance per episode (``fresh_instances``) instead.
With ``fresh_instances``, ``instance_seeds = (lo, hi)`` draws their seeds from [lo, hi) only (train on one range,
evaluate on another). A seed (``reset(game, rng)``) changes x[0], the warm start, the averaging weights and, with
``fresh_instances``, the
instances; never the fixed instance. The robustness the theory assumes is checked once, on the fixed instance (or the
first of a fresh batch), as ``robustness_check`` says.

## Infos
Per network, computed once per step from the same pass as the reward, only the keys in ``infos``:
``dist`` ||xbar - x*||, ``gap`` f(xbar) - f*, ``max_dist`` max_i ||x_i - x*||, ``max_dist_xc`` max_i ||x_i - x_c||,
``ratio_R`` max_dist_xc / R* (R* with x_c estimated from the state, as ``redgraf_env.evaluation``; left out where R*
does not apply to the fixed instance, NaN where it does not apply to a fresh one), ``diameter`` max_ij ||x_i - x_j|| (O(N^2): off by default), ``rejected`` and ``clipped``
(hostile messages discarded / clipped).
"""

from __future__ import annotations

from redgraf_env.game.codec import check_actions, decode, flat_actions, quantile_actions, structured_actions
from redgraf_env.game.core import step, step_messages
from redgraf_env.game.instances import Instances, bind, scenario_of
from redgraf_env.game.observation import observe
from redgraf_env.game.options import (
    ACTION_MODES,
    DEAD_ZONE,
    DEFAULT_INFOS,
    INFO_KEYS,
    MAX_ENV_ELEMENTS,
    OBS_LIMIT,
    OBSERVATIONS,
    REWARDS,
    WEIGHTS,
    BaseAttack,
    EnvOptions,
    resolve_options,
)
from redgraf_env.game.state import Game, GameState, bound_game, fresh_scenario, make_game, reset, validation_scenarios

__all__ = [
    "ACTION_MODES",
    "DEAD_ZONE",
    "DEFAULT_INFOS",
    "INFO_KEYS",
    "MAX_ENV_ELEMENTS",
    "OBSERVATIONS",
    "OBS_LIMIT",
    "REWARDS",
    "WEIGHTS",
    "BaseAttack",
    "EnvOptions",
    "Game",
    "GameState",
    "Instances",
    "bind",
    "bound_game",
    "check_actions",
    "decode",
    "flat_actions",
    "fresh_scenario",
    "make_game",
    "observe",
    "quantile_actions",
    "reset",
    "resolve_options",
    "scenario_of",
    "step",
    "step_messages",
    "structured_actions",
    "validation_scenarios",
]
