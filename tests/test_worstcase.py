"""The exact worst case (``redgraf_env.worstcase``): the MILP against brute force, its plan replayed, and no attack
of the library above it."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from redgraf_env.agents import ATTACKS, FOUND, LESSONS, make_attack
from redgraf_env.errors import ConfigurationError
from redgraf_env.scenario import make_scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Messages, Simulator
from redgraf_env.train.cli import main
from redgraf_env.worstcase import centre, replay, state_bounds, worst_case


def small(seed: int, n: int = 4, algorithm: str = "cwtm"):
    sc = make_scenario("small", seed=seed, n=n)
    x0 = Simulator(sc, algorithm, weights="uniform").init(derive_rng(seed, "init", algorithm)).x[0]
    return sc, x0


def brute_force(sc, algorithm: str, x0: np.ndarray, grid: int = 5, margin: float = 0.0) -> float:
    """The best 2-step objective over a grid of messages per receiver and step: the ends of the reach, ``grid``
    points between, and an exact copy of every regular state (ties with a cut are where W-MSR is not monotone); with a
    y channel (SDFD) also the two values ``margin`` inside the distance filter's cut about each receiver's y_i (the
    model's own margin: at the cut itself the filter keeps both values, a different piece), and in the
    first step pairs (x, y), the y ones from a grid over the minimisers' range and copies of the y states (the last
    step's y messages act after the objective). The last step's receivers are independent, so each takes its own best candidate."""
    reg = np.flatnonzero(sc.regular)
    byz = int(np.flatnonzero(sc.byzantine)[0])
    reach = state_bounds(sc, x0, 2) + 1.0
    c = centre(sc, "x_star")
    sim = Simulator(sc, algorithm, weights="uniform")
    start = sim.start(x0)

    def candidates(state, k: int) -> np.ndarray:  # (B, N, C): per receiver
        B = len(state.x)
        fixed = np.broadcast_to(np.linspace(-reach[k], reach[k], grid), (B, sc.n, grid))
        copies = np.broadcast_to(state.x[:, None, reg, 0], (B, sc.n, len(reg)))
        if not sim.has_y:
            return np.concatenate([fixed, copies], axis=2)
        y = np.nan_to_num(state.y[..., 0])[:, :, None]  # the distance filter's cut about y_i, just inside
        D = np.abs(copies - y).max(axis=2, keepdims=True) - margin
        return np.concatenate([fixed, copies, y - D, y + D], axis=2)

    def messages(sim, values: np.ndarray, y_values: np.ndarray | None) -> Messages:
        slot = (sim.net.in_neighbours[:, :, 1:] == byz)[..., None]  # values (B, N): from the Byzantine node
        x = np.where(slot, values[:, :, None, None], 0.0)
        return Messages(x, None if not sim.has_y else np.where(slot, y_values[:, :, None, None], 0.0))

    y_cand = [0.0]
    if sim.has_y:
        y_cand = [
            *np.linspace(sc.local_minimisers[reg, 0].min(), sc.local_minimisers[reg, 0].max(), 3),
            *start.y[0, reg, 0],
        ]
    cand0 = candidates(start, 0)[0]
    per_receiver = [[(v, w) for v in cand0[r] for w in y_cand] for r in reg]
    combos = np.array(list(itertools.product(*per_receiver)))  # (B, R, 2)
    sim = Simulator([sc] * len(combos), algorithm, weights="uniform")
    values, y_values = np.zeros((len(combos), sc.n)), np.zeros((len(combos), sc.n))
    values[:, reg], y_values[:, reg] = combos[..., 0], combos[..., 1]
    state, _ = sim.step(sim.start(x0), messages(sim, values, y_values))
    cand1 = candidates(state, 1)
    best = np.full(len(combos), -np.inf)
    for j in range(cand1.shape[2]):
        values = cand1[:, :, j]
        nxt, _ = sim.step(state, messages(sim, values, np.zeros_like(values)))
        best = np.maximum(best, np.abs(nxt.x[:, reg, 0] - c).max(axis=1))
    return float(best.max())


@pytest.mark.parametrize("algorithm", ["cwtm", "sdfd", "dgd"])
def test_the_milp_is_never_beaten_by_brute_force_and_its_plan_replays(algorithm):
    """A 4-node network (3 regular, 1 Byzantine), T = 2: enumerating a grid of Byzantine messages cannot beat the
    MILP, the MILP's plan replays through the simulator to its optimum, and the grid comes close to it."""
    sc, x0 = small(3, n=4, algorithm=algorithm)
    wc = worst_case(sc, algorithm, x0, 2)
    assert wc.gap <= 1e-6 and "Optimal" in wc.status
    assert wc.replay == pytest.approx(wc.optimum, rel=1e-9)
    grid = brute_force(sc, algorithm, x0, margin=2 * wc.eps)
    assert grid <= wc.optimum * (1 + 1e-9)
    assert grid >= 0.9 * wc.optimum  # the grid holds the extreme and tied messages the optimum uses


@pytest.mark.parametrize("algorithm", ["cwtm", "sdfd"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_no_library_attack_exceeds_the_optimum(seed, algorithm):
    sc, x0 = small(seed, n=5, algorithm=algorithm)
    wc = worst_case(sc, algorithm, x0, 2)
    assert wc.replay == pytest.approx(wc.optimum, rel=1e-9)
    for name in [*ATTACKS, *FOUND, *LESSONS]:
        value = replay(sc, algorithm, x0, make_attack(name), 2, "x_star", derive_rng(seed, "attack", name))
        assert value <= wc.optimum * (1 + 1e-9), name


def test_the_contraction_centre_objective():
    sc, x0 = small(4, n=4)
    wc = worst_case(sc, "cwtm", x0, 2, objective="x_c")
    assert wc.objective == "x_c" and wc.replay == pytest.approx(wc.optimum, rel=1e-9)


def test_worstcase_command_writes_the_json_and_scores_every_attack(tmp_path):
    out = tmp_path / "wc"
    argv = ["worstcase", "--scenario-option", "n=4", "--horizon", "2", "--out", str(out), "--allow-weak-graph"]
    assert main([*argv, "--json", str(tmp_path / "wc.json")]) == 0
    payload = json.loads((tmp_path / "wc.json").read_text())
    keys = {"optimum", "status", "gap", "objective", "horizon", "weights", "seconds", "plan", "replay", "attacks"}
    assert keys <= set(payload) and len(payload["plan"]) == 2
    assert set(payload["attacks"]) == {*ATTACKS, *FOUND, *LESSONS, "whitebox"}
    assert all(s["optimality"] <= 1 + 1e-9 for s in payload["attacks"].values())
    assert (out / "optimality_cwtm.png").exists()


@pytest.mark.parametrize(("n", "seed"), [(4, 2), (5, 3)])
def test_the_two_formulations_agree(n, seed):
    """The order-statistics formulation (F = 1 on K_n) and the generic per-value one are derived independently: the
    same optimum, each replayed exactly."""
    sc, x0 = small(seed, n=n)
    fast, generic = worst_case(sc, "cwtm", x0, 2), worst_case(sc, "cwtm", x0, 2, generic=True)
    assert fast.formulation == "order statistics" and generic.formulation == "generic"
    assert fast.optimum == pytest.approx(generic.optimum, rel=1e-9)
    assert generic.replay == pytest.approx(generic.optimum, rel=1e-9)


@pytest.mark.parametrize("seed", [1, 2])
def test_no_library_attack_exceeds_the_optimum_on_rvo(seed):
    """RVO in d = 1 (the safe point through an LP per node in the simulator): the plan replays, and no formula attack
    exceeds the optimum (the searches, which simulate every candidate, are left out for time)."""
    sc, x0 = small(seed, n=5, algorithm="rvo")
    wc = worst_case(sc, "rvo", x0, 2)
    assert wc.status.startswith("Optimization terminated") and wc.replay == pytest.approx(wc.optimum, rel=1e-9)
    for name in [n for n in [*ATTACKS, *FOUND, *LESSONS] if n not in ("line_search", "cem")]:
        value = replay(sc, "rvo", x0, make_attack(name), 2, "x_star", derive_rng(seed, "attack", name))
        assert value <= wc.optimum * (1 + 1e-9), name


def test_rvo_extremes_are_pinned_and_a_rejected_presolve_is_solved_again():
    """Two bugs met at longer horizons on ``small`` RVO, seed 1 (n = 8): the MILP's smallest / largest state were
    only separators (at T = 8 it claimed 0.75906 where its plan replays to 0.75676), and at T = 6 HiGHS rejected its
    presolved optimum ("Solve error"). Both now solve and replay exactly."""
    sc, x0 = small(1, n=8, algorithm="rvo")
    for horizon in (6, 8):
        wc = worst_case(sc, "rvo", x0, horizon)
        assert wc.gap <= 1e-6 and wc.replay == pytest.approx(wc.optimum, rel=1e-9), horizon


def test_learned_attackers_are_trained_for_the_worst_case_and_scored(tmp_path):
    """``--learned``: residual PPO over the strongest base and PPO from scratch, per training seed, trained on the
    worst case's horizon and scored against its optimum; each kept only where it beats its start on validation."""
    from redgraf_env.train.specs import InstanceRef
    from redgraf_env.train.worstcase import Learning, worstcase

    where = InstanceRef(scenario="small", seed=2, options={"n": 4}, robustness_check="off")
    payload = worstcase(
        "cwtm", where, 2, out=tmp_path / "wc", attacks=["stealth", "none"], learning=Learning(256, (0, 1))
    )
    learning, scores = payload["learning"], payload["attacks"]
    assert learning["base"] == "stealth" and learning["seeds"] == [0, 1]
    for s in (0, 1):
        assert {f"learned[{s}]", f"learned_scratch[{s}]"} <= set(scores)
        chosen = learning["selection"][s]
        assert chosen["learned"]["start"] == "stealth" and chosen["learned_scratch"]["start"] == "zero_action"
        if chosen["learned"]["kept"] == "base":
            assert scores[f"learned[{s}]"]["value"] == scores["stealth"]["value"]
    assert learning["learned"]["per_seed"] == [scores[f"learned[{s}]"]["optimality"] for s in (0, 1)]
    assert all(s["optimality"] <= 1 + 1e-9 for s in scores.values())
    config = (tmp_path / "wc" / "models" / "learned-0" / "config.yaml").read_text()
    assert "horizon: 2" in config and "warm_start: 0" in config and "delta: true" in config


@pytest.mark.parametrize("objective", ["x_star", "x_c"])
def test_line_search_maximises_its_objective(objective):
    """Each step ``line_search`` plays the grid scale whose next state has the largest value of its objective."""
    from redgraf_env.agents.search import Directional, LineSearch
    from redgraf_env.rollout import OBJECTIVES

    sc = make_scenario("tight", seed=3)
    sim = Simulator([sc] * 3, "sdmmfd", weights="uniform")
    state = sim.init(np.random.default_rng(0))
    attack = LineSearch(objective=objective)

    def score(msgs):
        nxt, _ = sim.step(state, msgs, np.random.default_rng(5))
        return sim.metrics(nxt, sim.contraction_centre(nxt))[OBJECTIVES[objective]]

    chosen = score(attack(sim, state, np.random.default_rng(9)))
    best = np.max([score(Directional((a, 0.0, 0.0))(sim, state, None)) for a in attack.grid], axis=0)
    np.testing.assert_allclose(chosen, best, rtol=1e-12)
    with pytest.raises(ConfigurationError, match="objective"):
        LineSearch(objective="diameter")
