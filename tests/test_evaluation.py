"""The evaluation protocol's verdict on hand values."""

import numpy as np

from redgraf_env.evaluation import Evaluation, strongest_attack, violations


def ev(name, xc, x_star, R):
    per = {"max_dist_xc": np.array(xc), "max_dist": np.array(x_star)}
    return Evaluation(name, per, run=None, R_star=np.array(R))


def test_violations_and_strongest_on_hand_values():
    e = ev("a", [1.0, 3.0, 1.0, 9.0], [1.0, 1.0, 5.0, 9.0], [2.0, 2.0, 2.0, np.nan])
    # episode 1 breaks R* (3 > 2), episode 2 breaks 2R* (5 > 4); episode 3 has no R*: never a violation
    assert violations(e).tolist() == [False, True, True, False]
    assert strongest_attack({"a": e, "b": ev("b", [5.0] * 4, [0.0] * 4, [1.0] * 4)}).name == "b"
