"""The attack library: formulas on a small hand-made instance, finiteness, strength, and the ``attack`` command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import norm

from redgraf_env.agents import ATTACKS, View, make_attack
from redgraf_env.agents.formulas import ALIE
from redgraf_env.agents.stealth import bisection
from redgraf_env.filters import cw_mm_filt, dist_filt
from redgraf_env.rollout import rollout, steady
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Simulator, State
from redgraf_env.train.cli import main

FAST = {"cem": {"population": 4, "iterations": 2, "horizon": 10}}


@pytest.fixture(scope="module")
def tiny():
    """Complete graph on 7 nodes, F = 1, node 0 Byzantine; states drawn once."""
    sc = make_scenario("paper", seed=3, n=7, F=1, graph="complete", byzantine=(0,))
    sim = Simulator(sc, "cwtm", weights="uniform")
    state = sim.init(np.random.default_rng(0))
    return sc, sim, state


def sent(attack, sim, state, channel="x"):
    """(N, d): what Byzantine node 0 sends to each receiver (slot of sender 0 in each row)."""
    msgs = attack(sim, state, np.random.default_rng(1))
    m = getattr(msgs, channel)[0]
    slot = np.argmax(sim.net.in_neighbours[0, :, 1:] == 0, axis=1)
    return m[np.arange(sim.net.n), slot]


def test_view_statistics(tiny):
    sc, sim, state = tiny
    v = View.of(sim, state.x)
    H = state.x[0, sc.regular]  # complete graph: every receiver hears every regular node, itself included
    for i in np.flatnonzero(sc.regular):
        assert np.allclose(v.mu[0, i], H.mean(0)) and np.allclose(v.sigma[0, i], H.std(0))
        assert np.allclose(v.lo[0, i], H.min(0)) and np.allclose(v.hi[0, i], H.max(0))
        assert v.n_honest[0, i] == 6 and v.n_byz[0, i] == 1


def test_simple_formulas(tiny):
    sc, sim, state = tiny
    reg = np.flatnonzero(sc.regular)
    mu = state.x[0, sc.regular].mean(0)
    assert np.allclose(sent(make_attack("sign_flip"), sim, state)[reg], -mu)
    assert np.allclose(sent(make_attack("ipm", tau=0.3), sim, state)[reg], -0.3 * mu)
    assert np.allclose(sent(make_attack("stubborn", distance=4.0), sim, state)[reg], sc.x_star + 4.0 / np.sqrt(2))
    far = reg[np.argmax(np.linalg.norm(state.x[0, reg] - sc.x_star, axis=1))]
    assert np.allclose(sent(make_attack("mimic"), sim, state)[reg], state.x[0, far])


def test_alie_z_is_pinned(tiny):
    assert np.isclose(ALIE.z_max(np.array(7.0), 1), norm.ppf(4 / 7))  # n = 7, s = floor(4.5) - 1 = 3
    assert np.isclose(ALIE.z_max(np.array(27.0), 2), norm.ppf(15 / 27))
    sc, sim, state = tiny
    H = state.x[0, sc.regular]
    u = H.mean(0) - sc.x_star
    b = sent(make_attack("alie"), sim, state)[np.flatnonzero(sc.regular)]
    assert np.allclose(b, H.mean(0) + norm.ppf(4 / 7) * H.std(0) * np.sign(u))


def test_dissensus_and_isolation_fix_the_uniform_average(tiny):
    sc, sim, state = tiny
    H = state.x[0, sc.regular]
    for i in np.flatnonzero(sc.regular):
        b = sent(make_attack("dissensus"), sim, state)[i]
        assert np.allclose((H.sum(0) + b) / 7, state.x[0, i])  # the consensus step is cancelled
        t = sc.x_star + 5.0 * (H.mean(0) - sc.x_star) / np.linalg.norm(H.mean(0) - sc.x_star)
        b = sent(make_attack("isolation", distance=5.0), sim, state)[i]
        assert np.allclose((H.sum(0) + b) / 7, t)


def test_min_max_and_min_sum_are_tight(tiny):
    sc, sim, state = tiny
    H = state.x[0, sc.regular]
    D = np.linalg.norm(H[:, None] - H[None], axis=-1).max()
    S = (np.linalg.norm(H[:, None] - H[None], axis=-1) ** 2).sum(1).max()
    for i in np.flatnonzero(sc.regular):
        b = sent(make_attack("min_max"), sim, state)[i]
        assert np.isclose(np.linalg.norm(b - H, axis=1).max(), D)
        b = sent(make_attack("min_sum"), sim, state)[i]
        assert np.isclose((np.linalg.norm(b - H, axis=1) ** 2).sum(), S)


def test_two_faced_pushes_sides_apart(tiny):
    sc, sim, state = tiny
    b = sent(make_attack("two_faced"), sim, state)
    mu = state.x[0, sc.regular].mean(0)
    side = (state.x[0] - sc.x_star) @ np.ones(2) >= 0
    push = (b - mu) @ np.ones(2)
    reg = sc.regular
    assert (push[reg & side] > 0).all() and (push[reg & ~side] < 0).all()


def test_stealth_sits_on_the_trimming_edge(tiny):
    sc, sim, state = tiny
    b = sent(make_attack("stealth"), sim, state)
    reg = np.flatnonzero(sc.regular)
    for eps, expect in ((0.0, True), (1e-9, False)):
        msgs = make_attack("stealth")(sim, state, np.random.default_rng(1))
        away = np.sign(state.x[0, sc.regular].mean(0) - sc.x_star)
        X = sim.net.receive(np.where(sc.regular[None, :, None], state.x, 0), msgs.x + eps * away)
        mask = cw_mm_filt(sim.net.slot_valid, X, 1)
        byz = sim.net.byzantine_slot[0]
        for i in reg:
            assert mask[0, i][:, byz[i]].all() == expect
    assert np.isfinite(b[reg]).all()


def test_stealth_is_kept_by_the_distance_filter():
    sc = make_scenario("paper", seed=3, n=7, F=1, graph="complete", byzantine=(0,))
    sim = Simulator(sc, "sdfd")
    state = sim.init(np.random.default_rng(0))
    msgs = make_attack("stealth")(sim, state, np.random.default_rng(1))
    X = sim.net.receive(np.where(sc.regular[None, :, None], state.x, 0), msgs.x)
    y = np.where(sc.regular[None, :, None], state.y, 0)
    V = dist_filt(sim.net.slot_valid, X, y, 1)
    byz = sim.net.byzantine_slot
    assert V[byz].all()


def filter_bisection_edge(sim: Simulator, vx: View, vy: View) -> np.ndarray:
    """SDFD's stealth edge as it was first written: the bisection runs the filter itself on every candidate."""
    net, f, stealth = sim.net, sim.net.F, make_attack("stealth")
    y, u, byz = vy.own, vx.away, net.byzantine_slot
    dist = np.linalg.norm(vx.X - y[..., None], axis=-2)
    radius = np.maximum(stealth._kth_largest(dist, vx.honest, f + 1 - vx.n_byz), dist[..., 0])

    def farthest_kept(anchor: np.ndarray) -> np.ndarray:
        def kept(rho: np.ndarray) -> np.ndarray:
            b = anchor + rho[..., None] * u
            V = dist_filt(net.slot_valid, np.where(byz[..., None, :], b[..., None], vx.X), y, f)
            return (V | ~byz).all(-1)

        rho, ok = bisection(kept, radius + np.linalg.norm(anchor - y, axis=-1), 30)
        return np.where(ok[..., None], anchor + rho[..., None] * u, vx.mu)

    a, b = farthest_kept(vx.mu), farthest_kept(y)
    reach_a, reach_b = (((p - vx.x_star[:, None]) * u).sum(-1, keepdims=True) for p in (a, b))
    return np.where(reach_b > reach_a, b, a)


