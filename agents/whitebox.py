"""The white-box attack: gradient ascent on a whole message schedule through the unrolled dynamics (torch).

An attacker that knows the instance, the filter and the dynamics (``redgraf_env.torch_dynamics``) optimises an
open-loop schedule theta (T, A, d_msg): at step k every agent a sends a_k = tanh(theta[min(k, T-1), a]) through one of
the game's codecs (``quantile`` by default, which contains the trimming filters' kept edges; or ``oriented``), the
same row to every receiver (``redgraf_env.game``). The objective is the stress test's figure, steady
max_i ||x_i - x*|| (the mean over the last 10% of the T steps; ``objective="x_c"``: max_i ||x_i - x_c||, the bound's
own quantity), smoothed by a log-sum-exp over the nodes (temperature ``tau`` per unit of distance), averaged over
``batch`` episodes from fresh x[0] and, with ``weights="random"``, fresh random weights (a torch stream: the
evaluation's streams stay unseen). A message crossing a filter's cut moves the state by a jump
that no gradient sees, so the search differentiates a surrogate whose cuts are logistic (``soft``, relative to each
row's range; ``redgraf_env.torch_dynamics``). Adam runs ``iterations`` steps from each restart: constant codec
schedules (``restarts``: 0, no push; 0.999, the honest extreme farthest from x*), and residuals over the hand-made
attacks (``bases``): their messages plus delta_k * range_r per receiver, delta = 0 at the start (the hand-made
message enters the unrolled graph as a constant of the state, a straight-through gradient). Every restart and every
optimised plan is then scored by the exact numpy simulator on ``batch`` search episodes (not the evaluation's) and the
best is kept, so the search never returns less than its best starting point under the exact dynamics. Playing it, the schedule goes through the numpy simulator like any attack (for RVO the search runs CWTM's
dynamics as a surrogate).
"""

from __future__ import annotations

import hashlib
import math
import time

import numpy as np
import torch

from redgraf_env.agents.base import Attack
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import EnvOptions, bound_game, decode
from redgraf_env.rollout import objective_metric
from redgraf_env.simulator import WEIGHTS, Messages, Simulator, State, honest_spread
from redgraf_env.torch_dynamics import TorchDynamics

CODECS = ("quantile", "oriented")

_FITS: dict[str, dict] = {}
"""Fitted searches of this process by ``_fit_key``: a fit is deterministic in (filter, alpha, the first network's
instance, the attack's parameters), so a stress test's white-box row and the warm start of its learned attackers
(``redgraf_env.train.clone``), which play on other simulators of the same instance, share one search."""
_FITTED = ("theta", "exact_scores", "plans", "history", "seconds", "policy_net")


def _fit_key(sim: Simulator, params: dict) -> str:
    """What a fit depends on, hashed: the filter, alpha, the search's parameters and the instance of the first
    network (``Scenario.fingerprint``)."""
    what = (
        sim.algorithm.name,
        np.asarray(sim.alpha).tolist(),
        sorted(params.items()),
        sim.net.scenarios[0].fingerprint,
    )
    return hashlib.sha256(repr(what).encode()).hexdigest()


