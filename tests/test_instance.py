"""Bring your own instance: validation, the .npz round trip, every entry point, and the authors' own instance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from redgraf_env.agents.envs import make_vec_env
from redgraf_env.errors import ConfigurationError
from redgraf_env.instance import (
    adjacency_from_edges,
    from_arrays,
    load_instance,
    load_reference,
    resolve_scenario,
    save_instance,
)
from redgraf_env.simulator import Simulator
from redgraf_env.train.attack import attack as run_attack
from redgraf_env.train.cli import main
from redgraf_env.train.reproduce import reproduce
from redgraf_env.train.specs import InstanceRef, Protocol

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "data" / "reference_seed44_alpha0.04.npz"
needs_reference = pytest.mark.skipif(not REFERENCE.exists(), reason="shared/data is not beside this checkout")


def arrays(small):
    """The ``small`` fixture's instance as plain arrays."""
    return dict(
        adjacency=small.graph.adjacency.astype(float),
        byzantine=np.flatnonzero(small.byzantine),
        Q=small.functions.Q,
        b=small.functions.b,
        alpha=small.alpha,
    )


@needs_reference
def test_reference_instance_matches_the_authors_optimum():
    sc = load_instance(REFERENCE)
    with np.load(REFERENCE) as ref:
        assert np.flatnonzero(sc.byzantine).tolist() == ref["byzantine"].tolist() == [26, 34]
        assert sc.F == 2 and sc.alpha == 0.04 and sc.x0.shape == (24, 40, 2)
        np.testing.assert_allclose(sc.x_star, ref["x_star"], rtol=0, atol=1e-12)
        assert abs(sc.f_star - float(ref["f_star"])) <= 1e-12
        assert abs(sc.min_local["dist"] - float(ref["bench_dist"])) <= 1e-12
        np.testing.assert_allclose(sc.local_minimisers, ref["minimizers"], rtol=0, atol=1e-12)
        assert not sc.graph.adjacency.diagonal().any()  # the file's self-loops are ignored


@needs_reference
@pytest.mark.slow
def test_our_means_lie_within_the_authors_spread_on_their_instance():
    """32 rounds from their own initial states: for every filter and metric our mean at k = 300 lies inside the
    10th-90th percentile range of their 24 rounds."""
    payload = reproduce(
        InstanceRef(instance=REFERENCE), [0.04], rounds=32, algorithms=["sdmmfd", "sdfd", "cwtm"]
    ).payload
    compared = payload["reference"]["0.04"]
    assert set(compared) == {"sdmmfd", "sdfd", "cwtm"}
    for alg, c in compared.items():
        assert c["k"] == 300
        for metric in ("dist", "gap", "diameter"):
            assert c[metric]["within_their_10_90"], (alg, metric, c[metric])
    assert payload["settings"]["initial_states"] == "from the instance"


def test_round_trip_keeps_everything(small, tmp_path):
    x0 = np.random.default_rng(0).uniform(-1, 1, (3, small.n, small.d))
    sc = from_arrays(**arrays(small), x0=x0, F=1, name="mine")
    path = save_instance(sc, tmp_path / "mine.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["mine.npz"]  # no temporary file left behind
    back = load_instance(path)
    assert back.name == "mine" and back.F == 1 and back.alpha == small.alpha
    assert np.array_equal(back.graph.adjacency, small.graph.adjacency)
    assert np.array_equal(back.byzantine, small.byzantine)
    np.testing.assert_array_equal(back.functions.Q, small.functions.Q)
    np.testing.assert_array_equal(back.x0, sc.x0)
    assert np.isnan(back.x0[:, small.byzantine]).all()  # Byzantine rows hold no state
    np.testing.assert_array_equal(back.x_star, small.x_star)
    assert load_reference(path) is None


def test_edge_list_and_inferred_f(small, tmp_path):
    a = small.graph.adjacency
    receivers, senders = np.nonzero(a)
    assert np.array_equal(adjacency_from_edges(np.stack([senders, receivers], 1), small.n), a)
    kw = arrays(small)
    del kw["adjacency"]
    np.savez(tmp_path / "edges.npz", edges=np.stack([senders, receivers], 1), **kw)
    sc = load_instance(tmp_path / "edges.npz")
    assert np.array_equal(sc.graph.adjacency, a)
    assert sc.F == 1  # node 0 is the only Byzantine node, so F = 1 is the smallest for which it is F-local
    assert load_instance(tmp_path / "edges.npz", F=2).F == 2


def test_the_byzantine_set_is_given_once(small):
    sc = from_arrays(**arrays(small), F=1)
    assert sc.spec.byzantine == (0,) and np.array_equal(sc.byzantine, small.byzantine)
    with pytest.raises(ConfigurationError, match="give the Byzantine set once"):
        type(sc)(sc.spec, 0, sc.graph, np.roll(sc.byzantine, 1), sc.functions)
    with pytest.raises(ConfigurationError, match="no recipe to draw"):
        sc.spec.build(3)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(byzantine=[0, 9]), r"not all in 0\.\.7"),
        (dict(byzantine=[0, 0]), "repeat a node"),
        (dict(byzantine=[0.5]), "node indices"),
        (dict(byzantine=[0, 1, 2], F=1), "not 1-local"),
        (dict(adjacency=np.ones((8, 7))), "square"),
        (dict(b=np.zeros((7, 2))), r"Q of shape \(N, d, d\) and b of shape \(N, d\)"),
        (dict(Q=-np.tile(np.eye(2), (8, 1, 1))), "not positive definite"),
        (dict(Q=np.tile([[1.0, 0.5], [0.0, 1.0]], (8, 1, 1))), "not symmetric"),
        (dict(b=np.full((8, 2), np.nan)), "non-finite"),
        (dict(alpha=0.0), "alpha must be positive"),
        (dict(alpha=np.inf), "alpha must be positive"),
        (dict(F=0), "F must be a positive integer"),
        (dict(F=1.5), "F must be a positive integer"),
        (dict(x0=np.zeros((2, 8, 3))), "x0 must have shape"),
        (dict(x0=np.full((8, 2), np.inf)), "non-finite states of regular nodes"),
        (dict(y0=np.zeros((3, 8, 2))), "y0 must have shape"),
    ],
)
def test_bad_instances_are_explained(small, change, message):
    kw = {**arrays(small), "F": 1, **change}
    with pytest.raises(ConfigurationError, match=message):
        from_arrays(**kw)