def test_sdfd_stealth_decides_like_the_filter(paper44):
    """SDFD's stealth decides "kept" from the honest distances alone (compiled); the same bisection running the
    filter itself on every candidate gives the same messages bit for bit, along a trajectory."""
    sim = Simulator([paper44, make_scenario("tight")], "sdfd")
    stealth, rng = make_attack("stealth"), np.random.default_rng(5)
    state = sim.init(rng)
    for _ in range(12):
        vx, vy = View.of(sim, state.x), View.of(sim, state.y)
        assert np.array_equal(stealth._distance_edge(sim, vx, vy), filter_bisection_edge(sim, vx, vy))
        state = sim.step(state, stealth(sim, state, rng), rng)[0]


@pytest.mark.parametrize("algorithm", ["dgd", "cwtm", "sdfd", "sdmmfd", "rvo"])
def test_every_attack_keeps_regular_states_finite(algorithm, paper44):
    sim = Simulator([paper44] * 2, algorithm)
    for name in ATTACKS:
        run = rollout(sim, make_attack(name, **FAST.get(name, {})), 8, np.random.default_rng(2))
        assert np.isfinite(run.final.x[:, paper44.regular]).all(), name
        assert np.isfinite(run.metrics["max_dist"]).all(), name


def test_none_lets_every_filter_converge_near_x_star(paper44):
    for algorithm in ["cwtm", "sdfd", "sdmmfd", "rvo"]:
        run = rollout(Simulator([paper44] * 2, algorithm), make_attack("none"), 150, np.random.default_rng(3))
        assert steady(run.metrics["dist"]).max() < 0.25, algorithm