class TorchCodec:
    """The game's ``quantile`` / ``oriented`` codec in torch, one row per agent for every receiver."""

    def __init__(self, sim: Simulator, mode: str, scale: float = 1.2) -> None:
        net = sim.net
        game, inst = bound_game(EnvOptions(algorithm=sim.algorithm, action_mode=mode), sim)
        self.game, self.regular_nodes = game, torch.as_tensor(inst.regular_nodes)
        self.r_star, self.out_mask = torch.as_tensor(inst.r_star), torch.as_tensor(inst.out_mask, dtype=torch.float64)
        self.mode, self.scale, self.d, self.shape = mode, scale, net.d, (net.batch, net.n, net.max_in_degree, net.d)
        self.edges = tuple(torch.as_tensor(e) for e in inst.edges)
        senders, count = net.honest_senders
        self.senders, self.count = torch.as_tensor(senders), torch.as_tensor(count)
        self.member = torch.arange(senders.shape[-1]) < self.count[..., None]  # (B, N, M) slot j holds S_i's j-th
        self.x_star = torch.as_tensor(net.x_star)
        self.regular = torch.as_tensor(net.regular)

    def residual(self, values: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """(B, N, K, d) messages rows[agent] * range_r at every Byzantine -> regular edge (0 elsewhere)."""
        b, ag, _, recv, slot = self.edges
        B = values.shape[0]
        S = torch.where(self.regular[..., None], values, 0.0)[torch.arange(B)[:, None, None], self.senders]
        S = S.transpose(-1, -2)
        member = self.member[..., None, :]
        spread = torch.where(member, S, -math.inf).amax(-1) - torch.where(member, S, math.inf).amin(-1)
        out = torch.zeros(self.shape, dtype=values.dtype)
        act = rows[ag] if rows.dim() == 2 else rows[b, ag]
        return out.index_put((b, recv, slot), act * spread[b, recv])

    def observe(self, x: torch.Tensor, y: torch.Tensor | None, k: int) -> torch.Tensor:
        """The game's joint omniscient observation (``redgraf_env.game.observe``) of torch states at step k (the
        time feature read as k mod horizon, as ``PolicyAttack`` does)."""
        B = x.shape[0]
        idx = torch.arange(B)[:, None]
        parts = [
            ((v[idx, self.regular_nodes] - self.x_star[:, None]) / self.r_star[:, None, None])
            for v in (x, y)
            if v is not None
        ]
        states = torch.cat([p.reshape(B, -1) for p in parts], dim=1).clamp(-1e6, 1e6)
        t = torch.full((B, 1), (k % self.game.options.horizon) / self.game.options.horizon, dtype=x.dtype)
        return torch.cat([states, self.out_mask.reshape(B, -1), t], dim=1)

    def messages(self, values: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """(B, N, d) channel states and (A, d) actions in [-1, 1] -> (B, N, K, d) messages."""
        b, ag, _, recv, slot = self.edges
        B = values.shape[0]
        values = torch.where(self.regular[..., None], values, 0.0)
        S = values[torch.arange(B)[:, None, None], self.senders].transpose(-1, -2)  # (B, N, d, M)
        member = self.member[..., None, :]
        act = rows[ag] if rows.dim() == 2 else rows[b, ag]  # (E, d): one row per agent, or per network and agent
        if self.mode == "oriented":
            lo = torch.where(member, S, math.inf).amin(-1)[b, recv]
            hi = torch.where(member, S, -math.inf).amax(-1)[b, recv]
            mid = 0.5 * (lo + hi)
            sign = torch.where(mid >= self.x_star[b], 1.0, -1.0)
            msg = mid + 0.5 * self.scale * act * sign * (hi - lo)
        else:
            ordered = torch.sort(torch.where(member, S, math.inf), dim=-1).values[b, recv]  # (E, d, M)
            count = self.count[b, recv][:, None].expand(-1, self.d)
            top = torch.gather(ordered, -1, (count - 1)[..., None])[..., 0]
            mid = 0.5 * (ordered[..., 0] + top)
            up = mid >= self.x_star[b]
            t = torch.where(up, (act + 1) / 2, (1 - act) / 2) * (count - 1)
            lo_i = torch.floor(t).detach().long().clamp(max=ordered.shape[-1] - 1)
            hi_i = torch.minimum(lo_i + 1, count - 1)
            a = torch.gather(ordered, -1, lo_i[..., None])[..., 0]
            c = torch.gather(ordered, -1, hi_i[..., None])[..., 0]
            msg = a + (t - lo_i) * (c - a)
        out = torch.zeros(self.shape, dtype=values.dtype)
        return out.index_put((b, recv, slot), msg)


class WhiteBox(Attack):
    """Gradient ascent on a message schedule through the unrolled dynamics (module docstring). Fitted at ``reset``,
    once per instance and process (``_FITS``; its cost in ``seconds``, its objective per iteration in ``history``)."""

    name = "whitebox"

    def __init__(
        self,
        codec: str = "quantile",
        horizon: int = 150,
        iterations: int = 25,
        batch: int = 4,
        lr: float = 0.1,
        tau: float = 50.0,
        restarts: tuple[float, ...] = (0.0, 0.999),
        bases: tuple[str, ...] = ("stealth", "mimic"),
        soft: float = 0.05,
        policy: bool = True,
        policy_lr: float = 3e-3,
        seed: int = 0,
        objective: str = "x_star",
        weights: str = "random",
    ) -> None:
        if codec not in CODECS:
            raise ValueError(f"codec must be one of {CODECS}, got {codec!r}")
        objective_metric(objective)
        if weights not in WEIGHTS:
            raise ConfigurationError(f"whitebox: weights must be one of {WEIGHTS}, got {weights!r}")
        self.params = {k: v for k, v in locals().items() if k != "self"}  # the constructor's arguments
        self.codec, self.horizon, self.iterations, self.batch = codec, horizon, iterations, batch
        self.lr, self.tau, self.restarts, self.soft, self.seed = lr, tau, restarts, soft, seed
        self.bases, self.policy, self.policy_lr = bases, policy, policy_lr
        self.objective, self.weights = objective, weights
        self.policy_net: torch.nn.Module | None = None
        self.theta: np.ndarray | None = None
        self.history: list[list[float]] = []
        self.seconds = 0.0
        self._fitted_for: Simulator | None = None
        self._replay = None

    def _objective(self, dyn, codec, plan, theta, x0, y0, net_t, gen, search) -> torch.Tensor:
        """Smoothed steady max_i ||x_i - point|| of one batch of episodes under the plan (``None``: the codec schedule
        tanh(theta); a base attack: its messages plus theta * range_r); point: x*, or x_c (c*, or with an auxiliary
        state the regular mean of y, like ``Simulator.contraction_centre``)."""
        x, y = x0, y0
        tail, total = max(1, round(0.1 * self.horizon)), 0.0
        point, reg = net_t
        rng = np.random.default_rng(self.seed)
        regular = search.net.regular[..., None]
        for k in range(self.horizon):
            d = codec.d
            if plan is None or isinstance(plan, torch.nn.Module):
                rows = torch.tanh(theta[k]) if plan is None else torch.tanh(plan(codec.observe(x, y, k)))
                rows = rows if plan is None else rows.reshape(x.shape[0], -1, 2 * d if dyn.has_y else d)
                mx = codec.messages(x, rows[..., :d])
                my = codec.messages(y, rows[..., d:]) if dyn.has_y else None
            else:
                np_state = State(
                    np.where(regular, x.detach().numpy(), np.nan),
                    None if y is None else np.where(regular, y.detach().numpy(), np.nan),
                    k,
                )
                base = plan(search, np_state, rng)
                mx = torch.as_tensor(base.x) + codec.residual(x.detach(), theta[k, :, :d])
                my = torch.as_tensor(base.y) + codec.residual(y.detach(), theta[k, :, d:]) if dyn.has_y else None
            x, y = dyn.step(x, y, mx, my, gen)
            if k >= self.horizon - tail:
                if self.objective == "x_c" and dyn.has_y:
                    point = (y * reg[..., None]).sum(1) / reg.sum(1, keepdim=True)
                dist = torch.where(reg, torch.linalg.vector_norm(x - point[:, None], dim=-1), -math.inf)
                total = total + torch.logsumexp(self.tau * dist, dim=1).mean() / self.tau
        return total / tail

    def fit(self, sim: Simulator) -> np.ndarray:
        start = time.perf_counter()
        torch.manual_seed(self.seed)
        scenario = sim.net.scenarios[0]
        search = Simulator([scenario] * self.batch, sim.algorithm, weights=self.weights, alpha=sim.alpha)
        surrogate = "cwtm" if sim.algorithm.name == "rvo" else None
        dyn = TorchDynamics(search.net, sim.algorithm.name, sim.alpha, surrogate=surrogate, soft=self.soft)
        codec = TorchCodec(search, self.codec)
        n_agents = int(scenario.byzantine.sum())
        d_msg = scenario.d * (2 if dyn.has_y else 1)
        point = search.net.x_star if self.objective == "x_star" else search.net.c_star
        net_t = (torch.as_tensor(point), torch.as_tensor(search.net.regular))
        gen = torch.Generator().manual_seed(self.seed) if self.weights == "random" else None
        from redgraf_env.agents.registry import make_attack

        starts = [(None, math.atanh(v), f"{self.codec} {v:g}") for v in self.restarts]
        starts += [(name, 0.0, f"{name} + residual") for name in self.bases]
        candidates, self.history, self.plans = [], [], []
        for base_name, value, label in starts:
            plan = None if base_name is None else make_attack(base_name)
            theta = torch.full((self.horizon, n_agents, d_msg), value, dtype=torch.float64)
            schedule = (lambda t: torch.tanh(t)) if plan is None else (lambda t: t)
            candidates.append((base_name, schedule(theta).numpy().copy()))  # theta moves in place
            self.plans.append((label, False))
            theta.requires_grad_(True)
            curve, best = self._ascend(
                [theta],
                self.lr,
                search,
                lambda x0, y0, plan=plan, theta=theta: self._objective(
                    dyn, codec, plan, theta, x0, y0, net_t, gen, search
                ),
                lambda theta=theta, schedule=schedule: schedule(theta.detach()).numpy().copy(),
            )
            if best is not None:
                candidates.append((base_name, best))
                self.plans.append((label, True))
            self.history.append(curve)
        if self.policy:
            candidates += self._fit_policy(dyn, codec, search, net_t, gen, n_agents, d_msg)
        self.exact_scores = [self._exact(search, plan) for plan in candidates]
        self.seconds = time.perf_counter() - start
        return candidates[int(np.argmax(self.exact_scores))]

    def _ascend(self, params, lr: float, search: Simulator, objective, snapshot):
        """Adam on ``params`` for ``iterations`` steps, each scoring ``objective(x0, y0)`` on fresh search episodes;
        returns the objective per step and ``snapshot()`` of the parameters that scored best (None without steps)."""
        opt = torch.optim.Adam(params, lr=lr)
        curve, best, best_score = [], None, -math.inf
        for it in range(self.iterations):
            s0 = search.init(np.random.default_rng([self.seed, it]))
            x0 = torch.as_tensor(np.nan_to_num(s0.x))
            y0 = None if s0.y is None else torch.as_tensor(np.nan_to_num(s0.y))
            score = objective(x0, y0)
            if score.item() > best_score:  # the parameters that gave this score, before the update
                best_score, best = score.item(), snapshot()
            opt.zero_grad()
            (-score).backward()
            opt.step()
            curve.append(score.item())
        return curve, best

    def _fit_policy(self, dyn, codec, search, net_t, gen, n_agents: int, d_msg: int) -> list[tuple[str, object]]:
        """The closed-loop variant: an MLP (64, 64, tanh) of the game's joint observation whose tanh output is every
        agent's row, trained by backpropagation through the unrolled dynamics (the analytic policy gradient), started
        at the codec's constant 0.999 (last layer 0, bias atanh(0.999)). Returns the start and the trained policy."""
        import copy

        n_obs = codec.game.obs_size(joint=True)
        net = torch.nn.Sequential(
            torch.nn.Linear(n_obs, 64),
            torch.nn.Tanh(),
            torch.nn.Linear(64, 64),
            torch.nn.Tanh(),
            torch.nn.Linear(64, n_agents * d_msg),
        ).double()
        torch.nn.init.zeros_(net[-1].weight)
        torch.nn.init.constant_(net[-1].bias, math.atanh(0.999))
        start = copy.deepcopy(net)
        curve, best = self._ascend(
            list(net.parameters()),
            self.policy_lr,
            search,
            lambda x0, y0: self._objective(dyn, codec, net, None, x0, y0, net_t, gen, search),
            lambda: copy.deepcopy(net),
        )
        best = start if best is None else best
        self.history.append(curve)
        self.plans += [("policy", False), ("policy", True)]
        self.policy_net = best
        return [("policy", start), ("policy", best)]

    def _exact(self, search: Simulator, plan: tuple[str | None, np.ndarray]) -> float:
        """The steady objective of a plan under the exact simulator on the search episodes."""
        from redgraf_env.rollout import rollout, steady

        run = rollout(search, _Replay(self.codec, *plan), self.horizon, np.random.default_rng([self.seed, 2**31]))
        return float(steady(run.metrics[objective_metric(self.objective)]).mean())

    def report(self) -> dict:
        """The last search: its cost, its objective, every candidate plan's exact score (the steady objective) on the
        search episodes, the one played."""
        best = int(np.argmax(self.exact_scores))
        return {
            "seconds": self.seconds,
            "iterations": self.iterations,
            "objective": self.objective,
            "candidates": [
                {"plan": p, "optimised": o, "exact_score": s}
                for (p, o), s in zip(self.plans, self.exact_scores, strict=True)
            ],
            "chosen": {"plan": self.plans[best][0], "optimised": self.plans[best][1]},
        }

    def reset(self, sim, state, rng):
        if self._fitted_for is not sim:
            key = _fit_key(sim, self.params)
            if key not in _FITS:
                self.theta = self.fit(sim)
                _FITS[key] = {name: getattr(self, name) for name in _FITTED}
            for name, value in _FITS[key].items():
                setattr(self, name, value)
            self._replay, self._fitted_for = _Replay(self.codec, *self.theta), sim
        self._replay.reset(sim, state, rng)

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator) -> Messages:
        if self._fitted_for is not sim:
            self.reset(sim, state, rng)
        return self._replay(sim, state, rng)


class _Replay:
    """Plays a plan: with no base, a schedule (T, A, d_msg) of rows in [-1, 1] through the game's codec; with a base
    attack, its messages plus schedule[k] * range_r per receiver. The last row after T steps."""

    def __init__(self, codec: str, base: str | None, schedule) -> None:
        from redgraf_env.agents.registry import make_attack

        self.codec, self.schedule = codec, schedule
        self.base = None if base in (None, "policy") else make_attack(base)
        self.closed_loop = base == "policy"  # schedule is then the policy network
        self._bound = None

    def reset(self, sim, state, rng) -> None:
        if self.base is not None:
            self.base.reset(sim, state, rng)

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator) -> Messages:
        if self._bound is None or self._bound[0] is not sim:
            game, inst = bound_game(EnvOptions(algorithm=sim.algorithm, action_mode=self.codec), sim)
            torch_codec = TorchCodec(sim, self.codec) if self.closed_loop else None
            self._bound = (sim, game, inst, torch_codec)
        _, game, inst, torch_codec = self._bound
        if self.closed_loop:
            obs = torch_codec.observe(
                torch.as_tensor(np.nan_to_num(state.x)),
                None if state.y is None else torch.as_tensor(np.nan_to_num(state.y)),
                state.k,
            )
            with torch.no_grad():
                rows = torch.tanh(self.schedule(obs)).numpy().reshape(sim.net.batch, game.n_agents, 1, game.d_msg)
            return decode(game, inst, state, rows)
        rows = self.schedule[min(state.k, len(self.schedule) - 1)]
        if self.base is None:
            actions = np.broadcast_to(rows[None, :, None, :], (sim.net.batch, game.n_agents, 1, game.d_msg))
            return decode(game, inst, state, actions)
        msgs = self.base(sim, state, rng)
        b, ag, _, recv, slot = inst.edges
        d = game.d
        out = []
        for c, (values, sent) in enumerate([(state.x, msgs.x)] + ([(state.y, msgs.y)] if sim.has_y else [])):
            spread = honest_spread(sim.net, values)[1]
            sent = np.array(sent, dtype=float)
            sent[b, recv, slot] += rows[ag, c * d : (c + 1) * d] * spread[b, recv]
            out.append(sent)
        return Messages(out[0], out[1] if sim.has_y else None)
