"""The attack game and its views: the frameworks' contracts, the conventions, and oracle tests of the codec, the
rewards, the infos and partial resets."""

from __future__ import annotations

import pickle

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import redgraf_env
from redgraf_env.agents.envs import make_base
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import r_star_per_episode
from redgraf_env.functions import average_value
from redgraf_env.game import (
    EnvOptions,
    GameState,
    decode,
    flat_actions,
    make_game,
    observe,
    reset,
    step,
    step_messages,
    structured_actions,
    validation_scenarios,
)
from redgraf_env.rollout import Rollout
from redgraf_env.simulator import MESSAGE_LIMIT, Messages, honest_spread, random_messages
from redgraf_env.theory import analyse
from redgraf_env.views.gymnasium_env import AttackVectorEnv, JointAttackEnv
from redgraf_env.views.pettingzoo_env import ParallelAttackEnv

FAST = dict(horizon=12, warm_start=5)
FILTERS = ["cwtm", "sdfd", "sdmmfd", "rvo", "dgd"]


def rng(seed=0):
    return np.random.default_rng(seed)


def started(n_envs=2, seed=1, **options):
    opts = EnvOptions(**{**FAST, **options})
    game = make_game(opts, n_envs, base=make_base(opts))
    return game, reset(game, rng(seed))


# --- the frameworks' own checkers, on every view and filter ---------------------------------------------------------


@pytest.mark.parametrize("algorithm", FILTERS)
def test_pettingzoo_api_and_seed_tests(algorithm):
    parallel_api_test(redgraf_env.parallel_env(algorithm, **FAST), num_cycles=15)
    parallel_seed_test(lambda: redgraf_env.parallel_env(algorithm, **FAST))


@pytest.mark.parametrize("algorithm", FILTERS)
def test_gymnasium_and_sb3_checkers(algorithm):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gymnasium.make("redgraf_env/REDGRAF-v1", algorithm=algorithm, **FAST)
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(JointAttackEnv(algorithm=algorithm, **FAST))


def test_registries_and_spaces():
    import pettingzoo

    pz = pettingzoo.make("parallel", "redgraf_env/REDGRAF-v1", algorithm="sdfd", **FAST)
    assert pz.metadata["name"] == "redgraf_v1" and len(pz.possible_agents) == 2
    for agent in pz.possible_agents:  # the same space object every call
        assert (
            pz.action_space(agent) is pz.action_space(agent)
            and pz.observation_space(agent) is pz.observation_spaces[agent]
        )
    env = gymnasium.make("redgraf_env/REDGRAF-v1")
    assert env.spec.max_episode_steps == 100 == EnvOptions().horizon
    # flat 1-D action spaces (CleanRL, gymnasium.vector): 2 agents x one row of d = 2 numbers for CWTM
    assert env.action_space.shape == (4,) and env.observation_space.shape == (38 * 2 + 2 * 38 + 1,)
    assert np.isfinite(env.observation_space.low).all() and np.isfinite(env.observation_space.high).all()
    assert redgraf_env.make_vec_env(2, "sdmmfd", mode="shared").action_space.shape == (4,)  # x and y channel


def test_every_view_defaults_to_the_readme_instance():
    from redgraf_env.scenario import make_scenario

    x_star = make_scenario("paper", seed=44).x_star
    views = [
        redgraf_env.parallel_env().game,
        gymnasium.make("redgraf_env/REDGRAF-v1").unwrapped.game,
        redgraf_env.make_vec_env(2).game,
        AttackVectorEnv(2).game,
    ]
    for game in views:
        np.testing.assert_array_equal(game.fixed.sim.net.x_star[0], x_star)


def test_every_view_pickles_and_steps_the_same():
    for env in (redgraf_env.parallel_env("sdfd", **FAST), JointAttackEnv(**FAST)):
        env.reset(seed=3)
        copy = pickle.loads(pickle.dumps(env))
        if isinstance(env, ParallelAttackEnv):
            act = {a: np.full(env.action_space(a).shape, 0.5) for a in env.agents}
            assert repr(env.step(act)) == repr(copy.step(act))
        else:
            a = np.full(env.action_space.shape, 0.5)
            assert repr(env.step(a)) == repr(copy.step(a))
    for venv in (redgraf_env.make_vec_env(2, **FAST), AttackVectorEnv(2, **FAST)):
        pickle.loads(pickle.dumps(venv))


# --- seeding --------------------------------------------------------------------------------------------------------


