"""A client from the package index trains on a task unchanged: skrl's PPO on the Gymnasium vector view."""

from __future__ import annotations

import gymnasium
import pytest
import torch

import redgraf_env  # noqa: F401  (registers the ids)

pytestmark = pytest.mark.slow


def test_skrl_ppo_raises_its_return_on_a_v2_task():
    """skrl 2's PPO (its model instantiators, memory, agent and sequential trainer, nothing of ours) on
    ``redgraf_env/CWTM-paper-v2`` through ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` and
    skrl's Gymnasium wrapper: 3,000 vector steps (48,000 env steps) raise the deterministic policy's 100-step episode
    return by more than 10% (measured: 1.14 to 1.40)."""
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.envs.wrappers.torch import wrap_env
    from skrl.memories.torch import RandomMemory
    from skrl.trainers.torch import SequentialTrainer
    from skrl.utils import set_seed
    from skrl.utils.model_instantiators.torch import deterministic_model, gaussian_model

    torch.set_num_threads(1)
    set_seed(0)
    venv = gymnasium.make_vec("redgraf_env/CWTM-paper-v2", num_envs=16, vectorization_mode="vector_entry_point")
    env = wrap_env(venv, wrapper="gymnasium", verbose=False)
    net = [{"name": "net", "input": "OBSERVATIONS", "layers": [64, 64], "activations": "tanh"}]
    spaces = {"observation_space": env.observation_space, "action_space": env.action_space, "device": "cpu"}
    models = {
        "policy": gaussian_model(**spaces, network=net, output="ACTIONS", initial_log_std=-1.0),
        "value": deterministic_model(**spaces, network=net, output="ONE"),
    }
    cfg = PPO_CFG(rollouts=128, learning_epochs=5, mini_batches=8, learning_rate=3e-4, gae_lambda=0.9)
    memory = RandomMemory(memory_size=128, num_envs=env.num_envs, device="cpu")
    agent = PPO(models=models, memory=memory, cfg=cfg, **spaces)

    def episode_return() -> float:
        obs, _ = env.reset()
        total = torch.zeros(env.num_envs)
        for _ in range(100):
            with torch.no_grad():
                action = models["policy"].act({"observations": obs}, role="policy")[-1]["mean_actions"]
            obs, reward, *_ = env.step(action)
            total += reward.reshape(-1)
        return float(total.mean())

    before = episode_return()
    SequentialTrainer(
        env=env,
        agents=agent,
        cfg={"timesteps": 3000, "headless": True, "disable_progressbar": True, "close_environment_at_exit": False},
    ).train()
    assert episode_return() > 1.1 * before
