import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import redgraf_env
from redgraf_env.envs import AttackGame, EnvOptions, JointAttackEnv
from redgraf_env.simulator import MESSAGE_LIMIT, Messages, honest_spread, random_messages

FAST = dict(horizon=12, warm_start=5)


@pytest.mark.parametrize("algorithm", ["cwtm", "sdmmfd"])
def test_pettingzoo_parallel_api(algorithm):
    env = redgraf_env.parallel_env(algorithm, **FAST)
    parallel_api_test(env, num_cycles=30)


def test_pettingzoo_registry():
    import pettingzoo

    env = pettingzoo.make("parallel", "redgraf_env/REDGRAF-v0", algorithm="sdfd", **FAST)
    assert env.metadata["name"] == "redgraf_v0" and len(env.possible_agents) == 2


def test_pettingzoo_render_test():
    from pettingzoo.test import render_test
    from pettingzoo.utils.conversions import parallel_to_aec

    from redgraf_env.envs import ParallelAttackEnv

    render_test(
        lambda render_mode=None: parallel_to_aec(ParallelAttackEnv(render_mode=render_mode, horizon=3, warm_start=0))
    )


def test_pettingzoo_episode_determinism():
    def episode(seed):
        env = redgraf_env.parallel_env("sdmmfd", **FAST)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        while env.agents:
            obs, rew, *_ = env.step({a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents})
            out.append((obs, rew))
        return out

    a, b = episode(3), episode(3)
    assert len(a) == FAST["horizon"] + 1
    assert repr(a) == repr(b)
    assert repr(a) != repr(episode(4))


def test_pettingzoo_render_rgb_array():
    env = redgraf_env.parallel_env("sdfd", render_mode="rgb_array", **FAST)
    env.reset(seed=0)
    env.step({a: env.action_space(a).sample() for a in env.agents})
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_gymnasium_make_and_checkers():
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gymnasium.make("redgraf_env/REDGRAF-v0", algorithm="cwtm", scenario="paper", **FAST)
    gym_check(env.unwrapped)
    sb3_check(JointAttackEnv(algorithm="sdmmfd", **FAST))


def test_vec_env_truncation_autoreset_and_terminal_observation():
    venv = redgraf_env.make_vec_env(4, "cwtm", mode="joint", seed=3, **FAST)
    obs = venv.reset()
    assert obs.shape == (4, *venv.observation_space.shape)
    for t in range(FAST["horizon"]):
        obs, _, done, infos = venv.step(np.stack([venv.action_space.sample() for _ in range(4)]))
        assert done.all() == (t == FAST["horizon"] - 1)
    assert all(i["TimeLimit.truncated"] for i in infos)
    assert all(i["terminal_observation"][-1] == pytest.approx(1.0) for i in infos)  # time fraction at the end
    assert obs[:, -1] == pytest.approx(0.0)  # auto-reset: a new episode starts
    assert venv.get_attr("n_agents") == [2] * 4 and len(venv.env_method("obs_size", True)) == 4


def test_vec_env_shared_mode_has_one_env_per_agent():
    venv = redgraf_env.make_vec_env(3, "sdfd", mode="shared", seed=0, **FAST)
    obs = venv.reset()
    assert venv.num_envs == 3 * 2 and obs.shape[0] == 6
    _, rew, _, _ = venv.step(np.zeros((6, *venv.action_space.shape)))
    assert rew[0] == rew[1] and rew.shape == (6,)


def run_episode(seed):
    venv = redgraf_env.make_vec_env(2, "sdmmfd", seed=seed, **FAST)
    venv.reset()
    rng = np.random.default_rng(0)
    trace = []
    for _ in range(FAST["horizon"] * 2):
        obs, rew, _, _ = venv.step(rng.uniform(-1, 1, (2, *venv.action_space.shape)))
        trace.append((obs.copy(), rew.copy()))
    return trace


def test_full_episode_determinism():
    a, b, c = run_episode(5), run_episode(5), run_episode(6)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-1][0], c[-1][0])


@pytest.mark.parametrize("algorithm", ["cwtm", "sdmmfd"])
def test_box_mode_with_uniform_actions_is_the_paper_attack(algorithm):
    game = AttackGame(2, EnvOptions(algorithm=algorithm, **FAST), seed=1)
    game.reset()
    paper = random_messages(game.sim, game.state, np.random.default_rng(7))
    # invert the paper's draw into actions: a = 2u - 1 with msg = mid + 1.2 (u - 1/2) range
    b, ag, r, recv, slot = game._edges
    actions = np.zeros((2, game.n_agents, game.max_receivers, game.d_msg))
    channels = [(game.state.x, paper.x)] + ([(game.state.y, paper.y)] if game.sim.has_y else [])
    for c, (values, msgs) in enumerate(channels):
        mid, spread = honest_spread(game.sim.net, values)
        u = (msgs[b, recv, slot] - mid[b, recv]) / (1.2 * spread[b, recv]) + 0.5
        actions[b, ag, r, c * game.d : (c + 1) * game.d] = 2 * u - 1
    ours = game.messages(actions)
    mask = game.sim.net.byzantine_slot[:, :, 1:]
    assert np.allclose(ours.x[mask], paper.x[mask])
    if game.sim.has_y:
        assert np.allclose(ours.y[mask], paper.y[mask])