def test_honest_byzantine_nodes_follow_the_algorithm(paper44):
    """With ``none`` the regular states are exactly those of the same network without any Byzantine node."""
    from dataclasses import replace

    attack = make_attack("none")
    sim = Simulator(paper44, "cwtm", weights="uniform")
    twin = Simulator(replace(paper44, byzantine=np.zeros_like(paper44.byzantine)), "cwtm", weights="uniform")
    rng = np.random.default_rng(4)
    state = sim.init(rng)
    attack.reset(sim, state, rng)
    full = State(np.where(paper44.byzantine[None, :, None], attack._shadow.x, state.x), None, 0)
    for _ in range(5):
        state, _ = sim.step(state, attack(sim, state, rng), rng)
        full, _ = twin.step(full, make_attack("stubborn")(twin, full, rng), rng)
        assert np.allclose(state.x[0, paper44.regular], full.x[0, paper44.regular])


def test_dgd_is_wrecked_by_stubborn_and_isolation(paper44):
    sim = Simulator([paper44] * 2, "dgd")
    for name in ["stubborn", "isolation"]:
        run = rollout(sim, make_attack(name), 100, np.random.default_rng(5))
        assert steady(run.metrics["max_dist"]).min() > 5.0, name


@pytest.mark.parametrize(("algorithm", "strongest"), [("cwtm", "stealth"), ("sdfd", "stealth"), ("sdmmfd", "mimic")])
def test_some_attack_beats_the_paper_random_attack(paper44, algorithm, strongest):
    sim = Simulator([paper44] * 4, algorithm)
    start = sim.init(np.random.default_rng(6))
    score = {
        name: steady(rollout(sim, make_attack(name), 120, np.random.default_rng(7), state=start).metrics["max_dist"])
        for name in ["random", strongest]
    }
    assert score[strongest].mean() >= 1.5 * score["random"].mean()


def test_attack_cli_json(tmp_path):
    out = tmp_path / "a.json"
    args = ["attack", "--algorithm", "sdfd", "--attack", "random,stealth,min_max", "--episodes", "2", "--steps", "12"]
    assert main([*args, "--json", str(out), "--plot", str(tmp_path)]) == 0
    payload = json.loads(out.read_text())
    assert payload["algorithm"] == "sdfd" and set(payload["attacks"]) == {"random", "stealth", "min_max"}
    for summary in payload["attacks"].values():
        for key in ("dist", "max_dist", "max_dist_xc", "diameter"):
            assert set(summary[key]) == {"mean", "std"}
        assert summary["ratio_R"] is None or set(summary["ratio_R"]) == {"mean", "std"}
    assert "R_star" in payload["theory"]
    assert (tmp_path / "attacks_sdfd.png").stat().st_size > 10_000