def test_bad_files_are_explained(small, tmp_path):
    with pytest.raises(ConfigurationError, match="no instance file"):
        load_instance(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ConfigurationError, match="not a readable"):
        load_instance(tmp_path / "junk.npz")
    kw = arrays(small)
    del kw["Q"]
    np.savez(tmp_path / "partial.npz", **kw)
    with pytest.raises(ConfigurationError, match=r"lacks the instance keys \[.Q and b \(or the logistic"):
        load_instance(tmp_path / "partial.npz")
    np.savez(tmp_path / "withf.npz", F=1, **arrays(small))
    with pytest.raises(ConfigurationError, match="fixes F = 1"):
        load_instance(tmp_path / "withf.npz", F=2)
    with pytest.raises(ConfigurationError, match="drop the scenario options"):
        resolve_scenario(instance=tmp_path / "withf.npz", n=8)


def test_simulator_start_from_given_states(small):
    sim = Simulator([small] * 2, "sdmmfd")
    x0 = np.arange(small.n * small.d, dtype=float).reshape(small.n, small.d)
    state = sim.start(x0)
    assert state.x.shape == (2, small.n, small.d) and np.isnan(state.x[:, 0]).all()
    np.testing.assert_array_equal(state.x[:, 1:], np.broadcast_to(x0[1:], (2, small.n - 1, small.d)))
    np.testing.assert_array_equal(state.y[:, 1:], np.broadcast_to(small.local_minimisers[1:], state.y[:, 1:].shape))
    with pytest.raises(ConfigurationError, match="x0 must have shape"):
        sim.start(np.zeros((3, small.n, small.d)))


def test_initial_states_cycle_over_rounds(small):
    x0 = np.random.default_rng(1).normal(size=(2, small.n, small.d))
    sc = from_arrays(**arrays(small), F=1, x0=x0)
    np.testing.assert_array_equal(sc.initial_x(5)[[0, 2, 4]], np.broadcast_to(sc.x0[0], (3, small.n, small.d)))
    np.testing.assert_array_equal(sc.initial_x(5)[[1, 3]], np.broadcast_to(sc.x0[1], (2, small.n, small.d)))
    with pytest.raises(ConfigurationError, match="carries no initial states"):
        small.initial_x(2)


@pytest.mark.slow
def test_every_entry_point_takes_an_instance(small, tmp_path):
    x0 = np.random.default_rng(2).uniform(-3, 3, (2, small.n, small.d))
    path = save_instance(from_arrays(**arrays(small), F=1, x0=x0, name="tiny"), tmp_path / "tiny.npz")
    # reproduce starts from the carried states: at k = 0 the diameter is theirs
    payload = reproduce(InstanceRef(instance=path), [small.alpha], rounds=2, steps=0, algorithms=["cwtm"]).payload
    reg = x0[:, 1:]
    diam0 = np.linalg.norm(reg[:, :, None] - reg[:, None, :], axis=-1).max(axis=(1, 2))
    assert payload["results"][f"{small.alpha:g}"]["cwtm"]["diameter"]["mean"] == pytest.approx(diam0.mean())
    where = InstanceRef(instance=path, robustness_check="off")
    attack = run_attack("cwtm", where, Protocol(episodes=2, steps=10), ["random", "stealth"]).payload
    assert attack["scenario"] == "tiny" and set(attack["attacks"]) == {"random", "stealth"}
    venv = make_vec_env(2, "sdfd", instance=str(path))
    assert venv.game.fixed.sim.net.n == small.n and venv.game.n_agents == 1
    venv.reset()
    with pytest.raises(ConfigurationError, match="fixes the instance"):
        make_vec_env(2, "cwtm", instance=str(path), fresh_instances=True)
    assert main(["graph", "--instance", str(path), "--time-limit", "5"]) == 0
    out = tmp_path / "run"
    args = ["train", "--instance", str(path), "--timesteps", "64", "--out", str(out), "--no-progress"]
    args += ["--set", "n_envs=2", "--set", "hyperparams.n_steps=16", "--set", "hyperparams.batch_size=16"]
    args += ["--set", "eval.freq=32", "--set", "eval.episodes=1", "--set", "eval.steps=5"]
    assert main(args) == 0
    assert "tiny.npz" in (out / "config.yaml").read_text()
