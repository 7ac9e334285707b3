import os

import numpy as np
import pytest
from hypothesis import settings

from redgraf_env.scenario import make_scenario

# The property tests run a fixed set of examples by default, so a checkout passes or fails the same way every time
# (CI included). HYPOTHESIS_PROFILE=explore draws fresh examples on every run: how the hard cases get found.
settings.register_profile("fixed", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fixed"))


@pytest.fixture(scope="session")
def paper44():
    return make_scenario("paper", seed=44)


@pytest.fixture(scope="session")
def small():
    """Complete graph on 8 nodes, d = 2, F = 1, node 0 Byzantine: every filter is well defined."""
    return make_scenario("paper", seed=3, n=8, F=1, graph="complete", byzantine=(0,))


def rng(seed=0):
    return np.random.default_rng(seed)
