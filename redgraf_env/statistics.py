"""Claims about learning are claims about several training seeds: the interquartile mean (IQM) over seeds with a 95%
stratified-bootstrap confidence interval, as ``rliable`` computes them (Agarwal et al., "Deep RL at the edge of the
statistical precipice")."""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

REPS = 2000
"""Bootstrap resamples of the confidence interval."""


def iqm(values) -> float:
    """The mean of the middle 50% of the values (rliable's ``aggregate_iqm``: a 25%-trimmed mean)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(values, dtype=float).reshape(-1, 1)))


@contextmanager
def _global_seed(seed: int):
    """numpy's global generator seeded with ``seed`` inside, restored after: rliable's bootstrap draws from it (its
    ``random_state`` argument is deprecated in arch and ``create_performance_profile`` has none)."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def bootstrap(score_dict: dict[str, np.ndarray], func, seed: int = 0) -> tuple[dict, dict]:
    """rliable's point estimates and 95% stratified-bootstrap intervals of ``func`` (score matrix (runs, tasks) ->
    metric values) per entry of ``score_dict``, ``REPS`` resamples, reproducible from ``seed``."""
    from rliable import library

    with _global_seed(seed):
        return library.get_interval_estimates(score_dict, func, reps=REPS)


def seed_statistics(per_seed, seed: int = 0) -> dict:
    """{"iqm", "ci": [lo, hi], "per_seed"} of one figure over training seeds; the CI is rliable's stratified
    bootstrap (``bootstrap``). One seed gives a zero-width interval."""
    from rliable import metrics

    values = np.asarray(per_seed, dtype=float).reshape(-1)
    if values.size == 1:
        return {"iqm": float(values[0]), "ci": [float(values[0])] * 2, "per_seed": values.tolist()}
    point, interval = bootstrap({"x": values.reshape(-1, 1)}, lambda s: np.array([metrics.aggregate_iqm(s)]), seed)
    return {"iqm": float(point["x"][0]), "ci": [float(v) for v in interval["x"][:, 0]], "per_seed": values.tolist()}


def aggregate_scores(scores: dict[str, np.ndarray], seed: int = 0) -> dict[str, dict]:
    """Per algorithm, from its normalised score matrix (runs, tasks): the IQM over all runs and tasks and the
    optimality gap (the mean shortfall below 1, rliable's ``aggregate_optimality_gap``), each with its 95%
    stratified-bootstrap CI (runs resampled within each task), and the mean score per task."""
    from rliable import metrics

    def func(s: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(s), metrics.aggregate_optimality_gap(s, 1.0)])

    matrices = {name: np.asarray(m, dtype=float) for name, m in scores.items()}
    point, interval = bootstrap(matrices, func, seed)
    return {
        name: {
            "iqm": float(point[name][0]),
            "ci": [float(v) for v in interval[name][:, 0]],
            "optimality_gap": float(point[name][1]),
            "optimality_gap_ci": [float(v) for v in interval[name][:, 1]],
            "per_task_mean": m.mean(axis=0).tolist(),
            "per_run": m.tolist(),
        }
        for name, m in matrices.items()
    }


def iqm_curves(scores: dict[str, np.ndarray], seed: int = 0) -> dict[str, dict]:
    """Per algorithm, from its normalised scores (runs, tasks, points): the IQM over runs and tasks at each point (a
    learning curve) and its 95% stratified-bootstrap band, {"iqm": [...], "ci": [[lo, ...], [hi, ...]]}."""
    from rliable import metrics

    def func(s: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(s[..., k]) for k in range(s.shape[-1])])

    point, interval = bootstrap({k: np.asarray(v, float) for k, v in scores.items()}, func, seed)
    return {k: {"iqm": point[k].tolist(), "ci": interval[k].tolist()} for k in scores}


def improvement(scores: dict[str, np.ndarray], seed: int = 0) -> dict[str, dict]:
    """P(X > Y) for every ordered pair of algorithms "X,Y": the probability that a run of X on a task scores above a
    run of Y on it (ties count half), averaged over tasks (rliable's ``probability_of_improvement``), with its 95%
    stratified-bootstrap CI."""
    from rliable import metrics

    names = list(scores)
    pairs = {
        f"{x},{y}": (np.asarray(scores[x], float), np.asarray(scores[y], float)) for x in names for y in names if x != y
    }
    if not pairs:
        return {}
    point, interval = bootstrap(pairs, lambda a, b: np.array([metrics.probability_of_improvement(a, b)]), seed)
    return {k: {"p": float(point[k][0]), "ci": [float(v) for v in interval[k][:, 0]]} for k in pairs}


def performance_profile(scores: dict[str, np.ndarray], taus: np.ndarray, seed: int = 0) -> tuple[dict, dict]:
    """The fraction of runs (over all tasks) with a normalised score above each tau, per algorithm, and its 95%
    stratified-bootstrap band (rliable's ``create_performance_profile``)."""
    from rliable import library

    with _global_seed(seed):
        return library.create_performance_profile({k: np.asarray(v, float) for k, v in scores.items()}, taus, reps=REPS)