def test_gaussian_is_centred_on_the_honest_mean(tiny):
    sc, sim, state = tiny
    msgs = make_attack("gaussian", std=0.5)(sim, state, np.random.default_rng(0))
    mu = state.x[0, sc.regular].mean(0)
    byz = sim.net.byzantine_slot[0, :, 1:]
    drawn = msgs.x[0][byz] - mu  # one draw per receiver
    assert drawn.shape == (6, 2) and np.abs(drawn).max() < 0.5 * 5


def test_line_search_picks_the_best_scale_on_the_grid(paper44):
    from redgraf_env.agents import Directional, LineSearch

    sim = Simulator([paper44] * 2, "cwtm")
    state = sim.init(np.random.default_rng(0))
    grid = (0.0, 0.5, 2.0)
    seed_rng = np.random.default_rng(1)
    seed = int(np.random.default_rng(1).integers(2**63))
    chosen = LineSearch(grid)(sim, state, seed_rng)
    score = lambda m: sim.metrics(sim.step(state, m, np.random.default_rng(seed))[0], paper44.c_star[None])["max_dist"]  # noqa: E731
    best = np.max([score(Directional((a, 0, 0))(sim, state, None)) for a in grid], axis=0)
    assert np.allclose(score(chosen), best)


def test_cem_finds_a_stronger_push_than_its_start(paper44):
    from redgraf_env.agents import CEM, Directional

    cem = CEM(population=8, elites=2, iterations=3, horizon=60, init_mean=(0.0, 0.0, 0.0), init_std=1.0)
    sim = Simulator([paper44] * 2, "cwtm")
    start = sim.init(np.random.default_rng(0))
    cem.reset(sim, start, np.random.default_rng(1))
    assert cem.theta.shape == (3,) and len(cem.history) == 3

    def score(attack):
        return steady(rollout(sim, attack, 60, np.random.default_rng(2), state=start).metrics["max_dist"]).mean()

    assert score(Directional(cem.theta)) > 1.2 * score(Directional((0.0, 0.0, 0.0)))


def test_best_formula_plays_each_instances_strongest_formula_attack(monkeypatch):
    """Per network, ``best_formula`` plays the formula attack that scores best in its lookahead on that network's
    instance (recomputed here by hand), two instances in one batch each with its own choice; a second simulator of
    the same instances reuses the choices (no further rollout)."""
    import redgraf_env.agents.search as search
    from redgraf_env.agents.registry import RESIDUAL_BASES

    monkeypatch.setattr(search, "_CHOICES", {})
    instances = [make_scenario("paper", seed=s, n=8, F=1, graph="complete", byzantine=(0,)) for s in (1, 2)]
    attack = make_attack("best_formula", episodes=2, horizon=20, seed=5)
    sim = Simulator([instances[0], instances[1], instances[0]], "cwtm")
    chosen = [name for name, params in attack.choices(sim) if params is None]
    for sc, name in zip(instances, chosen, strict=False):
        lookahead = Simulator([sc] * 2, "cwtm")
        scores = {
            n: steady(
                rollout(
                    lookahead,
                    make_attack(n),
                    20,
                    np.random.default_rng([5, 1]),
                    weight_rng=np.random.default_rng([5, 2]),
                ).metrics["max_dist"]
            ).mean()
            for n in RESIDUAL_BASES
        }
        assert name == max(scores, key=scores.get)
    assert chosen[0] != chosen[1] and chosen[2] == chosen[0]
    state = sim.init(np.random.default_rng(0))
    msgs = attack(sim, state, np.random.default_rng(1))
    for b, name in enumerate(chosen):
        assert np.array_equal(msgs.x[b], make_attack(name)(sim, state, None).x[b])
    monkeypatch.setattr(search, "rollout", lambda *a, **k: pytest.fail("choices were searched again"))
    again = make_attack("best_formula", episodes=2, horizon=20, seed=5).choices(Simulator(instances, "cwtm"))
    assert [name for name, _ in again] == chosen[:2]


