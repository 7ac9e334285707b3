"""Learning tasks: logistic and least-squares losses on bundled data, checked against finite differences and an
independent solver (scikit-learn), and run through the simulator, the torch dynamics, instance files, the commands
and the environments."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from sklearn.linear_model import LogisticRegression, Ridge

import redgraf_env
from redgraf_env.agents import make_attack
from redgraf_env.datasets import DATASETS, load, shards, split
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.functions import NEWTON_TOL, Logistic, average_value, stack
from redgraf_env.instance import load_instance, save_instance
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Messages, Simulator, random_messages
from redgraf_env.torch_dynamics import TorchDynamics


@pytest.fixture(scope="module")
def cancer():
    return make_scenario("logistic-cancer", seed=44)


@pytest.fixture(scope="module")
def cancer5():
    """Breast cancer on 4 principal components and a bias (d = 5): small and quick."""
    return make_scenario("logistic-cancer", seed=44, d=5)


def test_logistic_gradient_and_hessian_match_finite_differences(cancer5):
    fn = cancer5.functions
    x = np.random.default_rng(0).normal(size=(fn.n, fn.d))
    g, H, eps = fn.gradient(x), fn.hessian(x), 1e-6
    for c in range(fn.d):
        e = np.zeros(fn.d)
        e[c] = eps
        np.testing.assert_allclose((fn.value(x + e) - fn.value(x - e)) / (2 * eps), g[:, c], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose((fn.gradient(x + e) - fn.gradient(x - e)) / (2 * eps), H[:, :, c], atol=1e-6)
    # mu_i = lam and L_i bound the Hessian's spectrum everywhere
    for scale in (0.0, 1.0, 30.0):
        eig = np.linalg.eigvalsh(fn.hessian(scale * x))
        assert (eig[:, 0] >= fn.mu - 1e-12).all() and (eig[:, -1] <= fn.L + 1e-12).all()


@pytest.mark.parametrize("name", ["logistic-cancer", "logistic-digits"])
def test_logistic_minimisers_match_scikit_learn(name):
    sc = make_scenario(name, seed=44)
    fn, reg = sc.functions, sc.regular
    # x* minimises the regular average (its gradient vanishes, its value is below every local minimiser's)
    assert sc.f_star <= average_value(fn, sc.local_minimisers[reg], reg).min()
    assert np.abs(fn.gradient(np.broadcast_to(sc.x_star, (fn.n, fn.d)))[reg].mean(axis=0)).max() <= 10 * NEWTON_TOL
    assert np.abs(fn.gradient(sc.local_minimisers)).max() <= NEWTON_TOL
    # scikit-learn: 1/2 ||x||^2 + C sum_j s_j log(1 + exp(-y_j a_j'x)) is f / lam with C = 1 / lam, s = w / |V_R|
    A, y, w = fn.features[reg].reshape(-1, fn.d), fn.labels[reg].ravel(), fn.weights[reg].ravel() / reg.sum()
    keep = w > 0
    model = LogisticRegression(C=1 / fn.reg, fit_intercept=False, tol=1e-12, max_iter=10_000)
    model.fit(A[keep], y[keep], sample_weight=w[keep])
    np.testing.assert_allclose(model.coef_[0], sc.x_star, atol=1e-6)
    assert 0.8 < fn.accuracy(sc.x_star) < 1.0


def functions_stream(seed: int) -> np.random.Generator:
    """The stream a scenario draws its functions from (``ScenarioSpec.build``)."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])


def test_least_squares_minimiser_matches_ridge():
    sc = make_scenario("least_squares-diabetes", seed=44)
    spec, reg = sc.spec, sc.regular
    A, _, t, parts, _ = split(spec.dataset, spec.n, spec.d, spec.heterogeneity, functions_stream(44))
    # sum_j s_j (a_j'x - t_j)^2 + lam ||x||^2 with s_j = 1 / (|V_R| m_i) is 2 f: Ridge(alpha = lam) minimises it
    rows = np.concatenate([parts[i] for i in np.flatnonzero(reg)])
    weights = np.concatenate([np.full(len(parts[i]), 1 / (reg.sum() * len(parts[i]))) for i in np.flatnonzero(reg)])
    ridge = Ridge(alpha=spec.reg, fit_intercept=False, solver="cholesky").fit(A[rows], t[rows], sample_weight=weights)
    np.testing.assert_allclose(ridge.coef_, sc.x_star, atol=1e-9)
    assert sc.d == load("diabetes")[0].shape[1] + 1 and (sc.functions.mu >= spec.reg - 1e-12).all()


