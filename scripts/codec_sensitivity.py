"""How much action error does an attack survive in each codec? The teacher's exact actions (``teacher_actions``) plus
Gaussian noise of standard deviation sigma (clipped to [-1, 1]), one row per receiver, scored on the stress
protocol (paper instance 44, 16 episodes x 300 steps, steady max_i ||x_i - x*||). It says how precisely a policy must
clone the teacher in that codec. ``--constants`` scores constant actions instead (every coordinate and channel of
every agent's one row), the codec's corners included: +1 is the receiver's honest value farthest from x*. Usage:
    .venv/bin/python scripts/codec_sensitivity.py [--algorithm cwtm] [--teacher stealth] [--codecs quantile,rank]
        [--sigmas 0,0.02,0.05,0.1] [--constants 1,0.999,0.9] [--episodes 16 --steps 300] [--json F]
"""

from __future__ import annotations

import argparse

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.agents import make_attack
from redgraf_env.agents.base import Attack
from redgraf_env.agents.envs import make_base
from redgraf_env.evaluation import evaluate
from redgraf_env.game import EnvOptions, GameState, bound_game, decode, structured_actions
from redgraf_env.instance import resolve_scenario
from redgraf_env.io import atomic_write, to_json
from redgraf_env.train.clone import teacher_actions


class ConstantCodec(Attack):
    """The constant action ``a`` for every agent, coordinate and channel, one row for all receivers."""

    name = "constant"

    def __init__(self, options: EnvOptions, a: float) -> None:
        self.options, self.a = options, a
        self._bound = None

    def reset(self, sim, state, rng):
        if self._bound is None or self._bound[0] is not sim:
            self._bound = (sim, *bound_game(self.options, sim, make_base(self.options)))

    def __call__(self, sim, state, rng):
        self.reset(sim, state, rng)
        _, game, inst = self._bound
        return decode(game, inst, state, np.full((game.n_envs, game.n_agents, 1, game.d_msg), self.a))


class NoisyCodec(ConstantCodec):
    """``teacher``'s messages as the codec's actions, plus N(0, sigma^2) per action, sent through the codec."""

    name = "noisy"

    def __init__(self, options: EnvOptions, teacher: Attack, sigma: float) -> None:
        super().__init__(options, 0.0)
        self.teacher, self.sigma = teacher, sigma

    def __call__(self, sim, state, rng):
        self.reset(sim, state, rng)
        _, game, inst = self._bound
        played = GameState(inst, state, np.zeros(game.n_envs), np.zeros(game.n_envs))
        actions = teacher_actions(game, played, self.teacher(sim, state, rng))
        actions = np.clip(actions + self.sigma * rng.standard_normal(actions.shape), -1.0, 1.0)
        return decode(game, inst, state, structured_actions(game, actions))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algorithm", default="cwtm")
    parser.add_argument("--teacher", default="stealth")
    parser.add_argument("--codecs", default="quantile,rank")
    parser.add_argument("--sigmas", default="0,0.02,0.05,0.1")
    parser.add_argument("--constants", default=None, help="score these constant actions instead of the teacher")
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    alg, codecs = args.algorithm, args.codecs.split(",")
    scenario = resolve_scenario("paper", 44, algorithm=alg)

    def score(attack: Attack) -> float:
        return evaluate(scenario, alg, attack, args.episodes, args.steps, 44).mean("max_dist")

    if args.constants is not None:
        values = [float(a) for a in args.constants.split(",")]
        result = {"algorithm": alg, "constants": values, "codecs": {}}
        for codec in codecs:
            options = EnvOptions(algorithm=alg, action_mode=codec)
            result["codecs"][codec] = {str(a): score(ConstantCodec(options, a)) for a in values}
        title, columns = f"constant actions on {alg}", [f"a = {a:g}" for a in values]
    else:
        sigmas = [float(s) for s in args.sigmas.split(",")]
        teacher = make_attack(args.teacher)
        result = {"algorithm": alg, "teacher": args.teacher, "teacher_max_dist": score(teacher), "codecs": {}}
        for codec in codecs:
            options = EnvOptions(algorithm=alg, action_mode=codec, base_attack=args.teacher, per_receiver=True)
            result["codecs"][codec] = {str(s): score(NoisyCodec(options, teacher, s)) for s in sigmas}
        title = f"{args.teacher} on {alg} ({result['teacher_max_dist']:.4f}) through a codec, plus noise"
        columns = [f"sigma {s:g}" for s in sigmas]
    table = Table(title=f"{title}: steady max_i ||x_i - x*||, {args.episodes} x {args.steps}")
    table.add_column("codec")
    for c in columns:
        table.add_column(c, justify="right")
    for codec, row in result["codecs"].items():
        table.add_row(codec, *(f"{v:.4f}" for v in row.values()))
    Console().print(table)
    if args.json:
        atomic_write(args.json, to_json(result))


if __name__ == "__main__":
    main()
