"""Which trained attacker a stress test keeps, chosen without the winner's curse.

A training run's callback keeps the checkpoint that scored best on its own few episodes (``redgraf_env.train.train``);
among several checkpoints that best is, in part, the luckiest. The stress test therefore scores the candidates again
on **validation** episodes: a seed of their own (``validation_seed``: neither the training seed's episodes nor the
reported ones) and ``VALIDATION_FACTOR`` times as many episodes as it reports (at least ``MIN_VALIDATION``). Every
attack meets the same x[0] and weights there (common random numbers, ``redgraf_env.evaluation.evaluate``), so a
candidate's gain over the residual base is a paired difference per episode. A policy is kept only where its mean gain
clears ``MARGIN`` standard errors of that difference; otherwise the **base** is the learned attacker (its residual
action zero) and the record says so.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass

import numpy as np

from redgraf_env.agents import FOUND, LESSONS, Attack, Directional, make_attack
from redgraf_env.agents.registry import RESIDUAL_BASES
from redgraf_env.evaluation import Evaluation

MIN_VALIDATION = 64
VALIDATION_FACTOR = 4
MARGIN = 3.0
"""Standard errors of the paired gain over the base that a policy must clear to be kept. Two were too few: on
``tight`` (instance 13, RVO) a policy cleared 2.4 standard errors on 16 validation episodes (+8%) whose gain on 192
episodes of three other seeds is +0.3% (+-0.5%); with a few dozen candidates per stress test, three standard errors
on 64 episodes keep such a chance win out."""
BASE = "base"
CHECKPOINTS = ("best", "final")
"""The models of a training run that are candidates: the callback's best and the last."""


def residual_base(scores: Mapping[str, float], attacks: Mapping[str, Attack]) -> tuple[str, Attack, dict]:
    """The learned attackers' ``residual`` base: the attack of highest score among those a residual can start from,
    a formula attack (``RESIDUAL_BASES``), one a search found (``FOUND``), the ``directional`` theta that ``cem``
    fitted, or a lesson of the worst case (``LESSONS``, re-planning at every step with its lookahead: the base played
    is that stateless form, which can score otherwise than the scored one); its name, the attack it plays and the
    ``redgraf train`` overrides."""
    startable = [name for name in (*RESIDUAL_BASES, *FOUND, "cem", *LESSONS) if name in scores]
    name = max(startable, key=scores.get)
    chosen = attacks[name]
    if name == "cem":
        theta = [float(t) for t in chosen.theta]
        return name, Directional(theta), {"env.base_attack": "directional", "env.base_params.theta": theta}
    if name in LESSONS:
        params = {"replan": True, "horizon": chosen.horizon, "objective": chosen.objective}
        sets = {f"env.base_params.{k}": v for k, v in params.items()}
        return name, make_attack(name, **params), {"env.base_attack": name, **sets}
    return name, chosen, {"env.base_attack": name}


def validation_episodes(episodes: int) -> int:
    """How many validation episodes a protocol of ``episodes`` reported episodes gets."""
    return max(MIN_VALIDATION, VALIDATION_FACTOR * episodes)


def validation_seed(seed: int, training_seed: int) -> int:
    """The validation episodes' seed for the stress seed ``seed`` and one training seed: derived from both (a 31-bit
    integer, so it meets neither the reported episodes of ``seed`` nor the callback's of ``training_seed``)."""
    return int(np.random.SeedSequence([seed, training_seed, 0x5E1EC7]).generate_state(1)[0] >> 1)


@dataclass(frozen=True)
class Selection:
    """One training seed's choice: ``kept`` (a candidate's name, or ``BASE``), every candidate's mean steady max_i
    ||x_i - x*|| on the validation episodes (``scores``, the base's among them), and per policy its paired gain over
    the base there (``gain``: mean difference, ``se``: its standard error) on ``episodes`` episodes from ``seed``."""

    kept: str
    seed: int
    episodes: int
    scores: dict[str, float]
    gain: dict[str, float]
    se: dict[str, float]

    @property
    def policy_kept(self) -> bool:
        return self.kept != BASE

    def to_dict(self) -> dict:
        return {**asdict(self), "margin": MARGIN}


def paired_gain(candidate: Evaluation, base: Evaluation, metric: str = "max_dist") -> tuple[float, float]:
    """Mean and standard error of the per-episode difference in the steady ``metric`` (max_i ||x_i - x*||; -inf, 0
    where a candidate's episode is not finite: a policy that diverges is never kept)."""
    diff = candidate.per_episode[metric] - base.per_episode[metric]
    if not np.isfinite(diff).all():
        return float("-inf"), 0.0
    se = float(diff.std(ddof=1) / np.sqrt(diff.size)) if diff.size > 1 else float("inf")
    return float(diff.mean()), se


def select(
    candidates: Mapping[str, Attack],
    base: Attack,
    play: Callable[[Attack], Evaluation],
    seed: int,
    metric: str = "max_dist",
) -> Selection:
    """Score ``base`` and every candidate with ``play`` (the validation protocol, episodes drawn from ``seed``) and
    keep the candidate of highest validation mean of ``metric`` among those whose paired gain over ``base`` clears
    ``MARGIN`` standard errors, else the base."""
    base_ev = play(base)
    scores, gain, se = {BASE: base_ev.mean(metric)}, {}, {}
    for name, attack in candidates.items():
        ev = play(attack)
        scores[name] = ev.mean(metric)
        gain[name], se[name] = paired_gain(ev, base_ev, metric)
    cleared = [name for name in candidates if gain[name] - MARGIN * se[name] > 0]
    kept = max(cleared, key=scores.get, default=BASE)
    return Selection(kept, seed, len(base_ev.per_episode[metric]), scores, gain, se)
