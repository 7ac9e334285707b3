"""The algorithms of Section 4.3 ('subsec: existing algs') as compositions of the standard operations.

Each algorithm's ``filt`` is Step III of Algorithmic Framework 1: from the received multisets X_i[k] (and Y_i[k]) to
the filtered point x~_i[k] (and y~_i[k]). ``V`` is the mask of the slots N_i^in ∪ {v_i} that hold a usable value,
``w`` is the averaging weights: a Generator (random weights, fresh for every averaged value) or None (uniform
weights). Each returns a
``Filtered``: x~_i, y~_i (None without y) and, for RVO, the mask of nodes whose safe point fell back to the own value.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from redgraf_env.aggregators import (
    clip_radius,
    clipped_step,
    cw_median,
    geometric_median,
    ios_keep,
    krum,
    multi_krum,
    slot_weights,
)
from redgraf_env.errors import ConfigurationError
from redgraf_env.filters import cw_average, cw_mm_filt, dist_filt, full_average, full_mm_filt
from redgraf_env.safe_point import safe_point, safe_size

if TYPE_CHECKING:
    from redgraf_env.scenario import Scenario


class Filtered(NamedTuple):
    x: np.ndarray
    y: np.ndarray | None = None
    fallback: np.ndarray | None = None


Filt = Callable[[np.ndarray, np.ndarray | None, np.ndarray, int, "np.random.Generator | None"], Filtered]


def dgd_filt(X, Y, V, f, w):
    """DGD, the unfiltered control: x~_i = full_average(N_i^in ∪ {v_i}, X_i)."""
    return Filtered(full_average(V, X, w))


def cwtm_filt(X, Y, V, f, w):
    """CWTM: x~_i = cw_average(cw_mm_filt(N_i^in ∪ {v_i}, X_i, F), X_i)."""
    return Filtered(cw_average(cw_mm_filt(V, X, f), X, w))


def rvo_filt(X, Y, V, f, w):
    """RVO: x~_i = safe_point(N_i^in ∪ {v_i}, X_i, F) (no averaging weights: the safe point is the average)."""
    x_tilde, fallback = safe_point(V, X, f)
    return Filtered(x_tilde, fallback=fallback)


def _y_update(Y, V, f, w):
    """Steps (iv)-(v) of SDMMFD/SDFD: y~_i = CWTM of the auxiliary vectors (no gradient step follows)."""
    return cw_average(cw_mm_filt(V, Y, f), Y, w)


def sdfd_filt(X, Y, V, f, w):
    """SDFD: x~_i = full_average(dist_filt(N_i^in ∪ {v_i}, Z_i, F), X_i); y~_i as in SDMMFD."""
    v_dist = dist_filt(V, X, Y[..., 0], f)
    return Filtered(full_average(v_dist, X, w), _y_update(Y, V, f, w))


def sdmmfd_filt(X, Y, V, f, w):
    """SDMMFD: x~_i = full_average(full_mm_filt(dist_filt(N_i^in ∪ {v_i}, Z_i, F), X_i, F), X_i); y~_i = CWTM(Y_i)."""
    v_dist = dist_filt(V, X, Y[..., 0], f)
    v_mm = full_mm_filt(v_dist, X, f)
    return Filtered(full_average(v_mm, X, w), _y_update(Y, V, f, w))


# --- the wider field's aggregators (redgraf_env.aggregators), peer to peer; no R* ------------------------------------

CCLIP_ITERATIONS = 3
"""Centred clipping's iterations per step (Karimireddy et al. use a few, from the previous aggregate)."""


def cwmed_filt(X, Y, V, f, w):
    """Coordinate-wise median: x~_i = cw_median(N_i^in ∪ {v_i}, X_i)."""
    return Filtered(cw_median(V, X))


def krum_filt(X, Y, V, f, w):
    """Krum: x~_i = the received value of least Krum score."""
    return Filtered(krum(V, X, f))


def multikrum_filt(X, Y, V, f, w):
    """Multi-Krum: x~_i = full_average of the |V| - F values of least Krum score."""
    return Filtered(full_average(multi_krum(V, X, f), X, w))


def geomed_filt(X, Y, V, f, w):
    """Geometric median (smoothed Weiszfeld, RFA): x~_i = geometric_median(N_i^in ∪ {v_i}, X_i)."""
    return Filtered(geometric_median(V, X))


