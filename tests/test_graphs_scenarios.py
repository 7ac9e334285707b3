import numpy as np
import pytest

from redgraf_env import graphs
from redgraf_env.errors import ConfigurationError
from redgraf_env.functions import ISOTROPIC_KAPPA
from redgraf_env.instance import resolve_scenario
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Simulator


def rng(seed=0):
    return np.random.default_rng(seed)


def test_generators_shapes_and_degrees():
    assert graphs.complete_graph(6).in_degree.tolist() == [5] * 6
    c = graphs.circulant_graph(10, 2)
    assert c.undirected and c.in_degree.tolist() == [4] * 10
    pa = graphs.preferential_attachment_graph(30, 4, rng(), directed=True)
    assert not pa.undirected and pa.in_degree[7:].min() >= 4
    pu = graphs.preferential_attachment_graph(30, 4, rng())
    assert pu.undirected and pu.in_degree.min() >= 4
    er = graphs.erdos_renyi_graph(30, 0.3, rng())
    assert er.undirected and not er.adjacency.diagonal().any()


def test_paper_graph_matches_reference_shape(paper44):
    g = paper44.graph
    assert g.n == 40 and g.undirected
    assert g.in_degree.min() >= 20 and g.in_degree.max() <= 39
    assert 450 < g.adjacency.sum() // 2 < 620  # reference: about 535 edges, mean degree 26.7


def test_paper_graph_without_extra_edges_has_base_structure():
    g = graphs.paper_graph(25, 5, rng(1), p_extra=0.0)
    assert g.in_degree.min() >= 5


def test_f_local_check_names_offending_node():
    g = graphs.complete_graph(6)
    with pytest.raises(ConfigurationError, match=r"regular node \d+ has 3 Byzantine in-neighbours \[0, 1, 2\]"):
        graphs.check_f_local(g, np.array([1, 1, 1, 0, 0, 0], dtype=bool), 2)
    graphs.check_f_local(g, np.array([1, 1, 0, 0, 0, 0], dtype=bool), 2)


def test_greedy_placement_is_f_local_and_maximal(paper44):
    g, byz, f = paper44.graph, paper44.byzantine, paper44.F
    graphs.check_f_local(g, byz, f)
    assert byz.sum() == 2  # as in the reference experiment
    for v in np.flatnonzero(~byz):  # maximal: adding any regular node breaks F-locality
        trial = byz.copy()
        trial[v] = True
        with pytest.raises(ConfigurationError):
            graphs.check_f_local(g, trial, f)


def test_explicit_byzantine_list_is_validated():
    with pytest.raises(ConfigurationError, match="not 1-local"):
        make_scenario("paper", seed=0, n=8, F=1, graph="complete", byzantine=(0, 1))


def test_same_seed_same_scenario():
    a, b = make_scenario("paper", seed=7), make_scenario("paper", seed=7)
    assert np.array_equal(a.graph.adjacency, b.graph.adjacency)
    assert np.array_equal(a.byzantine, b.byzantine)
    assert np.array_equal(a.functions.Q, b.functions.Q)
    c = make_scenario("paper", seed=8)
    assert not np.array_equal(a.functions.Q, c.functions.Q)


def test_paper_functions(paper44):
    fn = paper44.functions
    assert fn.mu.min() >= 0.1 - 1e-12
    assert np.abs(fn.b).max() <= 2.5
    # x* minimises the regular average: its gradient vanishes
    grad = (fn.Q[paper44.regular] @ paper44.x_star + fn.b[paper44.regular]).sum(axis=0)
    assert np.allclose(grad, 0, atol=1e-10)
    assert np.allclose(np.einsum("nij,nj->ni", fn.Q, fn.local_minimisers) + fn.b, 0, atol=1e-10)


@pytest.mark.parametrize(("d", "kappa"), [(2, ISOTROPIC_KAPPA), (3, ISOTROPIC_KAPPA), (5, ISOTROPIC_KAPPA), (2, 20.0)])
def test_isotropic_condition_numbers(d, kappa):
    sc = make_scenario("isotropic", seed=1, d=d, kappa=kappa, alpha_fraction=1.0)  # alpha 0.8 diverges at kappa 20
    assert sc.functions.mu.min() >= 1.0 - 1e-12 and sc.functions.L.max() <= kappa + 1e-12
    assert sc.functions.L.max() > 1.0 + 0.5 * (kappa - 1.0)  # the range is used, not just its lower end


