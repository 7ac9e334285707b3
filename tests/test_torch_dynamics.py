"""The torch step equals Simulator.step (same messages, same weight draws) to 1e-10, on random and hostile inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import redgraf_env.filters as filters
from redgraf_env.simulator import Simulator, random_messages
from redgraf_env.torch_dynamics import TorchDynamics


def recorded_step(sim, state, messages, rng, monkeypatch):
    """Simulator.step, with every random weight array it draws recorded in order."""
    drawn = []
    original = filters.random_weights

    def record(r, shape):
        w = original(r, shape)
        drawn.append(w.copy())
        return w

    monkeypatch.setattr(filters, "random_weights", record)
    nxt, _ = sim.step(state, messages, rng)
    monkeypatch.setattr(filters, "random_weights", original)
    return nxt, drawn


def as_t(a):
    return None if a is None else torch.as_tensor(a)


@pytest.mark.parametrize("algorithm", ["dgd", "cwtm", "sdfd", "sdmmfd"])
@pytest.mark.parametrize("hostile", [False, True])
def test_torch_step_equals_the_simulator(paper44, algorithm, hostile, monkeypatch):
    sim = Simulator([paper44] * 3, algorithm, fused=False)  # the reference draws through random_weights (recorded)
    rng = np.random.default_rng(4)
    state = sim.init(rng)
    for _ in range(3):
        state, _ = sim.step(state, random_messages(sim, state, rng), rng)
    msgs = random_messages(sim, state, rng)
    if hostile:  # NaN, inf, 1e300 and copies of regular values (on the cut points) in Byzantine slots
        pool = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e15, 3.0])
        for m in (msgs.x, msgs.y):
            if m is not None:
                pick = rng.random(m.shape) < 0.3
                m[pick] = rng.choice(pool, size=pick.sum())
                m[..., 0, :] = np.nan_to_num(state.x[:, [0]], nan=1.0)
    nxt, drawn = recorded_step(sim, state, msgs, rng, monkeypatch)
    dyn = TorchDynamics(sim.net, algorithm, sim.alpha)
    x, y = dyn.step(as_t(state.x), as_t(state.y), as_t(msgs.x), as_t(msgs.y), drawn)
    reg = sim.net.regular
    np.testing.assert_allclose(x.numpy()[reg], nxt.x[reg], rtol=0, atol=1e-10 * max(1.0, np.abs(nxt.x[reg]).max()))
    if sim.has_y:
        np.testing.assert_allclose(y.numpy()[reg], nxt.y[reg], rtol=0, atol=1e-10)


def test_gradient_flows_to_kept_messages_only(paper44):
    sim = Simulator([paper44], "cwtm", weights="uniform")
    state = sim.init(np.random.default_rng(0))
    msgs = torch.as_tensor(random_messages(sim, state, np.random.default_rng(1)).x).requires_grad_(True)
    dyn = TorchDynamics(sim.net, "cwtm", sim.alpha)
    x, _ = dyn.step(torch.as_tensor(state.x), None, msgs, None)
    x[torch.as_tensor(sim.net.regular)].sum().backward()
    grad = msgs.grad.numpy()
    assert np.isfinite(grad).all() and (grad[~sim.net.byzantine_slot[:, :, 1:]] == 0).all()
    assert (grad != 0).any()  # some message survived the trimming and moved a state


@pytest.mark.parametrize("codec", ["quantile", "oriented"])
def test_torch_codec_equals_the_games(paper44, codec):
    from redgraf_env.agents.whitebox import TorchCodec, _Replay

    sim = Simulator([paper44] * 2, "sdmmfd")
    rng = np.random.default_rng(2)
    state = sim.init(rng)
    rows = rng.uniform(-1, 1, (3, 2, 4))  # a schedule: 3 steps, 2 agents, x and y rows
    ours = _Replay(codec, None, rows)(sim, state, rng)
    torch_codec = TorchCodec(sim, codec)
    mx = torch_codec.messages(torch.as_tensor(np.nan_to_num(state.x)), torch.as_tensor(rows[0, :, :2]))
    my = torch_codec.messages(torch.as_tensor(np.nan_to_num(state.y)), torch.as_tensor(rows[0, :, 2:]))
    np.testing.assert_allclose(mx.numpy(), ours.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(my.numpy(), ours.y, rtol=0, atol=1e-10)


def test_soft_surrogate_tends_to_the_exact_step(paper44):
    sim = Simulator([paper44] * 2, "cwtm", weights="uniform")
    rng = np.random.default_rng(3)
    state = sim.init(rng)
    msgs = torch.as_tensor(random_messages(sim, state, rng).x)
    x = torch.as_tensor(state.x)
    exact, _ = TorchDynamics(sim.net, "cwtm", sim.alpha).step(x, None, msgs, None)
    errors = [
        (TorchDynamics(sim.net, "cwtm", sim.alpha, soft=s).step(x, None, msgs, None)[0] - exact).abs().max().item()
        for s in (0.1, 0.01, 1e-6)
    ]
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-9


@pytest.mark.slow
def test_whitebox_keeps_its_best_start_and_respects_r_star():
    from redgraf_env.agents import make_attack
    from redgraf_env.evaluation import evaluate, violations
    from redgraf_env.scenario import make_scenario

    iso = make_scenario("isotropic", seed=44)  # every filter's R* applies here
    for algorithm in ("cwtm", "sdmmfd"):
        wb = make_attack("whitebox", horizon=40, iterations=3, batch=2, restarts=(0.0, 0.999), bases=("stealth",))
        ev = evaluate(iso, algorithm, wb, episodes=2, steps=40, seed=44)
        assert len(wb.exact_scores) == 8 and len(wb.history) == 4 and wb.seconds > 0  # 2 + 1 bases, the policy
        search = Simulator(
            [iso] * 2, algorithm
        )  # the schedule played is the candidate the exact simulator ranked first
        assert wb._exact(search, wb.theta) == pytest.approx(max(wb.exact_scores), rel=1e-12)
        assert np.isfinite(ev.R_star).all() and not violations(ev).any()


def test_torch_observation_equals_the_games(paper44):
    from redgraf_env.agents.whitebox import TorchCodec
    from redgraf_env.game import GameState, observe

    sim = Simulator([paper44] * 2, "sdfd")
    state = sim.init(np.random.default_rng(5))
    codec = TorchCodec(sim, "quantile")
    game, inst = codec.game, None
    from redgraf_env.game import bind

    inst = bind(sim, game.max_receivers)
    t = np.full(2, 7 % game.options.horizon)
    ours = observe(game, GameState(inst, state, t, np.zeros(2)), joint=True)
    theirs = codec.observe(torch.as_tensor(np.nan_to_num(state.x)), torch.as_tensor(np.nan_to_num(state.y)), 7)
    np.testing.assert_allclose(theirs.numpy(), ours, rtol=1e-6, atol=1e-6)  # float32 observations


def test_a_whitebox_fit_is_shared_by_simulators_of_one_instance(paper44, monkeypatch):
    """The search runs once per (instance, filter, alpha, parameters) and process: another simulator of the same
    instance (another batch) plays the same plan without searching again; other parameters search again."""
    from redgraf_env.agents import make_attack
    from redgraf_env.agents import whitebox as wb_module

    monkeypatch.setattr(wb_module, "_FITS", {})
    calls = []
    fit = wb_module.WhiteBox.fit
    monkeypatch.setattr(wb_module.WhiteBox, "fit", lambda self, sim: calls.append(sim) or fit(self, sim))
    small = {"horizon": 8, "iterations": 1, "batch": 2, "restarts": (0.999,), "bases": (), "policy": False}
    sims = [Simulator([paper44] * b, "cwtm") for b in (1, 3)]
    first, second = make_attack("whitebox", **small), make_attack("whitebox", **small)
    for attack, sim in zip((first, second), sims, strict=True):
        attack.reset(sim, sim.init(np.random.default_rng(0)), np.random.default_rng(0))
    assert len(calls) == 1 and second.exact_scores == first.exact_scores
    assert np.array_equal(second.theta[1], first.theta[1])
    other = make_attack("whitebox", **{**small, "horizon": 9})
    other.reset(sims[0], sims[0].init(np.random.default_rng(0)), np.random.default_rng(0))
    assert len(calls) == 2


def test_whitebox_searches_the_objective_and_weights_it_is_given():
    """``objective="x_c"`` ranks its candidates by the steady max_i ||x_i - x_c|| of the exact simulator (SDMMFD:
    x_c the regular mean of y) under ``weights``; unknown weights are refused by name."""
    from redgraf_env.agents import make_attack
    from redgraf_env.errors import ConfigurationError
    from redgraf_env.rollout import rollout, steady
    from redgraf_env.scenario import make_scenario

    sc = make_scenario("tight", seed=3)
    params = dict(horizon=10, iterations=2, batch=2, restarts=(0.999,), bases=("stealth",), policy=False)
    wb = make_attack("whitebox", objective="x_c", weights="uniform", **params)
    sim = Simulator(sc, "sdmmfd", weights="uniform")
    wb.reset(sim, sim.init(np.random.default_rng(0)), np.random.default_rng(0))
    search = Simulator([sc] * 2, "sdmmfd", weights="uniform")
    run = rollout(search, wb._replay, 10, np.random.default_rng([0, 2**31]))
    assert wb.report()["objective"] == "x_c"
    assert max(wb.exact_scores) == pytest.approx(float(steady(run.metrics["max_dist_xc"]).mean()), rel=1e-12)
    with pytest.raises(ConfigurationError, match="weights"):
        make_attack("whitebox", weights="gaussian")
