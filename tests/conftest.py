import numpy as np
import pytest

from redgraf_env.scenario import make_scenario


@pytest.fixture(scope="session")
def paper44():
    return make_scenario("paper", seed=44)


@pytest.fixture(scope="session")
def small():
    """Complete graph on 8 nodes, d = 2, F = 1, node 0 Byzantine: every filter is well defined."""
    return make_scenario("paper", seed=3, n=8, F=1, graph="complete", byzantine=(0,), horizon=50)


def rng(seed=0):
    return np.random.default_rng(seed)
