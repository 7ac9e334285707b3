"""No attack of the library breaks the bounds where they apply: the quadratic cap C and, for CWTM and RVO, the
paper's any-time bound and the cap's at every step (``theory``, ``evaluation``)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redgraf_env.agents import ATTACKS, make_attack
from redgraf_env.evaluation import TOLERANCE, evaluate, verdict
from redgraf_env.scenario import make_scenario
from redgraf_env.theory import analyse

CASES = [
    ("cwtm", dict(kappa=1.2, alpha_fraction=1.0)),  # q_C = (1 - alpha mu~) sqrt(2) < 1: C applies to CWTM
    ("sdfd", dict(kappa=1.2, alpha_fraction=0.1)),
    ("sdmmfd", dict(kappa=1.2, alpha_fraction=0.1)),
    ("rvo", dict(kappa=1.2, alpha_fraction=0.1)),
    ("rvo", dict(kappa=3.0, alpha_fraction=1.0)),
]


@pytest.mark.parametrize(("algorithm", "options"), CASES)
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_no_attack_breaks_the_cap_or_the_anytime_bound(algorithm, options, seed):
    """A property over instances (graph, Byzantine set, quadratics drawn from ``seed``): every attack, every step."""
    sc = make_scenario("isotropic", seed=seed, n=16, F=1, graph_r=6, **options)
    th = analyse(sc, algorithm)
    assert th.cap is not None and th.R_star is not None
    results = {name: evaluate(sc, algorithm, make_attack(name), 2, 60, seed=1) for name in ATTACKS}
    for name, ev in results.items():
        assert np.isfinite(ev.cap).all(), name
        if th.anytime:  # CWTM, RVO: every step of every episode
            assert ev.anytime["R_star"].max() <= TOLERANCE and ev.anytime["cap"].max() <= TOLERANCE, name
        assert (ev.per_episode["max_dist_xc"] <= ev.cap * (1 + TOLERANCE)).all(), name
    found = verdict(results, th.R_star_bound, th.cap_bound)
    assert found["cap_violation"] is False and found["anytime_violation"] in (None, False)
    assert found["tightness"] * found["R_star"] == pytest.approx(found["achieved"])
