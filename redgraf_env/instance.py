"""Bring your own instance: a ``Scenario`` from arrays, saved and loaded as ``.npz`` (no pickle).

An instance is the data the paper's problem needs: a graph (adjacency ``A[i, j] != 0`` when node j sends to node i,
the paper's edge (v_j, v_i); self-loops ignored; or an edge list of (sender, receiver) pairs), the Byzantine set,
the local functions (quadratics f_i(x) = 1/2 x'Q_i x + b_i'x, or logistic losses over data shards), the step size
alpha, F, and optionally initial states x0 (one (N, d) array per round) and y0. ``from_arrays`` validates it like the named scenarios (shapes, finite numbers,
strong convexity, F-local Byzantine set) and ``resolve_scenario(instance=path, algorithm=...)`` adds the filter's
in-degree and robustness checks, so every command and environment takes ``--instance FILE.npz`` / ``instance=``.

File layout (``np.load`` keys; ``save_instance`` writes it, the authors' reference files in ``shared/data`` follow it):

| key | shape | meaning |
|---|---|---|
| ``adjacency`` or ``edges`` | (N, N) or (E, 2) | the graph (edges as sender, receiver) |
| ``byzantine`` | (nB,) ints or (N,) bools | the Byzantine set |
| ``Q``, ``b`` | (N, d, d), (N, d) | the local quadratics |
| or ``features``, ``labels``, ``weights``, ``reg`` (``test_features``, ``test_labels``) | (N, m, d), (N, m), (N, m), () | logistic losses (``functions.Logistic``) |
| ``alpha`` | () | step size |
| ``F`` | () | optional; default: the most Byzantine in-neighbours of a regular node (the smallest F for which the set is F-local) |
| ``x0``, ``y0`` | (R, N, d), (N, d) | optional initial states (y0 defaults to x_i*) |
| ``name`` | () | optional |

Other keys are ignored by ``load_instance``; ``load_reference`` reads per-step results stored beside the instance
(``algorithms`` (A,), ``dist``, ``gap``, ``diam`` (A, rounds, T+1)), as in the authors' files.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from redgraf_env import graphs
from redgraf_env.checks import check_setup
from redgraf_env.errors import ConfigurationError
from redgraf_env.functions import LocalFunctions, Quadratics
from redgraf_env.functions import from_arrays as functions_from_arrays
from redgraf_env.io import atomic_write, load_npz
from redgraf_env.scenario import FROM_DATA, Scenario, ScenarioSpec, make_scenario

if TYPE_CHECKING:
    from redgraf_env.algorithms import Algorithm

FORMAT_VERSION = 1


def adjacency_from_edges(edges: np.ndarray, n: int) -> np.ndarray:
    """(N, N) boolean adjacency (``A[i, j]``: j -> i) from an (E, 2) array of (sender, receiver) pairs."""
    e = np.asarray(edges)
    if e.ndim != 2 or e.shape[1] != 2 or not np.issubdtype(e.dtype, np.integer):
        raise ConfigurationError(f"edges must be an (E, 2) integer array of (sender, receiver) pairs, got {e.shape}")
    if e.size and (e.min() < 0 or e.max() >= n):
        raise ConfigurationError(f"edges name nodes outside 0..{n - 1}")
    a = np.zeros((n, n), dtype=bool)
    a[e[:, 1], e[:, 0]] = True
    return a


def _byzantine_mask(byzantine: np.ndarray, n: int) -> np.ndarray:
    v = np.asarray(byzantine)
    if v.dtype == bool:
        if v.shape != (n,):
            raise ConfigurationError(f"a Byzantine mask needs one entry per node ({n}), got shape {v.shape}")
        return v.copy()
    if v.ndim != 1 or (v.size and not np.issubdtype(v.dtype, np.integer)):
        raise ConfigurationError(f"byzantine must list node indices (integers) or be a boolean mask, got {v.dtype}")
    if v.size and (v.min() < 0 or v.max() >= n):
        raise ConfigurationError(f"Byzantine nodes {v.tolist()} are not all in 0..{n - 1}")
    if np.unique(v).size != v.size:
        raise ConfigurationError(f"Byzantine nodes {v.tolist()} repeat a node")
    mask = np.zeros(n, dtype=bool)
    mask[v] = True
    return mask


def smallest_f(graph: graphs.Graph, byzantine: np.ndarray) -> int:
    """The smallest F (at least 1) for which ``byzantine`` is F-local: the most Byzantine in-neighbours of a regular
    node."""
    counts = graphs.byzantine_in_counts(graph, byzantine)[~byzantine]
    return max(1, int(counts.max(initial=0)))


def from_arrays(
    adjacency: np.ndarray,
    byzantine: np.ndarray,
    Q: np.ndarray | None,
    b: np.ndarray | None,
    alpha: float,
    F: int | None = None,
    x0: np.ndarray | None = None,
    y0: np.ndarray | None = None,
    name: str = "custom",
    functions: LocalFunctions | None = None,
) -> Scenario:
    """A validated instance from data (see the module docstring); errors name the problem. The local functions are
    the quadratics (Q, b), or ``functions`` (any family of ``redgraf_env.functions``) with Q = b = None."""
    a = np.asarray(adjacency)
    for key, value in (("adjacency", a), ("Q", Q), ("b", b), ("x0", x0), ("y0", y0)):
        if value is not None:
            check_kind(key, value)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ConfigurationError(f"adjacency must be a square N x N matrix, got shape {a.shape}")
    if not np.isfinite(a.astype(float)).all():
        raise ConfigurationError("adjacency holds non-finite entries")
    graph = graphs.Graph(a != 0)
    if (functions is None) == (Q is None or b is None):
        raise ConfigurationError("give the local functions once: Q and b (quadratics), or functions=")
    functions = Quadratics(np.asarray(Q), np.asarray(b)) if functions is None else functions
    byz = _byzantine_mask(byzantine, graph.n)
    F = smallest_f(graph, byz) if F is None else F
    if isinstance(F, float) and F.is_integer():
        F = int(F)
    if not isinstance(F, int | np.integer) or isinstance(F, bool):
        raise ConfigurationError(f"F must be a positive integer, got {F!r}")
    alpha = float(alpha)
    if not (np.isfinite(alpha) and alpha > 0):
        raise ConfigurationError(f"the step size alpha must be positive and finite, got {alpha}")
    spec = ScenarioSpec(
        name=name,
        n=graph.n,
        d=functions.d,
        F=int(F),
        alpha=alpha,
        graph=FROM_DATA,
        functions=FROM_DATA,
        byzantine=tuple(int(i) for i in np.flatnonzero(byz)),
    )
    return Scenario(spec=spec, seed=0, graph=graph, byzantine=byz, functions=functions, x0=x0, y0=y0)


KINDS = {
    "adjacency": "01",
    "edges": "i",
    "F": "i",
    "alpha": "if",
    "Q": "if",
    "b": "if",
    "x0": "if",
    "y0": "if",
    "features": "if",
    "labels": "if",
    "weights": "if",
    "reg": "if",
    "test_features": "if",
    "test_labels": "if",
}
"""What each instance array may hold: numpy kind codes ("b" boolean, "i"/"u" integers, "f" real floats), "01" an
adjacency of booleans or of numbers that are all 0 or 1. Strings, complex numbers and objects are refused (``byzantine`` is checked by ``_byzantine_mask``)."""


def check_kind(key: str, value, where: str = "") -> None:
    """Refuse an instance array whose dtype ``KINDS`` does not allow (an adjacency of strings would otherwise read as
    a complete graph; complex functions would lose their imaginary part)."""
    a = np.asarray(value)
    allowed = KINDS[key]
    kind = "i" if a.dtype.kind == "u" else a.dtype.kind
    if allowed == "01":
        if kind not in "bif" or (kind != "b" and a.size and not np.isin(a, (0, 1)).all()):
            raise ConfigurationError(
                f"{where}adjacency must hold booleans or 0/1 numbers (A[i, j] = 1 when j sends to i), got "
                f"{a.dtype}" + ("" if kind not in "bif" else " with other values")
            )
    elif kind not in allowed:
        names = {"b": "booleans", "i": "integers", "f": "real numbers"}
        raise ConfigurationError(
            f"{where}{key} must hold {' or '.join(names[k] for k in allowed)}, got dtype {a.dtype}"
        )


def _scalar(data, key: str, default=None):
    if key not in data:
        return default
    value = data[key]
    if value.shape != ():
        raise ConfigurationError(f"instance key {key!r} must be a scalar, got shape {value.shape}")
    return value.item()


def load_instance(path: str | Path, F: int | None = None) -> Scenario:
    """Load an instance file (layout in the module docstring); ``F`` overrides the file's (or the inferred) F."""
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"no instance file {path}")
    data = load_npz(path, "instance file")
    missing = [k for k in ("byzantine", "alpha") if k not in data]
    if not {"adjacency", "edges"} & set(data):
        missing.insert(0, "adjacency (or edges)")
    if not ({"Q", "b"} <= set(data) or "features" in data):
        missing.append("Q and b (or the logistic losses' features, labels, weights, reg)")
    if missing:
        raise ConfigurationError(f"{path} lacks the instance keys {missing}; the layout is in redgraf_env.instance")
    for key in sorted(set(data) & set(KINDS)):
        check_kind(key, data[key], f"{path}: ")
    functions = functions_from_arrays(data)
    n = functions.n
    adjacency = data["adjacency"] if "adjacency" in data else adjacency_from_edges(data["edges"], n)
    F_file = _scalar(data, "F")
    if F is not None and F_file is not None and int(F_file) != F:
        raise ConfigurationError(f"{path} fixes F = {F_file}, but F = {F} was asked for")
    return from_arrays(
        adjacency,
        data["byzantine"],
        None,
        None,
        _scalar(data, "alpha"),
        F=F if F is not None else F_file,
        x0=data.get("x0"),
        y0=data.get("y0"),
        name=str(_scalar(data, "name", path.stem)),
        functions=functions,
    )