def cclip_filt(X, Y, V, f, w):
    """Centred clipping: ``CCLIP_ITERATIONS`` uniform clipped steps from the own value, tau_i = clip_radius."""
    v, tau = X[..., 0], clip_radius(V, X, f)
    for _ in range(CCLIP_ITERATIONS):
        v = clipped_step(V, X, v, tau)
    return Filtered(v)


def scclip_filt(X, Y, V, f, w):
    """Self-centred clipping (ClippedGossip): x~_i = sum_j w_ij (x_i + clip(x_j - x_i, tau_i)), tau_i = clip_radius."""
    return Filtered(clipped_step(V, X, X[..., 0], clip_radius(V, X, f), w))


def ios_filt(X, Y, V, f, w):
    """IOS: F times drop the value farthest from the weighted mean, then x~_i = the weighted mean of the rest."""
    weights = slot_weights(w, V)
    return Filtered(full_average(ios_keep(V, X, f, weights), X, weights))


def _majority_degree(d: int, f: int) -> int:
    return 2 * f


def _krum_degree(d: int, f: int) -> int:
    return 2 * f + 2


def _trim_degree(d: int, f: int) -> int:
    return 2 * f + 1


def _minmax_degree(d: int, f: int) -> int:
    return (2 * d + 1) * f


def _safe_degree(d: int, f: int) -> int:
    return safe_size(d, f) - 1


def _no_degree(d: int, f: int) -> int:
    return 0


def _trim_robustness(d: int, f: int) -> int:
    return 2 * f + 1


def _minmax_robustness(d: int, f: int) -> int:
    return (2 * d + 1) * f + 1


def _safe_robustness(d: int, f: int) -> int:
    return (d + 1) * f + 1


def _gamma_d(d: int) -> float:
    return float(d)


def _gamma_one(d: int) -> float:
    return 1.0


@dataclass(frozen=True)
class Algorithm:
    """An algorithm of the framework and the facts the paper states about it.

    - ``min_in_degree(d, F)``: the fewest in-neighbours a regular node needs for the filter to be well defined (a
      trimming filter needs more than 2F values, SDMMFD's min-max stage more than 2dF survivors of the distance filter,
      |N_i^in| + 1 - F > 2dF, RVO's safe region (d + 1)F + 1 values to be non-empty), ``in_degree_condition`` its
      wording;
    - ``robustness_needed(d, F)``: the r for which Theorem 'thm: contraction' assumes an r-robust graph, with
      ``robustness_condition`` (None: the algorithm assumes nothing, as DGD);
    - ``gamma(d)`` and ``centre``: the contraction factor and centre of the states contraction property (CWTM: d and
      c*; RVO: 1 and c*; SDMMFD/SDFD: 1 and y[inf]; None where the theorem does not cover the algorithm).
    """

    name: str
    filt: Filt
    has_y: bool
    min_in_degree: Callable[[int, int], int]
    in_degree_condition: str
    robustness_needed: Callable[[int, int], int] | None = None
    robustness_condition: str = ""
    gamma: Callable[[int], float] | None = None
    centre: str | None = None

    def check(self, scenario: Scenario) -> None:
        """Raise a ConfigurationError naming the node and the condition when a regular node has too few in-neighbours."""
        need = self.min_in_degree(scenario.d, scenario.F)
        deg = scenario.graph.in_degree
        bad = np.flatnonzero(scenario.regular & (deg < need))
        if bad.size:
            i = int(bad[0])
            d, f = scenario.d, scenario.F
            reason = self.in_degree_condition.format(need=need, two_f=2 * f, two_df=2 * d * f, safe=need + 1)
            raise ConfigurationError(
                f"{self.name}: regular node {i} has only {int(deg[i])} in-neighbours; {reason} (F = {f}, d = {d}). "
                "Use a denser graph or a smaller F."
            )