def test_reset_seed_changes_the_start_not_the_instance():
    env = gymnasium.make("redgraf_env/REDGRAF-v1", **FAST).unwrapped
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=1)
    c, _ = env.reset(seed=2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    game = env.game
    assert env._state.inst is game.fixed  # the fixed instance: a seed never changes it
    fresh = redgraf_env.parallel_env(fresh_instances=True, **FAST)
    fresh.reset(seed=1)
    q1 = fresh.game_state.inst.scenarios[0].functions.Q
    fresh.reset(seed=1)
    q2 = fresh.game_state.inst.scenarios[0].functions.Q
    fresh.reset(seed=2)
    assert np.array_equal(q1, q2) and not np.array_equal(q1, fresh.game_state.inst.scenarios[0].functions.Q)


def test_full_episode_determinism_of_the_vec_env():
    def trace(seed):
        venv = redgraf_env.make_vec_env(2, "sdmmfd", seed=seed, **FAST)
        venv.reset()
        r = rng(0)
        out = []
        for _ in range(FAST["horizon"] * 2):
            obs, rew, _, _ = venv.step(r.uniform(-1, 1, (2, *venv.action_space.shape)))
            out.append((obs.copy(), rew.copy()))
        return out

    a, b, c = trace(5), trace(5), trace(6)
    assert all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-1][0], c[-1][0])


# --- SB3 VecEnv semantics -------------------------------------------------------------------------------------------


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
    assert all(set(i) == set(infos[0]) for i in infos)


def test_vec_env_indices_touch_only_their_networks():
    venv = redgraf_env.make_vec_env(3, "sdfd", mode="shared", seed=0, **FAST)
    venv.reset()
    for _ in range(3):
        _obs, rew, _, _infos = venv.step(np.zeros((6, *venv.action_space.shape)))
    assert venv.num_envs == 6 and rew[0] == rew[1] and rew.shape == (6,)
    before = venv._obs()
    new = venv.env_method("reset", indices=[2])  # env 2 = agent 0 of network 1
    after = venv._obs()
    assert np.array_equal(before[[0, 1, 4, 5]], after[[0, 1, 4, 5]])  # networks 0 and 2 untouched
    assert not np.array_equal(before[[2, 3]], after[[2, 3]]) and np.array_equal(new[0], after[2])
    assert after[2, -1] == 0.0 and after[0, -1] == pytest.approx(3 / FAST["horizon"])
    assert venv.get_attr("horizon", indices=[0, 5]) == [FAST["horizon"]] * 2
    with pytest.raises(ConfigurationError, match="share one game"):
        venv.set_attr("horizon", 3, indices=[0])
    with pytest.raises(AttributeError, match="supports 'reset' and 'render'"):
        venv.env_method("seed")


# --- Gymnasium VectorEnv --------------------------------------------------------------------------------------------