def resolve_scenario(
    name: str | ScenarioSpec = "paper",
    seed: int = 44,
    instance: str | Path | None = None,
    algorithm: str | Algorithm | None = None,
    robustness_check: str = "strict",
    **overrides,
) -> Scenario:
    """What a command or an environment runs on: the instance file when given (it replaces ``name`` and ``seed``),
    else the named scenario drawn from ``seed`` with ``overrides``; with ``algorithm``, checked once
    (``redgraf_env.checks.check_setup``)."""
    if instance is None:
        scenario = make_scenario(name, seed=seed, **overrides)
    elif overrides:
        raise ConfigurationError(
            f"an instance file fixes the scenario; drop the scenario options {sorted(overrides)} or edit the file"
        )
    else:
        scenario = load_instance(instance)
    if algorithm is not None:
        check_setup(scenario, algorithm, robustness_check)
    return scenario


def save_instance(scenario: Scenario, path: str | Path) -> Path:
    """Write ``scenario`` as an instance file, atomically (temporary file, fsync, rename)."""
    path = Path(path)
    arrays = {
        "format_version": np.int64(FORMAT_VERSION),
        "name": np.str_(scenario.name),
        "adjacency": scenario.graph.adjacency.astype(np.int8),
        "byzantine": np.flatnonzero(scenario.byzantine),
        **scenario.functions.arrays(),
        "alpha": np.float64(scenario.alpha),
        "F": np.int64(scenario.F),
    }
    arrays.update({k: v for k, v in (("x0", scenario.x0), ("y0", scenario.y0)) if v is not None})
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return atomic_write(path, buffer.getvalue())


def load_reference(path: str | Path) -> dict[str, dict[str, np.ndarray]] | None:
    """Per-step results stored beside an instance: {algorithm: {"dist", "gap", "diameter": (T+1, rounds)}}, or None
    when the file holds none."""
    data = load_npz(path, "instance file")
    if not {"algorithms", "dist", "gap", "diam"} <= set(data):
        return None
    names = [str(a).lower() for a in data["algorithms"]]
    return {
        alg: {metric: data[key][i].T.copy() for metric, key in (("dist", "dist"), ("gap", "gap"), ("diameter", "diam"))}
        for i, alg in enumerate(names)
    }