def test_step_size_as_a_fraction_of_one_over_L():
    sc = make_scenario("isotropic", seed=1, kappa=5.0, alpha_fraction=0.5)
    assert sc.alpha == pytest.approx(0.5 / sc.functions.L[sc.regular].max())
    assert sc.spec.alpha_fraction == 0.5  # the recipe is kept: another seed recomputes alpha from its own L~
    with pytest.raises(ConfigurationError, match="kappa sets the conditioning"):
        make_scenario("paper", seed=1, kappa=5.0)
    with pytest.raises(ConfigurationError, match="alpha_fraction"):
        make_scenario("isotropic", seed=1, alpha_fraction=0.0)
    assert (
        make_scenario("isotropic", seed=1).functions.Q.tobytes()
        == make_scenario("isotropic", seed=1, kappa=ISOTROPIC_KAPPA).functions.Q.tobytes()
    )


def test_too_few_in_neighbours_is_explained():
    sparse = dict(n=12, F=2, graph="circulant", graph_r=2, byzantine=(0,))  # in-degree 4
    with pytest.raises(ConfigurationError, match=r"more than 2F = 4 in-neighbours"):
        resolve_scenario("paper", 0, algorithm="cwtm", **sparse)
    sc = make_scenario("paper", seed=0, n=12, F=1, graph="circulant", graph_r=2, byzantine=(0,))
    Simulator(sc, "cwtm")  # 4 >= 2F + 1 = 3
    with pytest.raises(ConfigurationError, match=r"\(2d\+1\)F = 5"):
        Simulator(sc, "sdmmfd")


def test_unknown_options_are_explained():
    with pytest.raises(ConfigurationError, match="unknown scenario options"):
        make_scenario("paper", seed=0, bogus=1)
    with pytest.raises(ConfigurationError, match="unknown algorithm"):
        resolve_scenario("paper", 0, algorithm="median")


def test_bottleneck_topologies():
    from redgraf_env.graphs import dumbbell_graph, torus_graph, two_cliques_graph

    torus = torus_graph(36, 1)
    assert torus.undirected and (torus.in_degree == 8).all()
    assert set(torus.in_neighbours(0)) == {1, 5, 6, 7, 11, 30, 31, 35}  # (0, 0)'s Moore neighbours, wrapped
    two = two_cliques_graph(40, 2)
    assert two.undirected and two.adjacency.sum() == 2 * (2 * 20 * 19 // 2 + 2)
    assert two.adjacency[0, 20] and two.adjacency[1, 21] and not two.adjacency[2, 22]
    bell = dumbbell_graph(40, 2)
    assert (bell.in_degree[:38] == 18 + 2).all() and (bell.in_degree[38:] == 39).all()
    assert not bell.adjacency[:19, 19:38].any()  # the cliques meet only through the bridge
    sc = make_scenario("dumbbell", 44)
    assert list(np.flatnonzero(sc.byzantine)) == [38, 39]
    regular = sc.graph.adjacency[np.ix_(sc.regular, sc.regular)]
    reach = np.eye(38, dtype=bool)
    for _ in range(38):
        reach = reach | (reach.astype(int) @ regular.astype(int) > 0)
    assert not reach.all()  # the regular graph is disconnected
    from redgraf_env.agents import make_attack
    from redgraf_env.rollout import rollout

    run = rollout(Simulator([sc], "dgd"), make_attack("none"), 3, rng())  # honest twins of a named Byzantine set
    assert np.isfinite(run.metrics["max_dist"]).all()
    with pytest.raises(ConfigurationError, match="robust"):
        resolve_scenario("two_cliques", 44, algorithm="cwtm")
    for bad in (lambda: torus_graph(35), lambda: two_cliques_graph(41, 1), lambda: dumbbell_graph(41, 2)):
        with pytest.raises(ConfigurationError):
            bad()