def test_data_preparation():
    for name in DATASETS:
        X, label, target, classes = load(name)
        assert len(X) == len(label) == len(target) == len(classes) and set(np.unique(label)) == {-1.0, 1.0}
    # shards: equal sizes, a partition; label skew from iid (h = 0) to one or two classes per node (h = 1)
    classes = load("digits")[3]
    for h in (0.0, 1.0):
        parts = shards(classes, 40, h, np.random.default_rng(0))
        assert np.array_equal(np.sort(np.concatenate(parts)), np.arange(len(classes)))
        assert max(map(len, parts)) - min(map(len, parts)) <= 1
        distinct = [np.unique(classes[p]).size for p in parts]
        assert max(distinct) <= 2 if h else min(distinct) >= 7
    a, b = make_scenario("logistic-digits", seed=3, d=9), make_scenario("logistic-digits", seed=3, d=9)
    assert np.array_equal(a.functions.features, b.functions.features) and a.d == 9
    assert not np.array_equal(a.functions.features, make_scenario("logistic-digits", seed=4, d=9).functions.features)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (dict(d=99), "d is in 2..31"),
        (dict(heterogeneity=1.5), "heterogeneity is a share"),
        (dict(reg=0.0), "lam must be positive"),
        (dict(dataset="mnist"), "unknown data set"),
    ],
)
def test_bad_learning_options_are_explained(overrides, match):
    with pytest.raises(ConfigurationError, match=match):
        make_scenario("logistic-cancer", **overrides)
    with pytest.raises(ConfigurationError, match="learning families"):
        make_scenario("paper", reg=0.5)
    with pytest.raises(ConfigurationError, match="rank"):
        make_scenario("logistic-digits", d=64)  # 63 components of 61-rank pixels


def test_simulator_on_logistic_losses(cancer5):
    sim = Simulator([cancer5] * 3, "cwtm")
    assert not sim.fused  # the fused kernels are the quadratics' fast path
    rng = np.random.default_rng(1)
    state = sim.init(rng)
    msgs = random_messages(sim, state, rng)
    nxt, info = sim.step(state, msgs, np.random.default_rng(2))
    reg = sim.net.regular
    expected = info["x_tilde"] - sim.alpha * cancer5.functions.gradient(np.nan_to_num(info["x_tilde"]))
    np.testing.assert_allclose(nxt.x[reg], expected[reg], rtol=0, atol=1e-12)
    m = sim.metrics(nxt, sim.contraction_centre(nxt))
    assert set(m) >= {"dist", "gap", "max_dist", "accuracy"} and ((m["accuracy"] >= 0) & (m["accuracy"] <= 1)).all()
    # hostile messages: NaN, inf, 1e300 never reach a regular state (the gradient is bounded)
    for algorithm in ("cwtm", "sdfd", "krum", "geomed", "dgd"):
        sim = Simulator([cancer5] * 2, algorithm)
        state = sim.init(rng)
        for bad in (np.nan, np.inf, 1e300):
            shape = (2, sim.net.n, sim.net.max_in_degree, sim.net.d)
            state, _ = sim.step(state, Messages(np.full(shape, bad), np.full(shape, bad)), rng)
            assert np.isfinite(state.x[sim.net.regular]).all(), (algorithm, bad)


def test_attack_free_runs_approach_x_star(cancer):
    # no attack: the filters stop within a small neighbourhood of x* (constant step), well inside the nearest local
    # minimiser's distance, and the model's test accuracy is x*'s
    for algorithm in ("dgd", "cwtm", "sdfd"):
        ev = evaluate(cancer, algorithm, make_attack("none"), 2, 300, 0)
        assert ev.mean("dist") < 0.4 * cancer.min_local["dist"], algorithm
        assert ev.mean("accuracy") == pytest.approx(cancer.functions.accuracy(cancer.x_star), abs=0.02)


