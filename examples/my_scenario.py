"""Your own scenario family: a recipe (``ScenarioSpec``) registered by name, then used by every part.

The family here is a ring of 24 nodes where each node hears its 5 nearest neighbours on each side (a circulant
graph), Byzantine nodes placed F-locally (F = 1), and ill-conditioned 1-D quadratics (kappa 20) at a step size of
0.5 / L~.
After ``register_scenario`` the name works everywhere a scenario is named: ``make_scenario``, the environments'
``scenario`` option, the commands (``redgraf --plugin examples/my_scenario.py graph --scenario ring24``).

Run: ``python examples/my_scenario.py``.
"""

from __future__ import annotations

import redgraf_env

RING = redgraf_env.register_scenario(
    redgraf_env.ScenarioSpec(
        name="ring24",
        n=24,
        d=1,
        graph="circulant",
        graph_r=5,
        F=1,
        functions="isotropic",
        kappa=20.0,
        alpha_fraction=0.5,
    ),
    exist_ok=True,
)


def main(episodes: int = 4, steps: int = 200) -> dict[str, float]:
    scenario = redgraf_env.make_scenario("ring24", seed=0)
    theory = redgraf_env.analyse(scenario, "cwtm")
    ev = redgraf_env.evaluate(scenario, "cwtm", redgraf_env.make_attack("stealth"), episodes, steps, seed=0)
    env = redgraf_env.parallel_env("cwtm", scenario="ring24")  # the PettingZoo view of the same family
    observations, _ = env.reset(seed=0)
    print(f"{scenario.n} nodes, {int(scenario.byzantine.sum())} Byzantine, agents {env.agents}")
    print(
        f"R* (a priori) = {theory.R_star_bound:.4g}; stealth: {ev.mean('max_dist'):.4g}, R* of its run {ev.mean('R_star'):.4g}"
    )
    return {"R_star": ev.mean("R_star"), "stealth": ev.mean("max_dist"), "agents": len(observations)}


if __name__ == "__main__":
    main()
