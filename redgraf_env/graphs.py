"""Communication graphs, their generators, and the placement of the Byzantine set.

A graph on ``N`` nodes is stored as a boolean adjacency matrix ``A`` with ``A[i, j]`` true when node ``j`` can send to
node ``i`` (the edge ``(v_j, v_i)`` of the paper), so row ``i`` is the in-neighbour set ``N_i^in`` and column ``j`` the
out-neighbour set ``N_j^out``. The diagonal is always false. Every generator takes a ``numpy.random.Generator`` so that
all randomness flows from one seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from redgraf_env.errors import ConfigurationError


@dataclass(frozen=True, eq=False)
class Graph:
    """A directed graph given by its in-neighbour adjacency matrix (``adjacency[i, j]``: ``j -> i``)."""

    adjacency: np.ndarray

    def __post_init__(self) -> None:
        a = np.asarray(self.adjacency, dtype=bool)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ConfigurationError(f"adjacency must be a square N x N matrix, got shape {a.shape}")
        a = a.copy()
        np.fill_diagonal(a, False)
        a.setflags(write=False)
        object.__setattr__(self, "adjacency", a)

    @property
    def n(self) -> int:
        return self.adjacency.shape[0]

    @property
    def in_degree(self) -> np.ndarray:
        return self.adjacency.sum(axis=1)

    @property
    def out_degree(self) -> np.ndarray:
        return self.adjacency.sum(axis=0)

    @property
    def undirected(self) -> bool:
        return bool(np.array_equal(self.adjacency, self.adjacency.T))

    def in_neighbours(self, i: int) -> np.ndarray:
        return np.flatnonzero(self.adjacency[i])

    def out_neighbours(self, j: int) -> np.ndarray:
        return np.flatnonzero(self.adjacency[:, j])

    def permuted(self, perm: np.ndarray) -> Graph:
        """Relabel node ``perm[k]`` as ``k``."""
        return Graph(self.adjacency[np.ix_(perm, perm)])


def _undirected(edges: np.ndarray) -> Graph:
    return Graph(edges | edges.T)


def complete_graph(n: int) -> Graph:
    """K_n, which is ceil(n/2)-robust."""
    return Graph(np.ones((n, n), dtype=bool))


def circulant_graph(n: int, offsets: tuple[int, ...] | int) -> Graph:
    """Undirected circulant graph: node i is linked to i +- o (mod n) for every offset o (an int k means 1..k)."""
    offs = range(1, offsets + 1) if isinstance(offsets, int) else offsets
    a = np.zeros((n, n), dtype=bool)
    idx = np.arange(n)
    for o in offs:
        a[idx, (idx + o) % n] = True
    return _undirected(a)


def torus_graph(n: int, k: int = 1) -> Graph:
    """The side x side torus grid (n = side^2), node (r, c) linked to every node within Chebyshev distance k (wrapping
    around): k = 1 gives the 8 neighbours of the Moore neighbourhood. Every cut is local, so robustness is low."""
    side = math.isqrt(n)
    if side * side != n or not 1 <= k < side / 2:
        raise ConfigurationError(f"a torus needs n = side^2 and 1 <= k < side / 2, got n = {n}, k = {k}")
    r, c = np.divmod(np.arange(n), side)
    dr = np.abs(r[:, None] - r[None, :])
    dc = np.abs(c[:, None] - c[None, :])
    return Graph(np.maximum(np.minimum(dr, side - dr), np.minimum(dc, side - dc)) <= k)


def two_cliques_graph(n: int, bridges: int) -> Graph:
    """Two cliques on nodes [0, n/2) and [n/2, n) joined by ``bridges`` disjoint edges (i, n/2 + i): the bottleneck
    of the decentralised-learning literature (ClippedGossip's ``dissensus`` attack matters most there)."""
    half = n // 2
    if n % 2 or not 1 <= bridges <= half:
        raise ConfigurationError(f"two cliques need an even n and 1 <= bridges <= n/2, got n = {n}, {bridges}")
    side = np.arange(n) < half
    a = side[:, None] == side[None, :]
    idx = np.arange(bridges)
    a[idx, half + idx] = True
    return _undirected(a)


def dumbbell_graph(n: int, bridge: int) -> Graph:
    """Two cliques of (n - bridge) / 2 nodes and ``bridge`` bridge nodes (the last ones), each linked to every node:
    the cliques talk only through the bridge, so with the bridge Byzantine the regular graph is disconnected."""
    if (n - bridge) % 2 or not 1 <= bridge < n - 2:
        raise ConfigurationError(f"a dumbbell needs n - bridge even and >= 2, got n = {n}, bridge = {bridge}")
    half = (n - bridge) // 2
    group = np.minimum(np.arange(n) // half, 2)  # 0, 1: the cliques; 2: the bridge
    a = (group[:, None] == group[None, :]) | (group[:, None] == 2) | (group[None, :] == 2)
    return Graph(a)


def erdos_renyi_graph(n: int, p: float, rng: np.random.Generator, directed: bool = False) -> Graph:
    """G(n, p): every ordered (directed) or unordered (undirected) pair is an edge with probability p."""
    draw = rng.random((n, n)) < p
    return Graph(draw) if directed else _undirected(np.triu(draw, 1))


def preferential_attachment_graph(n: int, r: int, rng: np.random.Generator, directed: bool = False) -> Graph:
    """LeBlanc et al.'s r-robust preferential-attachment construction.

    Start from the complete graph on 2r-1 nodes (which is r-robust); every new node receives edges from r distinct
    existing nodes drawn with probability proportional to their current degree (and, when undirected, sends back to
    them). Adding a node with r in-neighbours from an r-robust graph keeps it r-robust, so the result is r-robust.
    """
    base = 2 * r - 1
    if n < base:
        raise ConfigurationError(f"preferential attachment with r={r} needs n >= 2r-1 = {base}, got n={n}")
    a = np.zeros((n, n), dtype=bool)
    a[:base, :base] = True
    np.fill_diagonal(a, False)
    for v in range(base, n):
        degree = a[:v, :v].sum(axis=0) + a[:v, :v].sum(axis=1)
        senders = rng.choice(v, size=r, replace=False, p=degree / degree.sum())
        a[v, senders] = True
        if not directed:
            a[senders, v] = True
    return Graph(a)


def paper_graph(n: int, r: int, rng: np.random.Generator, p_extra: float = 0.4) -> Graph:
    """The construction of the paper's experiment (Section 6, ``11-robust`` for r = 11).

    A base of 2r-1 nodes in which nodes 0..r-1 link to all of the base and nodes r..2r-2 link only to 0..r-1; nodes
    2r-1..n-1 each join undirected to r random earlier nodes; every other pair then gets an extra undirected edge with
    probability ``p_extra``; finally the labels are permuted. Without the extra edges the result is exactly r-robust.
    """
    base = 2 * r - 1
    if n < base:
        raise ConfigurationError(f"the paper's graph with r={r} needs n >= 2r-1 = {base}, got n={n}")
    a = np.zeros((n, n), dtype=bool)
    a[:r, :base] = True
    a[:base, :r] = True
    for v in range(base, n):
        a[v, rng.choice(v, size=r, replace=False)] = True
    a = np.triu(a | a.T, 1)
    extra = np.triu(rng.random((n, n)) < p_extra, 1)
    return _undirected(a | extra).permuted(rng.permutation(n))


def byzantine_in_counts(graph: Graph, byzantine: np.ndarray) -> np.ndarray:
    """|N_i^in ∩ V_B| for every node i."""
    return graph.adjacency[:, np.asarray(byzantine, dtype=bool)].sum(axis=1)


def check_f_local(graph: Graph, byzantine: np.ndarray, f: int) -> None:
    """Raise unless the Byzantine set is F-local: every regular node has at most F Byzantine in-neighbours."""
    byz = np.asarray(byzantine, dtype=bool)
    counts = byzantine_in_counts(graph, byz)
    bad = np.flatnonzero(~byz & (counts > f))
    if bad.size:
        i = int(bad[0])
        senders = [int(j) for j in graph.in_neighbours(i) if byz[j]]
        raise ConfigurationError(
            f"the Byzantine set is not {f}-local: regular node {i} has {int(counts[i])} Byzantine in-neighbours "
            f"{senders}, but the F-local model (Assumption 'asm: robust') allows at most F = {f}"
        )


def greedy_f_local(graph: Graph, f: int, rng: np.random.Generator, max_count: int | None = None) -> np.ndarray:
    """A maximal F-local Byzantine set built greedily over a random node order.

    A node joins when, with it, every node still regular has at most F Byzantine in-neighbours (the joining node's
    own in-neighbours no longer count: Byzantine nodes are not constrained). Returns a boolean mask.
    """
    byz = np.zeros(graph.n, dtype=bool)
    counts = np.zeros(graph.n, dtype=int)
    for v in rng.permutation(graph.n):
        if max_count is not None and byz.sum() >= max_count:
            break
        new_counts = counts + graph.adjacency[:, v]
        regular_after = ~byz
        regular_after[v] = False
        if np.all(new_counts[regular_after] <= f):
            byz[v] = True
            counts = new_counts
    return byz
