"""The stress test's selection of a learned attacker (``redgraf_env.train.selection``): a policy is kept only where
its paired gain over the base on validation episodes clears the margin."""

from __future__ import annotations

import numpy as np
import pytest

from redgraf_env.evaluation import Evaluation
from redgraf_env.train.selection import BASE, MARGIN, select, validation_episodes, validation_seed


class Fixed:
    """An 'attack' whose validation figures are given per episode."""

    def __init__(self, name: str, per_episode) -> None:
        self.name, self.values = name, np.asarray(per_episode, dtype=float)


def play(attack: Fixed) -> Evaluation:
    n = attack.values.size
    return Evaluation(attack.name, {"max_dist": attack.values}, None, np.full(n, np.nan))


RNG = np.random.default_rng(0)
BASE_VALUES = 1.0 + 0.1 * RNG.standard_normal(64)


@pytest.mark.parametrize(
    ("offsets", "kept"),
    [
        ({"same": 0.0}, BASE),  # the initial policy: bit for bit its base
        ({"better": 0.05}, "better"),
        ({"worse": -0.05}, BASE),
        ({"better": 0.05, "best": 0.08}, "best"),
    ],
)
def test_a_policy_is_kept_only_where_it_beats_the_base(offsets, kept):
    candidates = {name: Fixed(name, BASE_VALUES + off) for name, off in offsets.items()}
    chosen = select(candidates, Fixed("base", BASE_VALUES), play, seed=7)
    assert chosen.kept == kept and chosen.policy_kept == (kept != BASE)
    assert chosen.scores[BASE] == pytest.approx(BASE_VALUES.mean()) and chosen.episodes == 64 and chosen.seed == 7
    assert chosen.to_dict()["margin"] == MARGIN


def test_a_gain_inside_the_noise_keeps_the_base():
    """A candidate whose mean is higher by less than MARGIN standard errors of the paired difference is noise."""
    noise = 0.2 * RNG.standard_normal(64)
    noise -= noise.mean() - 0.05  # mean gain 0.05, standard error about 0.025
    chosen = select({"lucky": Fixed("lucky", BASE_VALUES + noise)}, Fixed("base", BASE_VALUES), play, seed=0)
    assert chosen.gain["lucky"] == pytest.approx(0.05) and chosen.gain["lucky"] < MARGIN * chosen.se["lucky"]
    assert chosen.kept == BASE


def test_a_diverging_policy_is_never_kept():
    values = BASE_VALUES + 1.0
    values[3] = np.inf
    chosen = select({"wild": Fixed("wild", values)}, Fixed("base", BASE_VALUES), play, seed=0)
    assert chosen.kept == BASE and chosen.gain["wild"] == -np.inf


def test_validation_episodes_are_their_own():
    seeds = {validation_seed(44, s) for s in range(20)}
    assert len(seeds) == 20 and not seeds & {44, *range(20)}
    assert validation_seed(44, 0) == validation_seed(44, 0) and 0 <= validation_seed(44, 0) < 2**31
    assert validation_episodes(4) == 64 and validation_episodes(32) == 128
