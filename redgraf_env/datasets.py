"""Learning tasks on real data: each node's local function is a loss over its shard of a data set.

The data sets ship inside scikit-learn (no download at run time):

| name | samples x features | logistic label | least-squares target | classes for the label skew |
|---|---|---|---|---|
| ``breast_cancer`` | 569 x 30 | benign (+1) / malignant (-1) | the same, as +-1 | the two labels |
| ``digits`` | 1,797 x 64 | digit >= 5 (+1) | the same, as +-1 | the ten digits |
| ``diabetes`` | 442 x 10 | progression above the median (+1) | progression, standardised | deciles of the target |

Preparation (all drawn from the scenario's functions stream): a random 20% of the samples is held out (the test set
of the accuracy metric); features are standardised with the training part's statistics, projected on its first d - 1
principal components (all of them when d - 1 = the number of features; constant features drop out), and a constant 1
is appended (the bias), so a model x has d coordinates. The training samples are split into N shards of (nearly)
equal size, one per node: ``heterogeneity`` h in [0, 1] deals a share h of them in order of their class (label-skewed
shards: at h = 1 most nodes see one or two classes) and the rest at random (iid at h = 0). Byzantine nodes get a
shard too (their functions are never used).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from redgraf_env.errors import ConfigurationError
from redgraf_env.functions import Logistic, Quadratics

TEST_SHARE = 0.2
"""Share of the samples held out as the test set."""


def _breast_cancer() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from sklearn.datasets import load_breast_cancer

    X, y = load_breast_cancer(return_X_y=True)
    return X, 2.0 * y - 1, 2.0 * y - 1, y


def _digits() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from sklearn.datasets import load_digits

    X, digit = load_digits(return_X_y=True)
    label = np.where(digit >= 5, 1.0, -1.0)
    return X, label, label, digit


def _diabetes() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from sklearn.datasets import load_diabetes

    X, t = load_diabetes(return_X_y=True)
    deciles = np.searchsorted(np.quantile(t, np.linspace(0.1, 0.9, 9)), t)
    return X, np.where(t > np.median(t), 1.0, -1.0), (t - t.mean()) / t.std(), deciles


DATASETS: dict[str, Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = {
    "breast_cancer": _breast_cancer,
    "digits": _digits,
    "diabetes": _diabetes,
}
"""name -> loader of (features, logistic labels in {-1, +1}, least-squares targets, classes for the label skew)."""


def load(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if name not in DATASETS:
        raise ConfigurationError(f"unknown data set {name!r}; bundled ones are {sorted(DATASETS)}")
    return DATASETS[name]()


def design(X: np.ndarray, train: np.ndarray, d: int) -> np.ndarray:
    """Standardised features (training statistics) on the training part's first d - 1 principal components, plus a
    bias column: (samples, d)."""
    if not 1 <= d - 1 <= X.shape[1]:
        raise ConfigurationError(
            f"d = {d}: a model on this data set has d - 1 features plus a bias, so d is in 2..{X.shape[1] + 1}"
        )
    mean, std = X[train].mean(axis=0), X[train].std(axis=0)
    Z = (X - mean) / np.where(std > 0, std, 1.0)
    projected = Z
    if d - 1 < X.shape[1]:
        rank = int(np.linalg.matrix_rank(Z[train]))
        if d - 1 > rank:
            raise ConfigurationError(
                f"d = {d} asks for {d - 1} principal components, but the standardised training features have rank "
                f"{rank}: take d <= {rank + 1}, or d = {X.shape[1] + 1} for every feature"
            )
        projected = Z @ np.linalg.svd(Z[train], full_matrices=False)[2][: d - 1].T
    return np.column_stack([projected, np.ones(len(X))])


def shards(classes: np.ndarray, n: int, heterogeneity: float, rng: np.random.Generator) -> list[np.ndarray]:
    """Indices of n shards of (nearly) equal size: a share ``heterogeneity`` dealt in class order, the rest at random."""
    if not 0.0 <= heterogeneity <= 1.0:
        raise ConfigurationError(f"heterogeneity is a share in [0, 1] (0 = iid shards), got {heterogeneity}")
    order = rng.permutation(len(classes))
    skewed = round(heterogeneity * len(order))
    by_class = order[:skewed][np.argsort(classes[order[:skewed]], kind="stable")]
    return [
        np.concatenate([a, b])
        for a, b in zip(np.array_split(by_class, n), np.array_split(order[skewed:], n), strict=True)
    ]


def split(name: str, n: int, d: int, heterogeneity: float, rng: np.random.Generator):
    """The data set's design matrix and labels split into train shards and the test set."""
    X, label, target, classes = load(name)
    if len(X) * (1 - TEST_SHARE) < n:
        raise ConfigurationError(f"{name} has too few samples for {n} nodes")
    order = rng.permutation(len(X))
    test, train = order[: round(TEST_SHARE * len(X))], order[round(TEST_SHARE * len(X)) :]
    A = design(X, train, d)
    parts = [train[s] for s in shards(classes[train], n, heterogeneity, rng)]
    return A, label, target, parts, test


def _padded(values: np.ndarray, parts: list[np.ndarray], fill: float) -> np.ndarray:
    """values[part] per node, padded to the largest shard: (N, m, ...)."""
    m = max(len(p) for p in parts)
    out = np.full((len(parts), m, *values.shape[1:]), fill)
    for i, p in enumerate(parts):
        out[i, : len(p)] = values[p]
    return out


def _weights(parts: list[np.ndarray]) -> np.ndarray:
    """1/m_i on each node's samples, 0 on the padding: (N, m)."""
    m = max(len(p) for p in parts)
    return np.array([np.r_[np.full(len(p), 1.0 / len(p)), np.zeros(m - len(p))] for p in parts])


def logistic_functions(
    name: str, n: int, d: int, reg: float, heterogeneity: float, rng: np.random.Generator
) -> Logistic:
    """L2-regularised logistic losses of n nodes over their shards of ``name``, with the held-out test set."""
    A, label, _, parts, test = split(name, n, d, heterogeneity, rng)
    return Logistic(_padded(A, parts, 0.0), _padded(label, parts, 1.0), _weights(parts), reg, A[test], label[test])


def least_squares_functions(
    name: str, n: int, d: int, reg: float, heterogeneity: float, rng: np.random.Generator
) -> Quadratics:
    """Ridge least squares f_i(x) = 1/(2 m_i) sum_j (a_ij'x - t_ij)^2 + lam/2 ||x||^2 as quadratics:
    Q_i = A_i'A_i / m_i + lam I, b_i = -A_i't_i / m_i (the constant term dropped: it moves no minimiser or gap)."""
    A, _, target, parts, _ = split(name, n, d, heterogeneity, rng)
    Q = np.stack([A[p].T @ A[p] / len(p) + reg * np.eye(d) for p in parts])
    b = np.stack([-A[p].T @ target[p] / len(p) for p in parts])
    return Quadratics(0.5 * (Q + np.swapaxes(Q, 1, 2)), b)