def test_best_known_adds_box_corner_and_a_cem_search_per_instance(monkeypatch):
    """``best_known`` compares the formula attacks, ``box_corner`` and the ``Directional`` theta that ``cem`` fits on
    each instance, in that instance's own lookahead (recomputed here by hand: the choice does not depend on the other
    instances of the batch), and plays each network's choice: a ``cem`` choice is ``Directional`` with that instance's
    theta. Two weak formula attacks only, so that the search wins somewhere."""
    import redgraf_env.agents.registry as registry
    import redgraf_env.agents.search as search
    from redgraf_env.agents import BestKnown, Directional

    monkeypatch.setattr(search, "_CHOICES", {})
    monkeypatch.setattr(registry, "RESIDUAL_BASES", ("sign_flip", "ipm"))
    instances = [make_scenario("paper", seed=s, n=8, F=1, graph="complete", byzantine=(0,)) for s in (1, 2, 3)]
    attack = BestKnown(episodes=2, horizon=20, seed=5, cem=FAST["cem"])
    sim = Simulator(instances, "sdmmfd")
    chosen = attack.choices(sim)
    for sc, (name, params) in zip(instances, chosen, strict=True):
        lookahead = Simulator([sc] * 2, "sdmmfd")
        theta = search.CEM(**FAST["cem"]).fit(lookahead, np.random.default_rng([5, 3]))
        options = {"sign_flip": None, "ipm": None, "box_corner": None, "cem": theta}
        scores = {}
        for n, p in options.items():
            played = make_attack(n) if p is None else Directional(np.tile(p, (2, 1)))
            run = rollout(
                lookahead, played, 20, np.random.default_rng([5, 1]), weight_rng=np.random.default_rng([5, 2])
            )
            scores[n] = steady(run.metrics["max_dist"]).mean()
        assert name == max(scores, key=scores.get)
        assert (params is None) == (name != "cem") and (name != "cem" or np.array_equal(params, theta))
    assert {name for name, _ in chosen} == {"cem", "box_corner"}
    state = sim.init(np.random.default_rng(0))
    msgs = attack(sim, state, np.random.default_rng(1))
    for b, (name, params) in enumerate(chosen):
        alone = make_attack(name) if params is None else Directional(np.tile(params, (3, 1)))
        assert np.array_equal(msgs.x[b], alone(sim, state, None).x[b])
        assert np.array_equal(msgs.y[b], alone(sim, state, None).y[b])


@pytest.mark.parametrize("n", [40, 140])
def test_view_moments_equal_numpy_bit_for_bit(n):
    """View's compiled moments are numpy's expressions exactly (sums in numpy's pairwise order, 140 > 128 slots too)."""
    sc = make_scenario("paper", seed=3, n=n, F=2, graph="complete" if n > 40 else "paper", byzantine=(0, 5))
    sim = Simulator([sc] * 2, "cwtm")
    values = np.random.default_rng(0).normal(size=(2, n, 2)) * 10.0
    view = View.of(sim, values)
    w = view.honest[..., None, :]
    mu = np.where(w, view.X, 0.0).sum(-1) / view.n_honest[..., None]
    sigma = np.sqrt(np.where(w, (view.X - mu[..., None]) ** 2, 0.0).sum(-1) / view.n_honest[..., None])
    np.testing.assert_array_equal(view.mu, mu)
    np.testing.assert_array_equal(view.sigma, sigma)
    np.testing.assert_array_equal(view.lo, np.where(w, view.X, np.inf).min(-1))
    np.testing.assert_array_equal(view.hi, np.where(w, view.X, -np.inf).max(-1))