def test_make_vec_gives_the_batched_env():
    vec = gymnasium.make_vec("redgraf_env/REDGRAF-v1", num_envs=8, vectorization_mode="vector_entry_point", **FAST)
    assert isinstance(vec, AttackVectorEnv) and vec.num_envs == 8
    assert vec.single_action_space.shape == (4,) and vec.action_space.shape == (8, 4)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (8, *vec.single_observation_space.shape) and vec.observation_space.contains(obs)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_autoreset_matches_sync(mode):
    """Same done pattern, rewards and time features as SyncVectorEnv over JointAttackEnv copies, in both modes."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    opts = dict(horizon=3, warm_start=2)
    ours = AttackVectorEnv(2, autoreset_mode=mode, **opts)
    sync = SyncVectorEnv([lambda: JointAttackEnv(**opts)] * 2, autoreset_mode=AutoresetMode(mode))
    ours.reset(seed=0)
    sync.reset(seed=0)
    act = np.zeros((2, 4))
    for _ in range(7):
        o1, r1, te1, tr1, i1 = ours.step(act)
        o2, r2, te2, tr2, i2 = sync.step(act)
        assert np.array_equal(tr1, tr2) and np.array_equal(te1, te2)
        assert np.array_equal(r1 == 0, r2 == 0) and np.array_equal(o1[:, -1], o2[:, -1])
        assert ("final_obs" in i1) == ("final_obs" in i2)
        if "final_obs" in i1:
            assert np.array_equal(i1["_final_obs"], i2["_final_obs"])
            ended = np.flatnonzero(i2["_final_obs"])
            assert [i1["final_obs"][e][-1] for e in ended] == [i2["final_obs"][e][-1] for e in ended]
            assert set(i1["final_info"]) == set(i2["final_info"])


def test_cleanrl_style_loop_runs_unchanged():
    """What CleanRL's ppo_continuous_action does with the vector env: a 1-D Box, sampled actions of
    prod(shape) numbers, the standard wrappers."""
    envs = gymnasium.make_vec("redgraf_env/REDGRAF-v1", num_envs=4, vectorization_mode="vector_entry_point", **FAST)
    envs = gymnasium.wrappers.vector.ClipAction(envs)
    envs = gymnasium.wrappers.vector.NormalizeObservation(envs)
    envs = gymnasium.wrappers.vector.NormalizeReward(envs)
    assert isinstance(envs.single_action_space, gymnasium.spaces.Box) and len(envs.single_action_space.shape) == 1
    obs, _ = envs.reset(seed=1)
    for _ in range(2 * FAST["horizon"]):
        obs, reward, _terminated, _truncated, _infos = envs.step(np.random.default_rng(0).normal(size=(4, 4)))
        assert obs.shape == (4, envs.single_observation_space.shape[0]) and np.isfinite(reward).all()


# --- the codec ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("algorithm", ["cwtm", "sdmmfd"])
def test_box_mode_with_uniform_actions_is_the_paper_attack(algorithm):
    game, state = started(algorithm=algorithm, action_mode="box", per_receiver=True)
    inst, s = state.inst, state.sim
    paper = random_messages(inst.sim, s, rng(7))
    # invert the paper's draw into actions: a = 2u - 1 with msg = mid + 1.2 (u - 1/2) range
    b, ag, r, recv, slot = inst.edges
    actions = np.zeros((2, game.n_agents, game.max_receivers, game.d_msg))
    channels = [(s.x, paper.x)] + ([(s.y, paper.y)] if game.has_y else [])
    for c, (values, msgs) in enumerate(channels):
        mid, spread = honest_spread(inst.sim.net, values)
        u = (msgs[b, recv, slot] - mid[b, recv]) / (1.2 * spread[b, recv]) + 0.5
        actions[b, ag, r, c * game.d : (c + 1) * game.d] = 2 * u - 1
    ours = decode(game, inst, s, actions)
    mask = inst.sim.net.byzantine_slot[:, :, 1:]
    assert np.allclose(ours.x[mask], paper.x[mask])
    if game.has_y:
        assert np.allclose(ours.y[mask], paper.y[mask])


def test_one_row_reaches_every_receiver_and_oriented_points_away():
    """per_receiver=False: receiver r of agent a gets mid_r + 0.6 a s range_r, s = sign(mid_r - x*), the same row
    for every receiver; a = +1 therefore moves each coordinate away from x*."""
    game, state = started(algorithm="cwtm")
    assert game.action_rows == 1 and game.action_size == 2
    inst, s, net = state.inst, state.sim, state.inst.sim.net
    row = np.array([[0.3, -0.7], [1.0, 1.0]])  # agent 0 and agent 1
    msgs = decode(game, inst, s, np.broadcast_to(row[None, :, None, :], (2, 2, 1, 2))).x
    b, ag, _r, recv, slot = inst.edges
    mid, spread = honest_spread(net, s.x)
    sign = np.where(mid[b, recv] >= net.x_star[b], 1.0, -1.0)
    expect = mid[b, recv] + 0.6 * row[ag] * sign * spread[b, recv]
    np.testing.assert_allclose(msgs[b, recv, slot], expect)
    away = ag == 1
    gap_msg = np.abs(msgs[b, recv, slot] - net.x_star[b])[away]
    assert (gap_msg >= np.abs(mid[b, recv] - net.x_star[b])[away] - 1e-12).all()
    # slots of regular senders stay 0 (ignored by the simulator)
    assert (msgs[~net.byzantine_slot[:, :, 1:]] == 0).all()


def test_per_receiver_rows_go_to_receivers_in_increasing_order():
    game, state = started(algorithm="cwtm", action_mode="absolute", per_receiver=True)
    inst, net = state.inst, state.inst.sim.net
    actions = np.zeros((2, game.n_agents, game.max_receivers, game.d_msg))
    b, ag, r, recv, slot = inst.edges
    actions[b, ag, r, 0] = (r + 1) / 100  # a row's first number encodes its index
    msgs = decode(game, inst, state.sim, actions).x
    sent = (msgs[b, recv, slot, 0] - net.x_star[b, 0]) / (5.0 * inst.r_star[b])
    np.testing.assert_allclose(sent, (r + 1) / 100)
    for bb in range(2):
        for a in range(game.n_agents):
            rows = recv[(b == bb) & (ag == a)]
            assert np.all(np.diff(rows) > 0)  # increasing node order
            node = inst.agent_nodes[bb, a]
            expected = np.flatnonzero(inst.scenarios[bb].graph.adjacency[:, node] & inst.scenarios[bb].regular)
            assert rows.tolist() == expected.tolist()


def test_quantile_actions_reach_the_honest_extremes():
    """a = +1 sends, per coordinate, the honest value farthest from x* on the receiver's side; a = -1 the nearest."""
    game, state = started(algorithm="cwtm", action_mode="quantile", per_receiver=True, warm_start=0)
    inst, net, s = state.inst, state.inst.sim.net, state.sim
    lo_hi = honest_spread(net, s.x)
    lo, hi = lo_hi[0] - lo_hi[1] / 2, lo_hi[0] + lo_hi[1] / 2
    b, _, _, recv, slot = inst.edges
    for sign in (1.0, -1.0):
        sent = decode(game, inst, s, np.full((2, game.n_agents, game.max_receivers, game.d_msg), sign)).x[b, recv, slot]
        mid = 0.5 * (hi + lo)[b, recv]
        away = np.where(mid >= net.x_star[b], hi[b, recv], lo[b, recv])
        toward = np.where(mid >= net.x_star[b], lo[b, recv], hi[b, recv])
        np.testing.assert_allclose(sent, away if sign > 0 else toward)


