"""The wider field's aggregators: hand-computed values, their guarantees under adversarial values (hypothesis), and
the simulator running them on hostile messages."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redgraf_env.aggregators import (
    clip_radius,
    clipped_step,
    cw_median,
    geometric_median,
    ios_keep,
    krum,
    krum_scores,
    multi_krum,
)
from redgraf_env.algorithms import CCLIP_ITERATIONS, get_algorithm
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Messages, Simulator
from redgraf_env.theory import analyse

AGGREGATORS = ("cwmed", "krum", "multikrum", "geomed", "cclip", "scclip", "ios")
LINE = np.array([[[0.0, 1.0, 2.0, 3.0, 10.0]]])  # (1, d=1, M=5): own value 0, one outlier at 10
ALL = np.ones((1, 5), dtype=bool)


def test_hand_computed_values():
    assert cw_median(ALL, LINE)[0, 0] == 2.0
    assert cw_median(np.array([[True, True, True, True, False]]), LINE)[0, 0] == 1.5  # even count: the middle two
    # Krum, F = 1: n - F - 2 = 2 nearest: 0 -> 1 + 4, 1 -> 1 + 1, 2 -> 1 + 1, 3 -> 1 + 4, 10 -> 49 + 64
    np.testing.assert_array_equal(krum_scores(ALL, LINE, 1), [[5.0, 2.0, 2.0, 5.0, 113.0]])
    assert krum(ALL, LINE, 1)[0, 0] == 1.0  # the lowest slot among the tied least scores
    np.testing.assert_array_equal(multi_krum(ALL, LINE, 1), [[True, True, True, True, False]])
    np.testing.assert_allclose(geometric_median(ALL, LINE), [[2.0]], atol=1e-6)  # in 1-D: the median
    square = np.array([[[0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0]]])
    np.testing.assert_allclose(geometric_median(np.ones((1, 4), bool), square), [[0.5, 0.5]], atol=1e-9)
    tau = clip_radius(ALL, LINE, 1)  # distances from the own value 0: 0, 1, 2, 3, 10; the 2nd largest
    assert tau[0] == 3.0
    v = LINE[..., 0]
    for expected in (1.8, 2.16, 2.232):  # uniform centred clipping: v + mean(clip(x_j - v, 3)), three times
        v = clipped_step(ALL, LINE, v, tau)
        np.testing.assert_allclose(v, [[expected]])
    w = np.ones((1, 5))
    np.testing.assert_array_equal(ios_keep(ALL, LINE, 1, w), [[True, True, True, True, False]])  # mean 3.2: drop 10
    np.testing.assert_array_equal(ios_keep(ALL, LINE, 2, w), [[True, True, True, False, False]])  # then 3 (own kept)


def test_registered_without_a_bound():
    sc = make_scenario("paper", 44)
    for name in AGGREGATORS:
        alg = get_algorithm(name)
        assert not alg.has_y and alg.gamma is None and alg.robustness_needed is None
        assert analyse(sc, name).R_star is None
        alg.check(sc)  # the paper's graph has the in-degree every one of them needs


@st.composite
def received(draw, min_n_extra: int = 0):
    """A multiset with F Byzantine values at adversarial places: n >= 2F + 1 + min_n_extra values in d dimensions,
    the own value (slot 0) and the regular ones in [-1, 1]^d, the last F Byzantine."""
    f = draw(st.integers(1, 3))
    d = draw(st.integers(1, 3))
    n = draw(st.integers(2 * f + 1 + min_n_extra, 2 * f + 6 + min_n_extra))
    honest = np.array(
        draw(st.lists(st.lists(st.floats(-1, 1), min_size=d, max_size=d), min_size=n - f, max_size=n - f))
    )
    extreme = st.sampled_from([1e15, -1e15, 1e8, -1e8, 1.0, -1.0, 0.0])
    byz = np.array(
        draw(
            st.lists(
                st.lists(st.one_of(extreme, st.floats(-1e15, 1e15)), min_size=d, max_size=d), min_size=f, max_size=f
            )
        )
    )
    X = np.concatenate([honest, byz]).T[None]  # (1, d, n)
    return X, np.ones((1, n), dtype=bool), f, honest


@settings(max_examples=200, deadline=None)
@given(received())
def test_median_and_clipping_guarantees(case):
    X, V, f, honest = case
    med = cw_median(V, X)[0]
    assert np.all(med >= honest.min(axis=0) - 1e-12) and np.all(med <= honest.max(axis=0) + 1e-12)
    reach = np.linalg.norm(honest - honest[0], axis=1).max()  # the farthest regular value from the own one
    once = clipped_step(V, X, X[..., 0], clip_radius(V, X, f), np.random.default_rng(0))[0]
    assert np.linalg.norm(once - honest[0]) <= reach * (1 + 1e-9) + 1e-12  # self-centred clipping
    v = X[..., 0]
    tau = clip_radius(V, X, f)
    for _ in range(CCLIP_ITERATIONS):
        v = clipped_step(V, X, v, tau)
    assert np.linalg.norm(v[0] - honest[0]) <= CCLIP_ITERATIONS * reach * (1 + 1e-9) + 1e-12


@settings(max_examples=200, deadline=None)
@given(received())
def test_geometric_median_breakdown_bound(case):
    X, V, f, honest = case
    n = V.shape[-1]
    z = geometric_median(V, X)[0]
    radius = np.linalg.norm(honest - honest[0], axis=1).max()
    bound = 2 * (n - f) / (n - 2 * f) * radius
    assert np.isfinite(z).all() and np.linalg.norm(z - honest[0]) <= bound * (1 + 1e-6) + 1e-6


@settings(max_examples=200, deadline=None)
@given(received(min_n_extra=2))
def test_krum_and_ios_choose_among_the_values_and_drop_far_outliers(case):
    X, V, f, _ = case
    n = V.shape[-1]
    chosen = krum(V, X, f)[0]
    assert any(np.array_equal(chosen, X[0, :, j]) for j in range(n))
    assert multi_krum(V, X, f).sum() == n - f
    kept = ios_keep(V, X, f, np.ones((1, n)))
    assert kept[0, 0] and kept.sum() == n - f
    far = X.copy()
    far[0, :, n - f :] = 1e12  # every Byzantine value far outside the regular cube
    assert np.abs(krum(V, far, f)).max() <= 1.0
    assert not multi_krum(V, far, f)[0, n - f :].any() and not ios_keep(V, far, f, np.ones((1, n)))[0, n - f :].any()


@pytest.mark.parametrize("name", AGGREGATORS)
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf, 1e300, -1e300])
def test_simulator_runs_each_aggregator_on_hostile_messages(name, value):
    sim = Simulator([make_scenario("paper", 44)] * 2, name)
    rng = np.random.default_rng(0)
    state = sim.init(rng)
    hostile = np.full((2, sim.net.n, sim.net.max_in_degree, sim.net.d), value)
    for _ in range(3):
        state, _ = sim.step(state, Messages(hostile), rng)
    regular = state.x[sim.net.regular]
    assert np.isfinite(regular).all() and np.abs(regular).max() < 1e6


def test_compare_command_ranks_the_algorithms(tmp_path):
    from redgraf_env.train.cli import main

    js, plot = tmp_path / "c.json", tmp_path / "plots"
    args = ["compare", "--algorithms", "cwtm,krum,dgd", "--attack", "none,random,dissensus", "--episodes", "2"]
    assert main([*args, "--steps", "40", "--json", str(js), "--plot", str(plot)]) == 0
    import json

    payload = json.loads(js.read_text())
    rows = payload["algorithms"]
    worst = {a: max(r["attacks"].values()) for a, r in rows.items()}
    assert payload["ranking"] == sorted(worst, key=worst.get) and payload["ranking"][-1] == "dgd"  # unfiltered: last
    assert all(rows[a]["worst"] == worst[a] for a in rows) and rows["krum"]["bound"] == "no bound"
    assert (plot / "compare.png").stat().st_size > 0


def test_compare_records_an_attack_under_which_the_states_diverge(monkeypatch):
    """DGD filters nothing, so an attack can make its states diverge (``line_search`` does on ``two_cliques`` at the
    default 300 steps): ``redgraf compare`` records that attack as the algorithm's worst case (inf, null in the JSON)
    instead of failing; for the paper's filters, and everywhere else (``redgraf attack``, ``redgraf stress``), a
    divergence stays an error."""
    import json

    import redgraf_env.train.attack as attack_module
    from redgraf_env.errors import RunFailedError
    from redgraf_env.io import to_json
    from redgraf_env.train.compare import compare
    from redgraf_env.train.specs import InstanceRef, Protocol

    real = attack_module.evaluate

    def diverging(sc, algorithm, attack, *args, **kwargs):
        if algorithm == "dgd" and attack.name == "dissensus":
            raise RunFailedError("the regular states diverged at step 3")
        return real(sc, algorithm, attack, *args, **kwargs)

    monkeypatch.setattr(attack_module, "evaluate", diverging)
    payload = compare(InstanceRef("two_cliques"), Protocol(2, 20), ["krum", "dgd"], ["none", "random", "dissensus"])
    row = payload["algorithms"]["dgd"]
    assert row["diverged"] == {"dissensus": "the regular states diverged at step 3"}
    assert row["worst_attack"] == "dissensus" and row["worst"] == float("inf") and payload["ranking"] == ["krum", "dgd"]
    assert json.loads(to_json(payload))["algorithms"]["dgd"]["attacks"]["dissensus"] is None
    assert payload["algorithms"]["krum"]["diverged"] == {}
    sc = InstanceRef("two_cliques").resolve()
    with pytest.raises(RunFailedError):
        attack_module.run_attacks(sc, "dgd", ["dissensus"], 2, 20)
    real_diverging = diverging

    def every_rule_diverges(sc, algorithm, attack, *args, **kwargs):  # a paper filter diverging is a bug, not a row
        return real_diverging(sc, "dgd" if algorithm == "cwtm" else algorithm, attack, *args, **kwargs)

    monkeypatch.setattr(attack_module, "evaluate", every_rule_diverges)
    with pytest.raises(RunFailedError):
        compare(InstanceRef("paper"), Protocol(2, 20), ["cwtm"], ["none", "dissensus"])
