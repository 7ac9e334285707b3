"""Your own filter, evaluated against every attack of the catalogue and against an attacker trained on it.

The filter here is the trimmed midrange: per coordinate, drop the F highest and F lowest received values
(``cw_mm_filt``, the paper's operation) and take the midpoint of what is left. It is a composition of the paper's
operations, registered by name; after that every part of redgraf-env takes it by name: the simulator, the
evaluation, the environments, the commands (``redgraf --plugin examples/my_filter.py attack --algorithm midrange``).

Run: ``python examples/my_filter.py [--timesteps 4096]``.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

import redgraf_env
from redgraf_env.algorithms import Algorithm, Filtered
from redgraf_env.filters import cw_mm_filt


def midrange_filt(X, Y, V, f, w):
    """x~_i = per coordinate the midpoint of cw_mm_filt(N_i^in ∪ {v_i}, X_i, F) (no averaging weights)."""
    keep = cw_mm_filt(V, X, f)
    low = np.where(keep, X, np.inf).min(-1)
    high = np.where(keep, X, -np.inf).max(-1)
    return Filtered((low + high) / 2)


MIDRANGE = redgraf_env.register_filter(
    Algorithm(
        name="midrange",
        filt=midrange_filt,
        has_y=False,
        min_in_degree=lambda d, f: 2 * f + 1,
        in_degree_condition="the trimmed midrange needs more than 2F = {two_f} in-neighbours",
    ),
    exist_ok=True,
)
"""No ``gamma`` / ``centre``: the paper's theorem does not cover it, so the theory reports no R* for it."""


def main(timesteps: int = 4096, episodes: int = 4, steps: int = 100) -> dict[str, float]:
    from stable_baselines3 import PPO

    from redgraf_env.agents import ATTACKS
    from redgraf_env.agents.policy import PolicyAttack

    torch.set_num_threads(1)
    scenario = redgraf_env.make_scenario("paper", seed=44)
    theory = redgraf_env.analyse(scenario, "midrange")
    print(f"R* of midrange: {theory.R_star} ({theory.reduction_reason})")
    scores = {}
    for name in ATTACKS:  # every hand-made attack, on the same start and weights (common random numbers)
        ev = redgraf_env.evaluate(scenario, "midrange", redgraf_env.make_attack(name), episodes, steps, seed=0)
        scores[name] = ev.mean("max_dist")
    venv = redgraf_env.make_vec_env(16, "midrange", mode="shared", seed=0)  # one batch of 16 networks
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=256, seed=0, verbose=0).learn(timesteps)
    learned = PolicyAttack(model, venv.options, mode="shared")
    scores["learned"] = redgraf_env.evaluate(scenario, "midrange", learned, episodes, steps, seed=0).mean("max_dist")
    for name, value in sorted(scores.items(), key=lambda kv: -kv[1]):
        print(f"{name:>12}  steady max_i ||x_i - x*|| = {value:.4f}")
    return scores


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=4096)
    main(parser.parse_args().timesteps)