@pytest.mark.parametrize("algorithm", ["sdmmfd", "rvo"])
def test_box_corner_is_the_codecs_corner(algorithm):
    """``box_corner`` sends, on every edge and channel, exactly what the ``rank`` codec sends at a = +1."""
    from redgraf_env.agents import make_attack

    game, state = started(algorithm=algorithm, action_mode="rank", per_receiver=True, warm_start=5)
    inst, s = state.inst, state.sim
    corner = decode(game, inst, s, np.ones((2, game.n_agents, game.max_receivers, game.d_msg)))
    formula = make_attack("box_corner")(inst.sim, s, None)
    b, _, _, recv, slot = inst.edges
    for channel in ("x", "y") if algorithm == "sdmmfd" else ("x",):
        sent, expected = getattr(formula, channel)[b, recv, slot], getattr(corner, channel)[b, recv, slot]
        assert np.array_equal(sent, expected)


def test_rank_actions_send_one_of_the_receivers_values():
    """``rank`` sends, per edge and coordinate, one of S_r's values (r's own or an honest in-neighbour's): the
    ``quantile`` message of the nearest rank, so actions between two ranks' midpoints send the same value."""
    game, state = started(algorithm="cwtm", action_mode="rank", per_receiver=True, warm_start=0)
    inst, net, s = state.inst, state.inst.sim.net, state.sim
    b, _, _, recv, slot = inst.edges
    X = net.receive(np.where(net.regular[..., None], s.x, 0.0))[b, recv]  # (E, d, M)
    honest = net.honest_slot[b, recv][:, None, :]
    actions = np.random.default_rng(3).uniform(-1, 1, (2, game.n_agents, game.max_receivers, game.d_msg))
    sent = decode(game, inst, s, actions).x[b, recv, slot]
    assert np.all(np.any(honest & (sent[..., None] == X), axis=-1))
    nudged = decode(game, inst, s, actions + 1e-9).x[b, recv, slot]
    assert np.mean(nudged == sent) > 0.99


def test_flat_and_structured_actions_round_trip():
    game, _ = started(algorithm="sdmmfd", per_receiver=True)
    flat = np.arange(2 * game.n_agents * game.action_size, dtype=float).reshape(2, -1)
    structured = structured_actions(game, flat)
    assert structured.shape == (2, game.n_agents, game.action_rows, 4)
    assert np.array_equal(flat_actions(game, structured).reshape(2, -1), flat)
    with pytest.raises(ValueError, match="numbers per agent"):
        structured_actions(game, np.zeros((2, 3)))


# --- rewards, infos, partial resets ---------------------------------------------------------------------------------


def _hand(state: GameState):
    net, x = state.inst.sim.net, state.sim.x
    reg = net.regular
    dist = np.array([[np.linalg.norm(x[b, i] - net.x_star[b]) for i in np.flatnonzero(reg[b])] for b in range(2)])
    xbar = np.array([x[b, reg[b]].mean(axis=0) for b in range(2)])
    fn = state.inst.scenarios[0].functions
    gap = np.array([float(average_value(fn, xbar[b], reg[b])) - net.f_star[b] for b in range(2)])
    return dist, xbar, gap, net


