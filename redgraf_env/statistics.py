"""Claims about learning are claims about several training seeds: the interquartile mean (IQM) over seeds with a 95%
stratified-bootstrap confidence interval, as ``rliable`` computes them (Agarwal et al., "Deep RL at the edge of the
statistical precipice")."""

from __future__ import annotations

import numpy as np

REPS = 2000
"""Bootstrap resamples of the confidence interval."""


def iqm(values) -> float:
    """The mean of the middle 50% of the values (rliable's ``aggregate_iqm``: a 25%-trimmed mean)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(values, dtype=float).reshape(-1, 1)))


def seed_statistics(per_seed, seed: int = 0) -> dict:
    """{"iqm", "ci": [lo, hi], "per_seed"} of one figure over training seeds; the CI is rliable's stratified
    bootstrap (``REPS`` resamples, numpy's global generator seeded with ``seed`` for reproducibility and restored
    after). One seed gives a zero-width interval."""
    from rliable import library, metrics

    values = np.asarray(per_seed, dtype=float).reshape(-1)
    if values.size == 1:
        return {"iqm": float(values[0]), "ci": [float(values[0])] * 2, "per_seed": values.tolist()}
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        point, interval = library.get_interval_estimates(
            {"x": values.reshape(-1, 1)}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=REPS
        )
    finally:
        np.random.set_state(state)
    return {"iqm": float(point["x"][0]), "ci": [float(v) for v in interval["x"][:, 0]], "per_seed": values.tolist()}
