"""A CleanRL-style PPO (continuous actions, one file) on the Gymnasium vector view of the attack game, unchanged:
``gymnasium.make_vec`` with the id's vector entry point, a flat Box action space, the standard vector wrappers.

    .venv/bin/python scripts/cleanrl_ppo.py [--total-timesteps 200000] [--num-envs 16] [--algorithm cwtm]

Gymnasium's default autoreset (NEXT_STEP): the step after an episode ends is a reset whose action is ignored, so
those transitions are masked out of the loss. Prints the mean episodic return (the game's default reward: mean_i ||x_i - x*|| / r* per step, summed over the
100-step episode) per iteration, and at the end that of the random policy on the same envs.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions import Normal

import redgraf_env  # noqa: F401  (registers redgraf_env/REDGRAF-v1)


def make_envs(num_envs: int, algorithm: str, seed: int):
    envs = gym.make_vec(
        "redgraf_env/REDGRAF-v1",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        algorithm=algorithm,
    )
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    envs = gym.wrappers.vector.ClipAction(envs)
    envs = gym.wrappers.vector.NormalizeObservation(envs)
    envs = gym.wrappers.vector.NormalizeReward(envs, gamma=0.99)
    envs.reset(seed=seed)
    return envs


def layer(n_in: int, n_out: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, n_obs: int, n_act: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0))
        self.actor_mean = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, n_act, 0.01))
        self.actor_logstd = nn.Parameter(torch.full((1, n_act), -0.5))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None):
        mean = self.actor_mean(x)
        dist = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(1), dist.entropy().sum(1), self.critic(x)


def train(
    total_timesteps: int = 200_000,
    num_envs: int = 16,
    num_steps: int = 64,
    algorithm: str = "cwtm",
    seed: int = 0,
    learning_rate: float = 3e-4,
    gamma: float = 0.99,
    gae_lambda: float = 0.95,
    epochs: int = 4,
    minibatches: int = 4,
    clip: float = 0.2,
    verbose: bool = True,
) -> dict:
    """Train; returns {"returns": [(step, mean episodic return), ...], "random_return": float}."""
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    envs = make_envs(num_envs, algorithm, seed)
    n_obs, n_act = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    assert isinstance(envs.single_action_space, gym.spaces.Box) and len(envs.single_action_space.shape) == 1
    agent = Agent(n_obs, n_act)
    opt = torch.optim.Adam(agent.parameters(), lr=learning_rate, eps=1e-5)
    obs_buf = torch.zeros((num_steps, num_envs, n_obs))
    act_buf = torch.zeros((num_steps, num_envs, n_act))
    logp_buf, rew_buf, done_buf, val_buf = (torch.zeros((num_steps, num_envs)) for _ in range(4))
    next_obs = torch.tensor(envs.reset(seed=seed)[0], dtype=torch.float32)
    next_done = torch.zeros(num_envs)
    history, step, start = [], 0, time.time()
    batch = num_envs * num_steps
    for _ in range(total_timesteps // batch):
        finished = []
        for t in range(num_steps):
            step += num_envs
            obs_buf[t], done_buf[t] = next_obs, next_done
            with torch.no_grad():
                action, logp, _, value = agent.act(next_obs)
            val_buf[t], act_buf[t], logp_buf[t] = value.flatten(), action, logp
            obs, reward, terminated, truncated, info = envs.step(action.numpy())
            rew_buf[t] = torch.tensor(reward, dtype=torch.float32)
            next_obs = torch.tensor(obs, dtype=torch.float32)
            next_done = torch.tensor(np.logical_or(terminated, truncated), dtype=torch.float32)
            if "episode" in info:
                finished += list(info["episode"]["r"][info["_episode"]])
        with torch.no_grad():  # generalised advantage estimation
            next_value = agent.value(next_obs).flatten()
            adv, last = torch.zeros_like(rew_buf), 0.0
            for t in reversed(range(num_steps)):
                not_done = 1.0 - (next_done if t == num_steps - 1 else done_buf[t + 1])
                nxt = next_value if t == num_steps - 1 else val_buf[t + 1]
                delta = rew_buf[t] + gamma * nxt * not_done - val_buf[t]
                adv[t] = last = delta + gamma * gae_lambda * not_done * last
            ret = adv + val_buf
        b_obs, b_act = obs_buf.reshape(batch, n_obs), act_buf.reshape(batch, n_act)
        b_logp, b_adv, b_ret = logp_buf.reshape(-1), adv.reshape(-1), ret.reshape(-1)
        valid = np.flatnonzero(done_buf.reshape(-1).numpy() == 0)  # not the autoreset steps
        for _ in range(epochs):
            for mb in np.array_split(np.random.default_rng(step).permutation(valid), minibatches):
                _, logp, _entropy, value = agent.act(b_obs[mb], b_act[mb])
                ratio = (logp - b_logp[mb]).exp()
                a = (b_adv[mb] - b_adv[mb].mean()) / (b_adv[mb].std() + 1e-8)
                policy_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - clip, 1 + clip)).mean()
                loss = policy_loss + 0.5 * ((value.flatten() - b_ret[mb]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                opt.step()
        if finished:
            history.append((step, float(np.mean(finished))))
            if verbose:
                print(f"step {step:>7,}  mean episodic return {history[-1][1]:.3f}  ({time.time() - start:.0f} s)")
    random_envs = make_envs(num_envs, algorithm, seed + 1)
    rng, done_returns = np.random.default_rng(seed), []
    while len(done_returns) < num_envs:
        _, _, _, _, info = random_envs.step(rng.uniform(-1, 1, (num_envs, n_act)))
        if "episode" in info:
            done_returns += list(info["episode"]["r"][info["_episode"]])
    result = {"returns": history, "random_return": float(np.mean(done_returns))}
    if verbose:
        print(f"random policy: mean episodic return {result['random_return']:.3f}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--total-timesteps", type=int, default=200_000)
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--algorithm", default="cwtm")
    parser.add_argument("--seed", type=int, default=0)
    a = parser.parse_args()
    train(a.total_timesteps, a.num_envs, algorithm=a.algorithm, seed=a.seed)
