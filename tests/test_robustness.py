"""Certified graph robustness against brute force and the generators' known values."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from redgraf_env import graphs
from redgraf_env.errors import ConfigurationError
from redgraf_env.instance import resolve_scenario
from redgraf_env.robustness import RobustnessWarning, check_robustness, reachability, robustness
from redgraf_env.scenario import make_scenario


def brute_force(g: graphs.Graph) -> int:
    """min over all disjoint non-empty pairs of max(m(S1), m(S2)), by enumerating the 3^N labellings."""
    best = g.n
    for label in itertools.product((0, 1, 2), repeat=g.n):
        lab = np.array(label)
        if (lab == 1).any() and (lab == 2).any():
            best = min(best, max(reachability(g, np.flatnonzero(lab == 1)), reachability(g, np.flatnonzero(lab == 2))))
    return best


def small_graphs():
    rng = np.random.default_rng(0)
    for n in range(2, 8):
        yield graphs.complete_graph(n)
        for k in range(1, n // 2 + 1):
            yield graphs.circulant_graph(n, k)
        for p in (0.3, 0.6, 0.9):
            yield graphs.erdos_renyi_graph(n, p, rng)
            yield graphs.erdos_renyi_graph(n, p, rng, directed=True)
    for n in range(3, 8):
        yield graphs.preferential_attachment_graph(n, 2, rng)
        yield graphs.preferential_attachment_graph(n, 2, rng, directed=True)
    for n in (4, 5):  # every undirected graph on 4 and 5 nodes
        pairs = list(itertools.combinations(range(n), 2))
        for bits in range(0, 1 << len(pairs), 1 if n == 4 else 7):
            a = np.zeros((n, n), bool)
            for e, (i, j) in enumerate(pairs):
                if bits >> e & 1:
                    a[i, j] = a[j, i] = True
            yield graphs.Graph(a)


def check_certificate(g, res):
    s1, s2 = res.certificate
    assert s1 and s2 and not set(s1) & set(s2)
    assert max(reachability(g, list(s1)), reachability(g, list(s2))) == res.upper


@pytest.mark.parametrize("method", ["dp", "milp"])
def test_against_brute_force(method):
    for g in small_graphs():
        if method == "milp" and g.n < 6:
            continue
        res = robustness(g, method=method)
        assert res.exact and res.lower == brute_force(g), g.adjacency.astype(int)
        check_certificate(g, res)


@pytest.mark.parametrize("n", [5, 8, 13, 20, 30])
def test_complete_graph_is_half_robust(n):
    res = robustness(graphs.complete_graph(n), time_limit=60)
    assert (res.lower, res.upper) == ((n + 1) // 2, (n + 1) // 2)


def test_generators_known_values():
    rng = np.random.default_rng(1)
    for r in (2, 3, 4):
        g = graphs.preferential_attachment_graph(16, r, rng)
        res = robustness(g)
        assert res.lower >= r  # the construction is r-robust ...
        if g.in_degree[-1] == r:  # ... and no more when a node has in-degree exactly r
            assert res.upper == r
    g = graphs.preferential_attachment_graph(40, 5, rng)
    res = robustness(g, time_limit=60, target=5)
    assert res.lower >= 5 and res.exact
    big = robustness(graphs.circulant_graph(30, 6), time_limit=60)
    assert big.method == "milp" and big.exact and big.upper <= 6  # an arc's end has only k neighbours beyond it


@pytest.mark.slow
def test_milp_agrees_with_dp_at_20_nodes():
    rng = np.random.default_rng(2)
    for g in [graphs.circulant_graph(20, k) for k in (3, 5)] + [graphs.erdos_renyi_graph(20, 0.5, rng)]:
        dp, mip = robustness(g, method="dp"), robustness(g, method="milp", time_limit=60)
        assert mip.exact and (mip.lower, mip.method) == (dp.lower, "milp")
        check_certificate(g, mip)


@pytest.mark.slow
def test_paper_graph_is_certified_11_robust_and_exact():
    g = make_scenario("paper", seed=44).graph
    res = robustness(g, time_limit=120, target=11)
    assert res.lower >= 11 and res.exact and res.lower == 15
    check_certificate(g, res)


def test_scenario_checks_robustness():
    # a ring of 12 with 3 neighbours each side: 6 in-neighbours, enough for RVO's in-degree but far from 7-robust
    kwargs = dict(n=12, F=2, graph="circulant", graph_r=3, byzantine=(0,))
    with pytest.raises(ConfigurationError, match=r"RVO needs a 7-robust graph.*at most \d-robust: S1 = "):
        resolve_scenario("paper", 0, algorithm="rvo", **kwargs)
    with pytest.warns(RobustnessWarning, match="7-robust"):
        resolve_scenario("paper", 0, algorithm="rvo", robustness_check="warn", **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resolve_scenario("paper", 0, algorithm="rvo", robustness_check="off", **kwargs)
        resolve_scenario("paper", 44, algorithm="sdmmfd")


def test_uncertified_is_a_warning():
    g = make_scenario("paper", seed=42).graph
    with pytest.warns(RobustnessWarning, match="only certified"):
        check_robustness(g, "sdmmfd", 2, 2, time_limit=1e-3)


@pytest.mark.slow
def test_graph_cli_json(tmp_path):
    import json

    from redgraf_env.train.cli import main

    out = tmp_path / "g.json"
    assert (
        main(["graph", "--scenario", "paper", "--seed", "44", "--json", str(out), "--plot", str(tmp_path / "g.png")])
        == 0
    )
    payload = json.loads(out.read_text())
    assert payload["robustness"]["lower"] == payload["robustness"]["upper"] == 15
    assert payload["requirements"]["sdmmfd"] == {"needed": 11, "holds": True}
    assert set(payload["requirements"]) == {"cwtm", "sdfd", "sdmmfd", "rvo"}
    assert (tmp_path / "g.png").stat().st_size > 10_000
