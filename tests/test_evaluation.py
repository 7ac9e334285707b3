"""The evaluation protocol: common random numbers, and the verdict on hand values."""

import numpy as np
import pytest

from redgraf_env.agents import make_attack
from redgraf_env.evaluation import Evaluation, evaluate, strongest_attack, verdict, violations


@pytest.mark.parametrize("algorithm", ["cwtm", "sdfd"])
def test_attacks_meet_the_same_weights(paper44, algorithm):
    """Common random numbers: the weights' stream does not depend on the attack, so the same messages under another
    name give the same figures, and a different attack differs by its messages alone."""
    attack, renamed = make_attack("stealth"), make_attack("stealth")
    renamed.name = "stealth-copy"  # deterministic messages: only the name, and so the attack's own stream, differs
    a = evaluate(paper44, algorithm, attack, 2, 30, seed=3)
    b = evaluate(paper44, algorithm, renamed, 2, 30, seed=3)
    np.testing.assert_array_equal(a.per_episode["max_dist"], b.per_episode["max_dist"])


def ev(name, xc, x_star, R):
    per = {"max_dist_xc": np.array(xc), "max_dist": np.array(x_star)}
    return Evaluation(name, per, run=None, R_star=np.array(R))


def test_violations_and_strongest_on_hand_values():
    e = ev("a", [1.0, 3.0, 1.0, 9.0], [1.0, 1.0, 5.0, 9.0], [2.0, 2.0, 2.0, np.nan])
    # episode 1 breaks R* (3 > 2), episode 2 breaks 2R* (5 > 4); episode 3 has no R*: never a violation
    assert violations(e).tolist() == [False, True, True, False]
    assert strongest_attack({"a": e, "b": ev("b", [5.0] * 4, [0.0] * 4, [1.0] * 4)}).name == "b"


def test_verdict_is_consistent_on_hand_values():
    """tightness * R_star is the strongest attack's achieved distance; the effect is (best - floor) / (C - floor)."""
    none = ev("none", [1.0, 1.0], [2.0, 2.0], [10.0, 10.0])
    far = ev("far", [3.0, 5.0], [9.0, 9.0], [10.0, 30.0])  # larger max ||x_i - x*||, but looser R*: 8/40 = 0.2
    tight = ev("tight", [4.0, 4.0], [3.0, 3.0], [10.0, 10.0])  # 4/10 = 0.4: the strongest by tightness
    for e in (none, far, tight):
        e.cap = np.array([5.0, 5.0])
    v = verdict({"none": none, "far": far, "tight": tight}, R_star_bound=50.0, cap_bound=7.0)
    assert v["strongest"] == "tight" and v["tightness"] == pytest.approx(0.4)
    assert v["tightness"] * v["R_star"] == pytest.approx(v["achieved"]) == pytest.approx(4.0)
    assert v["floor"] == 1.0 and v["attack_effect"] == pytest.approx((4 - 1) / (5 - 1))
    assert v["cap_tightness"] == pytest.approx(0.8) and v["over_floor"] == pytest.approx(4.0)
    assert v["R_star_bound"] == 50.0 and v["anytime_violation"] is None and v["cap_violation"] is False
    no_bound = {n: ev(n, [1.0], [d], [np.nan]) for n, d in (("none", 1.0), ("a", 3.0), ("b", 2.0))}
    assert strongest_attack(no_bound).name == "a"  # no R*: ranked by max_i ||x_i - x*||
    assert verdict(no_bound, None, None)["tightness"] is None
