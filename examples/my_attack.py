"""Your own attack, ranked against the catalogue on a filter of the paper.

The attack here pushes every receiver to the edge of what CWTM keeps, all in one direction per network (the side of
x* the regular states' mean lies on, per coordinate): each Byzantine message is the receiver's (F+1)-th largest
honest value on that side, so a trim of F keeps it. Registered by name, it joins "all" everywhere (``redgraf --plugin examples/my_attack.py attack
--algorithm cwtm --attack all`` ranks it among the others).

Run: ``python examples/my_attack.py``.
"""

from __future__ import annotations

import numpy as np

import redgraf_env
from redgraf_env.agents import Attack, View


@redgraf_env.register_attack
class KeptEdge(Attack):
    """Per receiver and coordinate: its (F+1)-th most extreme honest in-value on the network's side of x*."""

    name = "kept_edge"

    def target(self, sim, view: View, channel: str, rng: np.random.Generator) -> np.ndarray:
        net = sim.net
        mean = (view.values * net.regular[..., None]).sum(1) / net.regular.sum(1)[:, None]  # (B, d)
        side = np.where(mean >= view.x_star, 1.0, -1.0)[:, None, :, None]  # (B, 1, d, 1): one side per network
        honest = np.where(view.honest[:, :, None, :], side * view.X, -np.inf)  # (B, N, d, M), the side made "up"
        f = int(net.scenarios[0].F)
        edge = np.sort(honest, axis=-1)[..., -(f + 1)]  # what a trim of the F largest keeps on top
        return np.where(np.isfinite(edge), side[..., 0] * edge, 0.0)


def main(episodes: int = 4, steps: int = 100) -> dict[str, float]:
    from redgraf_env.agents import ATTACKS

    scenario = redgraf_env.make_scenario("paper", seed=44)
    scores = {}
    for name in [*ATTACKS, KeptEdge.name]:
        ev = redgraf_env.evaluate(scenario, "cwtm", redgraf_env.make_attack(name), episodes, steps, seed=0)
        scores[name] = ev.mean("max_dist")
    for rank, (name, value) in enumerate(sorted(scores.items(), key=lambda kv: -kv[1]), 1):
        print(f"{rank:>2} {name:>12}  steady max_i ||x_i - x*|| = {value:.4f}")
    return scores


if __name__ == "__main__":
    main()