ALGORITHMS: dict[str, Algorithm] = {
    "dgd": Algorithm("dgd", dgd_filt, False, _no_degree, ""),
    "cwtm": Algorithm(
        "cwtm",
        cwtm_filt,
        False,
        _trim_degree,
        "CWTM's trimming needs more than 2F = {two_f} in-neighbours",
        _trim_robustness,
        "Theorem 'thm: contraction' for the trimmed mean: (2F+1)-robust",
        _gamma_d,
        "c*",
    ),
    "sdfd": Algorithm(
        "sdfd",
        sdfd_filt,
        True,
        _trim_degree,
        "SDFD's trimming needs more than 2F = {two_f} in-neighbours",
        _trim_robustness,
        "the distance filter with the CWTM auxiliary update: (2F+1)-robust",
        _gamma_one,
        "y[inf]",
    ),
    "sdmmfd": Algorithm(
        "sdmmfd",
        sdmmfd_filt,
        True,
        _minmax_degree,
        "SDMMFD's min-max stage needs more than 2dF = {two_df} survivors of the distance filter, i.e. "
        "|N_i^in| >= (2d+1)F = {need}",
        _minmax_robustness,
        "the min-max stage keeps more than 2dF values: ((2d+1)F+1)-robust",
        _gamma_one,
        "y[inf]",
    ),
    "rvo": Algorithm(
        "rvo",
        rvo_filt,
        False,
        _safe_degree,
        "RVO's safe region Safe_F is only guaranteed non-empty with (d+1)F+1 = {safe} values, i.e. "
        "|N_i^in| >= (d+1)F = {need}",
        _safe_robustness,
        "p(d, F) = (d+1)F+1 keeps Safe_F non-empty; the paper leaves p open, this is our assumption",
        _gamma_one,
        "c*",
    ),
    **{
        name: Algorithm(name, filt, False, degree, condition)
        for name, filt, degree, condition in (
            ("cwmed", cwmed_filt, _majority_degree, "the coordinate-wise median needs |N_i^in| >= 2F = {two_f}"),
            ("krum", krum_filt, _krum_degree, "Krum needs n_i >= 2F + 3 values, i.e. |N_i^in| >= 2F + 2 = {need}"),
            (
                "multikrum",
                multikrum_filt,
                _krum_degree,
                "Multi-Krum needs n_i >= 2F + 3 values, i.e. |N_i^in| >= 2F + 2 = {need}",
            ),
            ("geomed", geomed_filt, _majority_degree, "the geometric median needs |N_i^in| >= 2F = {two_f}"),
            ("cclip", cclip_filt, _majority_degree, "centred clipping needs |N_i^in| >= 2F = {two_f}"),
            ("scclip", scclip_filt, _majority_degree, "self-centred clipping needs |N_i^in| >= 2F = {two_f}"),
            ("ios", ios_filt, _majority_degree, "IOS needs |N_i^in| >= 2F = {two_f}"),
        )
    },
}
"""The algorithms by name, each with its filter and the paper's facts about it (the aggregators of the wider field,
``redgraf_env.aggregators``, with no R*: the paper's theorem does not cover them)."""


def get_algorithm(algorithm: str | Algorithm) -> Algorithm:
    """The algorithm a name stands for (``ALGORITHMS``, case-insensitive), or ``algorithm`` itself when it is an
    ``Algorithm`` (registered or not: ``dataclasses.replace(ALGORITHMS["cwtm"], filt=...)`` is a variant)."""
    if isinstance(algorithm, Algorithm):
        return algorithm
    try:
        return ALGORITHMS[algorithm.lower()]
    except (KeyError, AttributeError):
        raise ConfigurationError(f"unknown algorithm {algorithm!r}; choose one of {sorted(ALGORITHMS)}") from None


def register_filter(algorithm: Algorithm, exist_ok: bool = False) -> Algorithm:
    """Make your own filter (an ``Algorithm``: its ``filt`` and the facts about it) known by its name everywhere a
    filter is named: the simulator, the evaluation, every environment view, the experiments, the CLI (``--plugin``).
    A name already taken by another algorithm is refused; ``exist_ok`` accepts the same algorithm again. Spawned
    processes (the benchmark's workers) see it when the module that registers it is a plug-in
    (``redgraf_env.plugins.load_plugins``)."""
    if not isinstance(algorithm, Algorithm):
        raise ConfigurationError(f"register_filter takes an Algorithm, got {type(algorithm).__name__}")
    name = algorithm.name
    if not isinstance(name, str) or not name or name != name.lower() or not name.replace("_", "").isalnum():
        raise ConfigurationError(f"a filter's name must be lower-case letters, digits and '_', got {name!r}")
    known = ALGORITHMS.get(name)
    if known is not None and not (exist_ok and known == algorithm):
        raise ConfigurationError(f"a filter named {name!r} is already registered; give yours another name")
    ALGORITHMS[name] = algorithm
    return algorithm
