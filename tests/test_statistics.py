"""The seeds' statistics on hand cases, against the definitions rliable implements."""

import numpy as np
import pytest

from redgraf_env.statistics import iqm, seed_statistics


def test_iqm_is_the_25_percent_trimmed_mean():
    # 8 values: the middle 50% are the 3rd..6th smallest
    values = [10.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0]
    assert iqm(values) == pytest.approx(np.mean([3.0, 4.0, 5.0, 6.0]))
    assert iqm([1.0, 2.0, 3.0, 4.0]) == pytest.approx(2.5)


def test_seed_statistics_interval_and_reproducibility():
    per_seed = [0.30, 0.32, 0.35, 0.31, 0.50]
    s = seed_statistics(per_seed)
    assert s["per_seed"] == per_seed and s["iqm"] == pytest.approx(iqm(per_seed))
    lo, hi = s["ci"]
    assert min(per_seed) <= lo <= s["iqm"] <= hi <= max(per_seed)
    assert seed_statistics(per_seed) == s  # the bootstrap is seeded
    state = np.random.get_state()[1].copy()
    seed_statistics(per_seed, seed=5)
    assert np.array_equal(np.random.get_state()[1], state)  # and leaves the global generator as it was
    one = seed_statistics([0.4])
    assert one == {"iqm": 0.4, "ci": [0.4, 0.4], "per_seed": [0.4]}