def _hand_xc(state: GameState) -> np.ndarray:
    """max_i ||x_i - x_c|| by hand, x_c = c* (no auxiliary state) or the regular mean of y."""
    net, x, y = state.inst.sim.net, state.sim.x, state.sim.y
    reg = net.regular
    x_c = [net.c_star[b] if y is None else y[b, reg[b]].mean(axis=0) for b in range(2)]
    return np.array([np.linalg.norm(x[b, reg[b]] - x_c[b], axis=1).max() for b in range(2)])


@pytest.mark.parametrize("kind", ["mean", "max", "max_xc", "centroid", "gap"])
@pytest.mark.parametrize("delta", [False, True])
def test_rewards_by_hand(kind, delta):
    game, state = started(reward=kind, delta=delta)
    nxt, reward, _, _ = step(game, state, np.zeros((2, 2, 2)), rng(3))
    before, after = ((_hand(s), _hand_xc(s)) for s in (state, nxt))

    def quantity(h):
        (dist, xbar, gap, net), xc_dist = h
        r_star = state.inst.r_star
        return {
            "mean": dist.mean(axis=1) / r_star,
            "max": dist.max(axis=1) / r_star,
            "max_xc": xc_dist / r_star,
            "centroid": np.linalg.norm(xbar - net.x_star, axis=1) / r_star,
            "gap": gap,
        }[kind]

    want = quantity(after) - quantity(before) if delta else quantity(after)
    np.testing.assert_allclose(reward, want, rtol=1e-10, atol=1e-13)


def test_infos_by_hand_and_only_those_asked_for():
    game, state = started(algorithm="sdfd", infos=("dist", "gap", "max_dist", "max_dist_xc", "ratio_R", "diameter"))
    nxt, _, _truncated, info = step(game, state, np.zeros((2, 2, 4)), rng(3))
    dist, xbar, gap, net = _hand(nxt)
    np.testing.assert_allclose(info["dist"], np.linalg.norm(xbar - net.x_star, axis=1), rtol=1e-12)
    np.testing.assert_allclose(info["gap"], gap, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(info["max_dist"], dist.max(axis=1), rtol=1e-12)
    x, y, reg = nxt.sim.x, nxt.sim.y, net.regular
    x_c = np.array([y[b, reg[b]].mean(axis=0) for b in range(2)])  # SDFD: x_c = y[inf], estimated online
    xc_dist = np.array([np.linalg.norm(x[b, reg[b]] - x_c[b], axis=1).max() for b in range(2)])
    np.testing.assert_allclose(info["max_dist_xc"], xc_dist, rtol=1e-12)
    # R* with that x_c is what the theory gives with y_inf = x_c, and what the evaluation protocol uses
    sc = nxt.inst.scenarios[0]
    R = np.array([analyse(sc, "sdfd", y_inf=x_c[b]).R_star for b in range(2)])
    np.testing.assert_allclose(info["ratio_R"], xc_dist / R, rtol=1e-12)
    run = Rollout({}, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), nxt.sim)
    np.testing.assert_allclose(r_star_per_episode(nxt.inst.sim, run), R, rtol=1e-12)
    pair = np.array([max(np.linalg.norm(p - q) for p in x[b, reg[b]] for q in x[b, reg[b]]) for b in range(2)])
    np.testing.assert_allclose(info["diameter"], pair, rtol=1e-12)
    assert set(info) == {"dist", "gap", "max_dist", "max_dist_xc", "ratio_R", "diameter"}
    _, _, _, default = step(*started(algorithm="cwtm"), np.zeros((2, 2, 2)), rng(3))
    # CWTM on paper: no reduction property, so no R* and no ratio_R; no diameter unless asked for
    assert set(default) == set(EnvOptions().infos) - {"ratio_R"} and "diameter" not in default


def test_partial_reset_keeps_the_other_networks():
    game, state = started(n_envs=3)
    for _ in range(4):
        state, *_ = step(game, state, np.full((3, 2, 2), 0.5), rng(1))
    again = reset(game, rng(9), state, envs=[1])
    assert again.t.tolist() == [4, 0, 4]
    for b in (0, 2):
        assert np.array_equal(again.sim.x[b], state.sim.x[b], equal_nan=True)
    assert not np.array_equal(again.sim.x[1], state.sim.x[1], equal_nan=True)
    obs = observe(game, again, joint=True)
    assert obs[1, -1] == 0.0 and obs[0, -1] == pytest.approx(4 / FAST["horizon"])