def test_torch_gradient_equals_numpy(cancer5):
    sim = Simulator([cancer5, make_scenario("logistic-cancer", seed=45, d=5)], "cwtm")
    x = np.random.default_rng(0).normal(size=(2, sim.net.n, sim.net.d))
    dyn = TorchDynamics(sim.net, "cwtm", sim.alpha)
    np.testing.assert_allclose(dyn.gradient(torch.as_tensor(x)).numpy(), sim.net.gradient(x), rtol=0, atol=1e-13)


def test_stacking_pads_shards():
    parts = [make_scenario("logistic-cancer", seed=s, d=3).functions for s in (1, 2)]
    cut = Logistic(parts[1].features[:, :-1], parts[1].labels[:, :-1], parts[1].weights[:, :-1] * 0 + 1 / 11, 0.3)
    with pytest.raises(ConfigurationError, match="test sets on all"):
        stack([parts[0], cut])
    with pytest.raises(ConfigurationError, match="one family"):
        stack([parts[0], make_scenario("paper").functions])
    both = stack(parts)
    x = np.random.default_rng(0).normal(size=(2, 40, 3))
    np.testing.assert_allclose(both.gradient(x), np.stack([p.gradient(x[i]) for i, p in enumerate(parts)]), atol=1e-14)


def test_instance_file_round_trip(cancer5, tmp_path):
    back = load_instance(save_instance(cancer5, tmp_path / "lc.npz"))
    np.testing.assert_array_equal(back.functions.features, cancer5.functions.features)
    np.testing.assert_allclose(back.x_star, cancer5.x_star, atol=1e-12)
    assert back.functions.reg == cancer5.functions.reg and back.functions.accuracy(back.x_star) > 0.8


def test_commands_and_environments_run_on_learning_tasks(tmp_path):
    from redgraf_env.train.cli import main

    out = tmp_path / "att.json"
    args = ["--algorithm", "krum", "--scenario", "logistic-digits", "--attack", "none,mimic", "--episodes", "2"]
    main(["attack", *args, "--steps", "20", "--json", str(out)])
    payload = json.loads(out.read_text())
    text = json.dumps(payload)
    assert "accuracy" in text and "mimic" in text
    repro = tmp_path / "repro.json"
    args = ["--scenario", "least_squares-diabetes", "--algorithms", "cwtm,sdfd", "--alpha", "0.1", "--rounds", "2"]
    main(["reproduce", *args, "--steps", "30", "--out", str(tmp_path / "figs"), "--json", str(repro)])
    assert (tmp_path / "figs" / "reproduce_alpha0.1.png").exists() and json.loads(repro.read_text())
    env = redgraf_env.parallel_env("sdfd", scenario="logistic-cancer", horizon=4, warm_start=2)
    env.reset(seed=0)
    for _ in range(4):
        _, rewards, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert all(np.isfinite(r) for r in rewards.values())


def test_scenario_options_on_the_command_line(tmp_path, capsys):
    from redgraf_env.train.cli import main

    out = tmp_path / "rvo.json"
    options = ["--scenario-option", "d=2", "--scenario-option", "heterogeneity=1", "--attack", "none,mimic"]
    main(["attack", "--algorithm", "rvo", "--scenario", "logistic-cancer", *options, "--episodes", "1", "--steps", "5"])
    rest = ["--episodes", "1", "--steps", "5", "--json", str(out)]
    main(["compare", "--algorithms", "rvo,sdmmfd", "--scenario", "logistic-cancer", *options, *rest])
    rows = json.loads(out.read_text())["algorithms"]
    assert set(rows) == {"rvo", "sdmmfd"} and all(
        0 <= r["accuracy_lowest"] <= r["accuracy"]["none"] for r in rows.values()
    )
    from redgraf_env.train.config import load_config, scenario_overrides

    config = load_config("ppo", None, scenario_overrides({"d": 2, "heterogeneity": 1}))
    assert config["env"]["scenario_options"] == {"d": 2, "heterogeneity": 1}  # what stress and compare train on
    with pytest.raises(SystemExit):
        main(["attack", "--scenario-option", "heterogeneity"])  # not KEY=VALUE
    assert "give KEY=VALUE" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="learning families"):
        main(["graph", "--scenario", "paper", "--scenario-option", "heterogeneity=0.5"])
