"""Check that RLlib's and TorchRL's PettingZoo wrappers accept the PettingZoo view and step it.

Neither library is a dependency (``ray[rllib]`` pins its own gymnasium), so this runs in a separate environment:

    python3 -m venv /tmp/interop && /tmp/interop/bin/pip install torch==2.13.0 "ray[rllib]" torchrl tensordict
    /tmp/interop/bin/pip install -e . && /tmp/interop/bin/python scripts/check_interop.py
"""

from __future__ import annotations

import numpy as np

import redgraf_env


def rllib() -> str:
    import ray
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    env = ParallelPettingZooEnv(redgraf_env.parallel_env("sdmmfd", horizon=5, warm_start=2))
    obs, _ = env.reset(seed=0)
    assert set(obs) == set(env.get_agent_ids()) and len(obs) == 2
    for t in range(5):
        actions = {a: env.action_space[a].sample() for a in obs}
        obs, _rewards, terminateds, truncateds, _infos = env.step(actions)
        assert truncateds["__all__"] == (t == 4) and not terminateds["__all__"]
    return f"ray {ray.__version__}: ParallelPettingZooEnv reset and stepped 5 steps, truncated at the horizon"


def torchrl() -> str:
    import torchrl as trl
    from torchrl.envs import PettingZooWrapper

    env = PettingZooWrapper(env=redgraf_env.parallel_env("cwtm", horizon=5, warm_start=2), return_state=True)
    rollout = env.rollout(5)
    reward = rollout.get(("next", "byzantine", "reward"))
    assert reward.shape[:2] == (5, 2) and np.isfinite(reward.numpy()).all()
    return f"torchrl {trl.__version__}: PettingZooWrapper rollout of 5 steps, reward {tuple(reward.shape)}"


if __name__ == "__main__":
    for check in (rllib, torchrl):
        print(check())