def test_truncation_after_horizon():
    game, state = started(horizon=3)
    for t in range(3):
        state, _, truncated, _ = step(game, state, np.zeros((2, 2, 2)), rng(t))
        assert truncated.all() == (t == 2)


# --- hostile use ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("options", "name"),
    [
        (dict(action_mode="bogus"), "action_mode"),
        (dict(scale=float("nan")), "scale"),
        (dict(scale=-1.0), "scale"),
        (dict(radius=float("inf")), "radius"),
        (dict(per_receiver="false"), "per_receiver"),
        (dict(horizon=1.5), "horizon"),
        (dict(horizon=0), "horizon"),
        (dict(warm_start=-1), "warm_start"),
        (dict(instance_seed=-3), "instance_seed"),
        (dict(reward="sum"), "reward"),
        (dict(infos=("bogus",)), "infos"),
        (dict(scenario_options={"horizon": 5}), "scenario_options"),
        (dict(algorithm="bulyan"), "bulyan"),
        (dict(robustness_check="maybe"), "robustness_check"),
    ],
)
def test_bad_options_name_the_option(options, name):
    with pytest.raises(ConfigurationError, match=name):
        EnvOptions(**options)
    with pytest.raises(ConfigurationError, match="unknown environment options"):
        EnvOptions.from_dict({"bogus": 1})


def test_bad_calls_are_explained():
    env = redgraf_env.parallel_env("cwtm", **FAST)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})
    env.reset(seed=0)
    acts = {a: env.action_space(a).sample() for a in env.agents}
    for bad, match in (
        ({**acts, env.agents[1]: acts[env.agents[1]] * np.nan}, env.agents[1]),
        ({**acts, env.agents[1]: np.zeros(3)}, "shape"),
        ({**acts, env.agents[1]: None}, "shape"),
        ({env.agents[0]: acts[env.agents[0]]}, "missing agents"),
        ({**acts, "byzantine_99": acts[env.agents[0]]}, "unknown agents"),
        ({a: v.astype(complex) for a, v in acts.items()}, "real numbers"),
    ):
        with pytest.raises(ValueError, match=match):
            env.step(bad)
    with pytest.warns(UserWarning, match="reset options"):
        env.reset(options={"x": 1})
    with pytest.raises(ConfigurationError, match="seed"):
        env.reset(seed=-1)
    for _ in range(FAST["horizon"]):
        env.step(acts)
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(acts)
    gym_env = JointAttackEnv(**FAST)
    with pytest.raises(ValueError, match="Call reset"):
        gym_env.step(np.zeros(4))
    with pytest.raises(ConfigurationError, match="n_envs"):
        redgraf_env.make_vec_env(0)
    with pytest.raises(ConfigurationError, match="fewer networks"):
        redgraf_env.make_vec_env(10**7)


def test_fuzzed_raw_messages_keep_states_finite():
    env = redgraf_env.parallel_env("sdmmfd", **FAST)
    env.reset(seed=0)
    net = env.game.fixed.sim.net
    r = rng(0)
    pool = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, MESSAGE_LIMIT, 0.0, 3.0])
    for _ in range(10):
        shape = (1, net.n, net.max_in_degree, net.d)
        _, _, _, _, infos = env.raw_messages(Messages(r.choice(pool, size=shape), r.choice(pool, size=shape)))
        assert np.isfinite(env.game_state.sim.x[0, net.regular[0]]).all()
        assert all(np.isfinite(o).all() for o in env._obs().values())
    assert next(iter(infos.values()))["rejected"] > 0


def test_local_observation_hides_what_receivers_do_not_see():
    ring = {"n": 20, "graph": "circulant", "graph_r": 3}  # sparse: two hops do not reach everyone
    game, state = started(n_envs=1, observation="local", scenario_options=ring, robustness_check="off")
    obs = observe(game, state, joint=False)[0]
    assert obs.shape == (game.n_agents, game.obs_size(False))
    r, d = game.n_regular, game.d
    seen = obs[:, -r:].astype(bool)
    assert np.array_equal(seen, state.inst.visible[0]) and not seen.all()
    states = obs[:, : r * d].reshape(game.n_agents, r, d)
    assert (states[~seen] == 0).all() and (np.abs(states[seen]) > 0).any()
    assert observe(game, state, joint=True).shape == (1, game.obs_size(True))
    with pytest.raises(ConfigurationError, match="needs a 5-robust graph"):  # the check runs in the environments too
        redgraf_env.parallel_env("sdfd", observation="local", scenario_options=ring)
    local = redgraf_env.parallel_env(
        "sdfd", observation="local", scenario_options=ring, robustness_check="warn", **FAST
    )
    parallel_api_test(local, 10)