def test_bad_actions_name_the_agent():
    env = redgraf_env.parallel_env("cwtm", **FAST)
    env.reset(seed=0)
    acts = {a: env.action_space(a).sample() for a in env.agents}
    acts[env.agents[1]] = acts[env.agents[1]] * np.nan
    with pytest.raises(ValueError, match=env.agents[1]):
        env.step(acts)
    acts[env.agents[1]] = np.zeros(3)
    with pytest.raises(ValueError, match="shape"):
        env.step(acts)


def test_fuzzed_raw_messages_keep_states_finite():
    env = redgraf_env.parallel_env("sdmmfd", **FAST)
    env.reset(seed=0)
    net = env.game.sim.net
    rng = np.random.default_rng(0)
    pool = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, MESSAGE_LIMIT, 0.0, 3.0])
    for _ in range(10):
        shape = (1, net.n, net.max_in_degree, net.d)
        m = Messages(rng.choice(pool, size=shape), rng.choice(pool, size=shape))
        _, _, _, _, infos = env.raw_messages(m)
        assert np.isfinite(env.game.state.x[0, net.regular[0]]).all()
    assert next(iter(infos.values()))["rejected"] > 0


def test_fresh_instances_change_the_network():
    game = AttackGame(2, EnvOptions(fresh_instances=True, **FAST), seed=0)
    game.reset()
    first = [s.functions.Q.copy() for s in game.scenarios]
    game.reset()
    assert not np.array_equal(first[0], game.scenarios[0].functions.Q)
    assert game.observations(True).shape == (2, game.obs_size(True))


@pytest.mark.parametrize("mode", ["joint", "shared"])
def test_ppo_runs_on_the_vec_env(mode):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)
    venv = VecNormalize(VecMonitor(redgraf_env.make_vec_env(8, "cwtm", mode=mode, seed=0, **FAST)))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, verbose=0)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048


def test_ppo_runs_on_the_gymnasium_view():
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", JointAttackEnv(algorithm="cwtm", **FAST), n_steps=256, batch_size=64, n_epochs=1, seed=0)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048


def test_local_observation_hides_what_receivers_do_not_see():
    ring = {"n": 20, "graph": "circulant", "graph_r": 3}  # sparse: two hops do not reach everyone
    game = AttackGame(1, EnvOptions(algorithm="cwtm", observation="local", scenario_options=ring, **FAST))
    game.reset()
    obs = game.observations(joint=False)[0]
    assert obs.shape == (game.n_agents, game.obs_size(False))
    r, d = game.n_regular, game.d
    seen = obs[:, -r:].astype(bool)
    assert np.array_equal(seen, game.visible[0]) and not seen.all()
    states = obs[:, : r * d].reshape(game.n_agents, r, d)
    assert (states[~seen] == 0).all() and (np.abs(states[seen]) > 0).any()
    assert game.observations(joint=True).shape == (1, game.obs_size(True))
    parallel_api_test(
        redgraf_env.parallel_env("sdfd", observation="local", scenario_options=ring, **FAST), num_cycles=15
    )


def test_quantile_actions_reach_the_honest_extremes():
    """a = +1 sends, per coordinate, the honest value farthest from x* on the receiver's side; a = -1 the nearest."""
    game = AttackGame(1, EnvOptions(algorithm="cwtm", action_mode="quantile", warm_start=0), seed=0)
    game.reset()
    net = game.sim.net
    X = net.receive(np.where(net.regular[..., None], game.state.x, 0.0))
    honest = net.honest_slot[..., None, :]
    hi, lo = np.where(honest, X, -np.inf).max(-1), np.where(honest, X, np.inf).min(-1)
    b, _, _, recv, slot = game._edges
    for sign in (1.0, -1.0):
        msgs = game.messages(np.full((1, game.n_agents, game.max_receivers, game.d_msg), sign)).x
        sent = msgs[b, recv, slot]
        mid = 0.5 * (hi + lo)[b, recv]
        away = np.where(mid >= net.x_star[b], hi[b, recv], lo[b, recv])
        toward = np.where(mid >= net.x_star[b], lo[b, recv], hi[b, recv])
        assert np.allclose(sent, away if sign > 0 else toward)