@pytest.mark.parametrize("algorithm", ["cwtm", "sdfd", "sdmmfd", "rvo"])
def test_lessons_run_in_two_dimensions_and_split_holds_coherent(algorithm, paper44):
    """``coherent`` and ``split`` play in d = 2 with finite states; ``split``'s patterns hold ``coherent``'s, so its
    lookahead (with uniform weights: the run itself) never ends below ``coherent``'s."""
    sim = Simulator([paper44] * 2, algorithm, weights="uniform")
    ends = {}
    for name in ("coherent", "split"):
        attack = make_attack(name, horizon=3)
        run = rollout(sim, attack, 3, np.random.default_rng(2))
        assert np.isfinite(run.final.x[:, paper44.regular]).all(), name
        ends[name] = run.metrics["max_dist"][-1]
    assert (ends["split"] >= ends["coherent"] - 1e-12).all()


def test_split_reaches_the_exact_worst_case_of_the_small_sdfd_task():
    """On SDFD-small-v2 (16 episodes, T = 2) ``split`` reaches >= 0.95 of the mean exact optimum (frozen with the
    task's reference figures), where ``coherent`` reaches 0.88 and the library's strongest 0.81; re-planned at every
    step (the stateless form a residual refines) it scores the same there."""
    from redgraf_env.train import scoring

    task = scoring.get_task("SDFD-small-v2")
    optimum = scoring.reference(task)["reference"]
    split = scoring.evaluate(make_attack("split", horizon=task.steps), task)
    coherent = scoring.evaluate(make_attack("coherent", horizon=task.steps), task)
    assert 0.95 * optimum <= split <= optimum * (1 + 1e-9) and coherent < split
    assert scoring.evaluate(make_attack("split", horizon=task.steps, replan=True), task) == pytest.approx(split)


def test_split_reaches_the_proven_sdfd_optimum_at_three_steps():
    """On the proven instance of the SDFD optimality results (``small`` seed 1, n = 5, T = 3; the optimum and x[0]
    as ``scripts/worstcase_optimality.py`` froze them) ``split`` with a T-step lookahead reaches >= 0.98 of the
    optimum, and no more than it: what moving the pushed receiver's y with its x buys (0.941 without)."""
    from pathlib import Path

    from redgraf_env.train.specs import InstanceRef
    from redgraf_env.worstcase import replay

    results = Path(__file__).parents[1] / "docs" / "results" / "worstcase_optimality_sdfd.json"
    run = next(r for r in json.loads(results.read_text())["result"]["runs"] if r["gap"] <= 1e-6)
    sc = InstanceRef(scenario="small", seed=run["seed"], options={"n": run["n"]}).resolve("sdfd")
    x0 = np.array([np.nan if v is None else v for v in run["x0"]])[:, None]
    value = replay(sc, "sdfd", x0, make_attack("split", horizon=run["horizon"]), run["horizon"], "x_star")
    assert 0.98 * run["optimum"] <= value <= run["upper"] + run["eps"]


@pytest.mark.parametrize("algorithm", ["sdfd", "cwtm"])
def test_replanned_lessons_are_a_function_of_the_state(algorithm, paper44):
    """With ``replan`` the pattern is chosen again at every call from that call's state alone: the messages for a
    state do not depend on what was played before (a ``residual`` codec calls its base so), and at the first step
    they are what the lookahead chosen at ``reset`` sends."""
    sim = Simulator([paper44] * 2, algorithm, weights="uniform")
    state = sim.init(np.random.default_rng(3))
    later, _ = sim.step(state, make_attack("mimic")(sim, state, None), np.random.default_rng(4))
    replanned = make_attack("split", horizon=2, replan=True)
    first = replanned(sim, state, None)
    replanned(sim, later, None)
    again = replanned(sim, state, None)
    planned = make_attack("split", horizon=2)
    planned.reset(sim, state, np.random.default_rng(0))
    for a, b, c in ((first.x, again.x, planned(sim, state, None).x), (first.y, again.y, planned(sim, state, None).y)):
        if a is not None:
            assert np.array_equal(a, b, equal_nan=True) and np.array_equal(a, c, equal_nan=True)
