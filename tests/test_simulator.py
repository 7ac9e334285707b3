import importlib.metadata
import json

import numpy as np
import pytest

from redgraf_env.errors import ConfigurationError
from redgraf_env.rollout import rollout
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Messages, Simulator, honest_spread, random_messages
from redgraf_env.theory import analyse
from redgraf_env.train.cli import main


def stubborn(target):
    def attack(sim, state, rng):
        shape = (sim.net.batch, sim.net.n, sim.net.max_in_degree, sim.net.d)
        msg = np.broadcast_to(target, shape).copy()
        return Messages(msg, msg if sim.has_y else None)

    return attack


@pytest.mark.parametrize("algorithm", ["cwtm", "sdfd", "sdmmfd", "rvo"])
def test_stubborn_attacker_drags_dgd_not_filters(paper44, algorithm):
    far = paper44.x_star + 50.0
    dgd = rollout(Simulator(paper44, "dgd"), stubborn(far), 150, np.random.default_rng(0))
    filt = rollout(Simulator(paper44, algorithm), stubborn(far), 150, np.random.default_rng(0))
    assert dgd.metrics["dist"][-1, 0] > 5.0
    assert filt.metrics["dist"][-1, 0] < 0.5


def test_same_seed_same_numbers(paper44):
    sim = Simulator([paper44] * 3, "sdmmfd")
    a = rollout(sim, random_messages, 40, np.random.default_rng(11), record=True)
    b = rollout(sim, random_messages, 40, np.random.default_rng(11), record=True)
    for key in a.metrics:
        assert np.array_equal(a.metrics[key], b.metrics[key])
    assert np.array_equal(a.trajectory["x"], b.trajectory["x"], equal_nan=True)
    c = rollout(sim, random_messages, 40, np.random.default_rng(12))
    assert not np.array_equal(a.metrics["dist"], c.metrics["dist"])


def test_random_attack_formula(paper44):
    sim = Simulator(paper44, "sdfd")
    state = sim.init(np.random.default_rng(0))
    msgs = random_messages(sim, state, np.random.default_rng(1))
    mid, rng_ = honest_spread(sim.net, state.x)
    byz = sim.net.byzantine_slot[0, :, 1:]
    dev = np.abs(msgs.x[0] - mid[0][:, None, :])[byz]
    half = np.broadcast_to(0.6 * rng_[0][:, None, :], msgs.x[0].shape)[byz]
    assert (dev <= half + 1e-12).all() and dev.max() > 0.5 * half.max()
    # the honest spread of receiver i covers i and its regular in-neighbours, computed by hand for one node
    i = int(np.flatnonzero(byz.any(axis=1))[0])
    members = [i] + [j for j in paper44.graph.in_neighbours(i) if paper44.regular[j]]
    vals = state.x[0, members]
    assert np.allclose(mid[0, i], (vals.min(0) + vals.max(0)) / 2)
    assert np.allclose(rng_[0, i], vals.max(0) - vals.min(0))


def test_batch_rows_are_independent(paper44):
    one = Simulator(paper44, "cwtm", weights="uniform")
    many = Simulator([paper44] * 4, "cwtm", weights="uniform")
    state = many.init(np.random.default_rng(3))
    msgs = random_messages(many, state, np.random.default_rng(4))
    nxt, _ = many.step(state, msgs, None)
    for b in range(4):
        single = type(state)(state.x[b : b + 1], None, 0)
        ref, _ = one.step(single, Messages(msgs.x[b : b + 1]), None)
        assert np.allclose(ref.x, nxt.x[b : b + 1], equal_nan=True)


def test_isotropic_states_stay_within_theory_bounds():
    sc = make_scenario("isotropic", seed=2)
    for alg in ["cwtm", "sdfd", "sdmmfd", "rvo"]:
        sim = Simulator([sc] * 2, alg)
        run = rollout(sim, random_messages, 120, np.random.default_rng(5))
        y_inf = run.final.y[:, sc.regular].mean(axis=(0, 1)) if sim.has_y else None
        th = analyse(sc, alg, y_inf=y_inf)
        assert run.metrics["max_dist_xc"][-20:].max() <= th.R_star
        assert run.metrics["max_dist"][-20:].max() <= th.two_R_star
        assert np.isfinite(run.gamma).all()


def test_reproduce_cli_json_and_trace(tmp_path):
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "reproduce",
                "--steps",
                "15",
                "--rounds",
                "2",
                "--alpha",
                "0.02,0.04",
                "--json",
                str(out),
                "--out",
                str(tmp_path / "fig"),
                "--trace",
                str(tmp_path / "trace"),
                "--algorithms",
                "sdmmfd,cwtm,rvo,dgd",
            ]
        )
        == 0
    )
    payload = json.loads(out.read_text())
    assert set(payload["results"]) == {"0.02", "0.04"}
    for alg in ["sdmmfd", "cwtm", "rvo", "dgd"]:
        for metric in ["dist", "gap", "diameter"]:
            assert set(payload["results"]["0.04"][alg][metric]) == {"mean", "std"}
    assert set(payload["min_local"]) == {"dist", "gap"}
    assert (tmp_path / "fig" / "reproduce_alpha0.04.png").stat().st_size > 10_000
    tr = np.load(tmp_path / "trace" / "sdmmfd.npz")
    n = tr["adjacency"].shape[0]
    assert tr["x"].shape == (16, n, 2) and tr["y"].shape == (16, n, 2)
    assert tr["msg_x"].shape == (15, n, n, 2) and tr["msg_y"].shape == (15, n, n, 2)
    byz = tr["byzantine"]
    assert np.isnan(tr["x"][:, byz]).all() and np.isfinite(tr["x"][:, ~byz]).all()
    sent = ~np.isnan(tr["msg_x"][0, :, :, 0])
    assert np.array_equal(sent, (tr["adjacency"] == 1) & byz[None, :] & ~byz[:, None])
    assert float(tr["alpha"]) == 0.02 and str(tr["algorithm"]) == "sdmmfd"
    assert "y" not in np.load(tmp_path / "trace" / "cwtm.npz")


def test_bench_cli_json(tmp_path):
    out = tmp_path / "b.json"
    assert main(["bench", "--algorithms", "cwtm", "--batch", "1,4", "--repeats", "1", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    rows = payload["results"]
    assert [(r["algorithm"], r["batch"]) for r in rows] == [("cwtm", 1), ("cwtm", 4)]
    assert all(r["env_steps_per_s"] > 0 for r in rows)
    assert payload["provenance"]["packages"]["numba"] == importlib.metadata.version("numba")  # speed depends on it


def test_rvo_reports_fallbacks_and_checks_in_degree():
    sc = make_scenario("paper", seed=3, n=12, F=2, graph="complete", byzantine=(0, 5))
    sim = Simulator(sc, "rvo")
    state = sim.init(np.random.default_rng(0))
    _, info = sim.step(state, random_messages(sim, state, np.random.default_rng(1)), np.random.default_rng(2))
    assert info["fallback"][0] == 0
    sparse = make_scenario("paper", seed=3, n=12, F=2, graph="circulant", graph_r=2, byzantine=(0,))
    with pytest.raises(ConfigurationError, match=r"RVO's safe region.*\(d\+1\)F = 6"):
        Simulator(sparse, "rvo")