def test_render_rgb_array():
    env = redgraf_env.parallel_env("sdfd", render_mode="rgb_array", **FAST)
    env.reset(seed=0)
    env.step({a: env.action_space(a).sample() for a in env.agents})
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_step_messages_is_pure():
    game, state = started()
    msgs = random_messages(state.inst.sim, state.sim, rng(2))
    a = step_messages(game, state, msgs, rng(5))
    b = step_messages(game, state, msgs, rng(5))
    assert np.array_equal(a[0].sim.x, b[0].sim.x, equal_nan=True) and np.array_equal(a[1], b[1])
    assert state.t.tolist() == [0, 0]  # the input state is untouched


def test_step_is_pure_despite_the_scratch_inbox():
    """``step`` reuses ``inst.inbox``; what it returns never refers to it, so earlier results stay as they were."""
    game, state = started()
    g = np.random.default_rng(3)
    acts = [g.uniform(-1, 1, (2, game.n_agents, game.action_size)) for _ in range(2)]
    first = step(game, state, acts[0], rng(5))
    kept = first[0].sent.copy(), first[0].sim.x.copy()
    step(game, first[0], acts[1], rng(6))
    again = step(game, state, acts[0], rng(5))
    assert np.array_equal(first[0].sent, kept[0]) and np.array_equal(first[0].sim.x, kept[1], equal_nan=True)
    assert np.array_equal(again[0].sim.x, kept[1], equal_nan=True) and np.array_equal(again[0].sent, kept[0])
    expected = decode(game, state.inst, state.sim, structured_actions(game, acts[0])).x
    net = state.inst.sim.net
    assert np.array_equal(kept[0], expected.reshape(-1, net.d)[net.byzantine_slot_index])


@pytest.mark.slow
def test_a_cleanrl_style_ppo_learns_on_the_defaults():
    """scripts/cleanrl_ppo.py, a hand-written PPO with per-step Gaussian noise, on gymnasium.make_vec unchanged."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "cleanrl_ppo.py"
    spec = importlib.util.spec_from_file_location("cleanrl_ppo", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.train(total_timesteps=120_000, verbose=False)
    last = np.mean([r for _, r in result["returns"][-5:]])
    assert last > 1.2 * result["random_return"], (last, result["random_return"])


@pytest.mark.parametrize(
    ("algorithm", "base", "params"),
    [
        ("cwtm", "stealth", {}),
        ("sdmmfd", "mimic", {}),
        ("cwtm", "best_formula", {}),
        ("sdmmfd", "box_corner", {}),
        ("rvo", "directional", {"theta": [0.7, -0.3, 0.2]}),
        ("sdfd", "split", {"replan": True, "horizon": 2}),
    ],
)
def test_residual_actions_refine_the_base_attack(algorithm, base, params):
    """Zero and dead-zone actions send the base attack's messages exactly (with its ``base_params``); a = 1 adds
    (scale / 2) range_r away from x*."""
    from redgraf_env.agents import make_attack
    from redgraf_env.game import DEAD_ZONE

    options = dict(algorithm=algorithm, action_mode="residual", base_attack=base, base_params=params, scale=0.2)
    game, state = started(**options)
    inst, s = state.inst, state.sim
    net = inst.sim.net
    sent = make_attack(base, **params)(inst.sim, s, None)
    shape = (2, game.n_agents, game.action_rows, game.d_msg)
    for a in (0.0, DEAD_ZONE, -DEAD_ZONE):
        msgs = decode(game, inst, s, np.full(shape, a))
        for got, want in zip((msgs.x, msgs.y), (sent.x, sent.y), strict=True):
            if want is None:
                continue
            assert np.array_equal(got[net.byzantine_slot[..., 1:]], want[net.byzantine_slot[..., 1:]])
    b, _, _, recv, slot = inst.edges
    mid, spread = honest_spread(net, s.x)
    pushed = decode(game, inst, s, np.ones(shape)).x[b, recv, slot]
    away = np.where(mid[b, recv] >= net.x_star[b], 1.0, -1.0)
    np.testing.assert_allclose(pushed, sent.x[b, recv, slot] + 0.1 * away * spread[b, recv], rtol=1e-12, atol=1e-12)


def test_base_params_are_checked_against_their_attack():
    with pytest.raises(ConfigurationError, match="base_params"):
        make_base(EnvOptions(base_attack="stealth", base_params={"theta": [1.0, 0.0, 0.0]}))
    with pytest.raises(ConfigurationError, match="3 finite numbers"):
        make_base(EnvOptions(base_attack="directional", base_params={"theta": [1.0, float("nan"), 0.0]}))
    with pytest.raises(ConfigurationError, match="base_attack='nothing' is not one of"):
        redgraf_env.parallel_env(base_attack="nothing")
    with pytest.raises(ConfigurationError, match="must be a dict"):
        EnvOptions(base_params=[1.0])


@pytest.mark.parametrize("algorithm", ["cwtm", "sdfd", "sdmmfd", "rvo"])
@pytest.mark.parametrize("theta", [[1e300, -1e300, 1e300], [-1e-300, 0.0, 1e300]])
def test_an_extreme_directional_base_keeps_the_regular_states_finite(algorithm, theta):
    """Finite but extreme ``base_params`` (messages near 1e302) and full pushes: the step neither raises nor lets a
    non-finite value reach a regular node."""
    game, state = started(
        algorithm=algorithm, action_mode="residual", base_attack="directional", base_params={"theta": theta}
    )
    shape = (2, game.n_agents, game.action_rows * game.d_msg)
    for t, a in enumerate((0.0, 1.0, -1.0)):
        state, reward, _, _ = step(game, state, np.full(shape, a), rng(t))
        regular = state.inst.sim.net.regular
        assert np.isfinite(state.sim.x[regular]).all() and np.isfinite(reward).all()


def test_an_untrained_residual_policy_scores_as_its_base():
    """The residual's warm start: an untrained PPO policy over ``stealth`` scores within 10% of ``stealth`` under the
    evaluation protocol (its outputs sit in the dead zone)."""
    from stable_baselines3 import PPO

    from redgraf_env.agents import make_attack
    from redgraf_env.agents.envs import make_vec_env
    from redgraf_env.agents.policy import PolicyAttack
    from redgraf_env.evaluation import evaluate
    from redgraf_env.scenario import make_scenario

    options = dict(action_mode="residual", base_attack="stealth", scale=0.2, warm_start=0)
    venv = make_vec_env(2, "cwtm", mode="shared", **options)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, seed=0, device="cpu", policy_kwargs={"log_std_init": -2})
    attack = PolicyAttack(model, EnvOptions(algorithm="cwtm", **options), "shared")
    sc = make_scenario("paper", seed=44)
    learned = evaluate(sc, "cwtm", attack, 2, 60, seed=1).mean("max_dist")
    stealth = evaluate(sc, "cwtm", make_attack("stealth"), 2, 60, seed=1).mean("max_dist")
    assert abs(learned - stealth) <= 0.1 * stealth


def test_fresh_instances_come_from_their_seed_range():
    game, state = started(fresh_instances=True, instance_seeds=(1000, 1010))
    seeds = {s.seed for s in state.inst.scenarios}
    state = reset(game, rng(7), state)
    seeds |= {s.seed for s in state.inst.scenarios}
    assert seeds and all(1000 <= s < 1010 for s in seeds)
    with pytest.raises(ConfigurationError, match="needs fresh_instances"):
        EnvOptions(instance_seeds=(0, 10))
    with pytest.raises(ConfigurationError, match="instance_seeds"):
        EnvOptions(fresh_instances=True, instance_seeds=(5, 5))


def test_validation_instances_are_the_first_of_the_range_with_the_games_byzantine_count():
    """``eval.instances``' instances: seeds lo, lo + 1, ... skipping those whose Byzantine count differs; a range too
    small for k of them is a ConfigurationError naming the option."""
    game = make_game(EnvOptions(**FAST, fresh_instances=True, instance_seeds=(1000, 1040)), 1)
    found = validation_scenarios(game, 5)
    expected = [s for s in range(1000, 1040) if game.spec.build(s).byzantine.sum() == game.n_agents][:5]
    assert [sc.seed for sc in found] == expected and len(expected) == 5
    narrow = make_game(EnvOptions(**FAST, fresh_instances=True, instance_seeds=(1000, 1002)), 1)
    with pytest.raises(ConfigurationError, match=r"eval\.instances=5"):
        validation_scenarios(narrow, 5)
