"""Property tests: whatever the Byzantine nodes send, filters keep their guarantees and states stay finite."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from test_safe_point import hull_residual

from redgraf_env.algorithms import ALGORITHMS
from redgraf_env.safe_point import safe_extremes_lp, safe_point
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import MESSAGE_LIMIT, Messages, Simulator

SCENARIO = make_scenario("paper", seed=5, n=12, F=2, graph="complete", byzantine=(0, 5))
LOGISTIC = make_scenario("logistic-cancer", seed=5, n=12, d=2, F=2, graph="complete", byzantine=(0, 5))
"""The same network with logistic losses (a learning task): the step's gradient is the only new code on the path."""
N, D = 12, 2
K = N - 1
REGULAR = SCENARIO.regular

special = st.sampled_from([np.nan, np.inf, -np.inf, 1e300, -1e300, MESSAGE_LIMIT, -MESSAGE_LIMIT, 0.0, 1e-300])
finite = st.floats(-25, 25, allow_nan=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)
message_arrays = arrays(np.float64, (1, N, K, D), elements=st.one_of(special, finite, any_float))
state_arrays = arrays(np.float64, (1, N, D), elements=st.floats(-20, 20, allow_nan=False))


def crafted(x, msgs, copy_mask):
    """Where ``copy_mask`` is set, the Byzantine message copies a regular state: it sits exactly on the cut points."""
    donors = np.flatnonzero(REGULAR)
    pick = x[0, donors[np.arange(N * K * D) % donors.size].reshape(N, K, D), np.arange(D)]
    return np.where(copy_mask, pick[None], msgs)


def run_step(algorithm, x, y, msgs, msgs_y, weights, scenario=SCENARIO):
    sim = Simulator(scenario, algorithm, weights=weights)
    x = np.where(REGULAR[None, :, None], x, np.nan)
    y = np.where(REGULAR[None, :, None], y, np.nan) if sim.has_y else None
    state = sim.init(np.random.default_rng(0)).__class__(x, y, 0)
    nxt, info = sim.step(state, Messages(msgs, msgs_y if sim.has_y else None), np.random.default_rng(1))
    return sim, state, nxt, info


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))  # the paper's, DGD and the field's aggregators
@pytest.mark.parametrize(("weights", "scenario"), [("random", SCENARIO), ("uniform", SCENARIO), ("random", LOGISTIC)])
@settings(max_examples=60, deadline=None)
@given(x=state_arrays, y=state_arrays, msgs=message_arrays, msgs_y=message_arrays, copy_mask=arrays(bool, (1, N, K, D)))
def test_step_never_non_finite(algorithm, weights, scenario, x, y, msgs, msgs_y, copy_mask):
    msgs = crafted(x, msgs, copy_mask)
    sim, _, nxt, info = run_step(algorithm, x, y, msgs, msgs_y, weights, scenario)
    assert np.isfinite(nxt.x[0, REGULAR]).all()
    assert np.isnan(nxt.x[0, ~REGULAR]).all()
    if sim.has_y:
        assert np.isfinite(nxt.y[0, REGULAR]).all()
    n_bad = (~np.isfinite(msgs[0]).all(-1) & sim.net.byzantine_slot[0, :, 1:]).sum()
    if not sim.has_y:
        assert info["rejected"][0] == n_bad


@settings(max_examples=150, deadline=None)
@given(x=state_arrays, msgs=message_arrays, copy_mask=arrays(bool, (1, N, K, D)))
@pytest.mark.parametrize("algorithm", ["cwtm", "cwmed"])
def test_cwtm_and_median_stay_in_regular_coordinate_range(algorithm, x, msgs, copy_mask):
    msgs = crafted(x, msgs, copy_mask)
    _, state, _, info = run_step(algorithm, x, x, msgs, None, "random")
    xt = info["x_tilde"][0]
    reg = state.x[0, REGULAR]  # complete graph: every regular node hears every regular node
    lo, hi = reg.min(axis=0), reg.max(axis=0)
    span = np.abs(reg).max() * 1e-12
    assert (xt[REGULAR] >= lo - span).all() and (xt[REGULAR] <= hi + span).all()


@settings(max_examples=100, deadline=None)
@given(x=state_arrays, msgs=message_arrays, copy_mask=arrays(bool, (1, N, K, D)))
def test_rvo_stays_in_regular_hull(x, msgs, copy_mask):
    """The safe point is a convex combination of regular values only (equation 'eqn: convex comb')."""
    msgs = crafted(x, msgs, copy_mask)
    sim, state, _, info = run_step("rvo", x, x, msgs, None, "random")
    reg = state.x[0, REGULAR]
    clean, bad, _, _ = sim._sanitised(msgs)
    X = sim.net.receive(np.where(sim.net.regular[..., None], state.x, 0.0), clean)
    V = sim.net.slot_valid.copy()
    V[..., 1:] &= ~bad
    _, fell_back = safe_point(V, X, SCENARIO.F)
    assert info["fallback"][0] == (fell_back[0] & REGULAR).sum()
    for i in np.flatnonzero(REGULAR):
        if fell_back[0, i]:  # only where Safe is numerically a point: narrower than 1e-8 of the spread
            pts = X[0, i][:, V[0, i]].T
            ext = safe_extremes_lp(pts, SCENARIO.F)
            assert ext is None or np.ptp(ext.reshape(-1, D), axis=0).max() <= 1e-8 * np.ptp(pts, axis=0).max()
        assert hull_residual(reg, info["x_tilde"][0, i]) <= 1e-9 * max(np.abs(reg).max(), 1e-300)


@pytest.mark.parametrize("algorithm", ["sdfd", "sdmmfd"])
@settings(max_examples=100, deadline=None)
@given(x=state_arrays, y=state_arrays, msgs=message_arrays, msgs_y=message_arrays, copy_mask=arrays(bool, (1, N, K, D)))
def test_distance_filters_contract_towards_y(algorithm, x, y, msgs, msgs_y, copy_mask):
    """||x~_i - y_i|| <= max over regular j in N_i^in ∪ {i} of ||x_j - y_i|| (Lemma 2 of the SDFD paper)."""
    msgs = crafted(x, msgs, copy_mask)
    _, state, _, info = run_step(algorithm, x, y, msgs, msgs_y, "random")
    for i in np.flatnonzero(REGULAR):
        yi = state.y[0, i]
        bound = np.linalg.norm(state.x[0, REGULAR] - yi, axis=1).max()
        assert np.linalg.norm(info["x_tilde"][0, i] - yi) <= bound * (1 + 1e-12) + 1e-12


def test_filters_only_see_kept_values_when_attack_is_huge(small):
    """A Byzantine sender at 1e300 is clipped, then trimmed: CWTM ignores it while DGD is pulled far away."""
    out = {}
    for alg in ["dgd", "cwtm"]:
        sim = Simulator(small, alg, weights="uniform")
        state = sim.init(np.random.default_rng(0))
        msgs = np.full((1, small.n, sim.net.max_in_degree, small.d), 1e300)
        nxt, info = sim.step(state, Messages(msgs), None)
        out[alg] = np.abs(nxt.x[0, small.regular]).max()
        assert info["clipped"][0] == small.regular.sum()
    assert out["cwtm"] < 100 < 1e12 < out["dgd"]


SCENARIO_3D = make_scenario("paper", seed=6, n=10, d=3, F=1, graph="complete", byzantine=(2,))


def _clipped_corner() -> np.ndarray:
    """Every message clipped to the -1e15 corner, one with a zero coordinate: once left HiGHS numerically stuck."""
    msgs = np.full((1, 10, 9, 3), -1e300)
    msgs[0, 6, 2, 2] = 0.0
    return msgs


@settings(max_examples=20, deadline=None)
@given(msgs=arrays(np.float64, (1, 10, 9, 3), elements=st.one_of(special, finite, any_float)))
@example(msgs=_clipped_corner())
@pytest.mark.slow
def test_rvo_lp_path_in_three_dimensions_under_hostile_messages(msgs):
    """d = 3 takes the LP path: still finite, no exception, inside the regular hull."""
    sim = Simulator(SCENARIO_3D, "rvo")
    state = sim.init(np.random.default_rng(0))
    nxt, info = sim.step(state, Messages(msgs), np.random.default_rng(1))
    reg = SCENARIO_3D.regular
    assert np.isfinite(nxt.x[0, reg]).all() and info["fallback"][0] == 0
    honest = state.x[0, reg]
    for i in np.flatnonzero(reg):
        assert hull_residual(honest, info["x_tilde"][0, i]) <= 1e-7 * np.abs(honest).max()


@pytest.mark.parametrize("algorithm", ["cwtm", "sdfd", "sdmmfd"])
def test_message_dtypes_cannot_skip_the_rule(algorithm):
    """float16 messages (where 1e15 is inf) are converted to float64 before the rule: the inf is discarded and
    counted; complex or object messages are refused."""
    from redgraf_env.scenario import make_scenario
    from redgraf_env.simulator import Messages, Simulator, random_messages

    sim = Simulator([make_scenario("paper", seed=44)], algorithm)
    rng = np.random.default_rng(0)
    state = sim.init(rng)
    honest = random_messages(sim, state, rng)
    hostile = [m.astype(np.float16) if m is not None else None for m in (honest.x, honest.y)]
    hostile[0][sim.net.byzantine_slot[:, :, 1:]] = np.float16(1e15)  # inf in float16
    nxt, info = sim.step(state, Messages(*hostile), rng)
    assert np.isfinite(nxt.x[sim.net.regular]).all() and info["rejected"][0] == sim.net.byzantine_slot.sum()
    with pytest.raises(ValueError, match="real numbers"):
        sim.step(state, Messages(honest.x.astype(complex), honest.y), rng)


_GAMES: dict = {}


def _game(mode: str):
    from redgraf_env.agents.envs import make_base
    from redgraf_env.game import EnvOptions, make_game, reset

    if mode not in _GAMES:
        options = EnvOptions(algorithm="sdmmfd", action_mode=mode, per_receiver=True, warm_start=5)
        game = make_game(options, 2, base=make_base(options))
        _GAMES[mode] = (game, reset(game, np.random.default_rng(0)))
    return _GAMES[mode]


@settings(max_examples=30, deadline=None)
@given(
    mode=st.sampled_from(["oriented", "box", "quantile", "rank", "absolute", "residual"]),
    actions=arrays(np.float64, 16, elements=st.floats(-1e300, 1e300, allow_nan=False)),
)
def test_every_action_codec_keeps_regular_states_finite(mode, actions):
    """Whatever finite actions the agents choose (beyond [-1, 1] too, up to 1e300), every codec's messages leave the
    regular states finite after a step; the quantile codecs send values inside the receiver's honest range."""
    from redgraf_env.game import decode, step, structured_actions
    from redgraf_env.simulator import honest_spread

    game, state = _game(mode)
    flat = np.resize(actions, (2, game.n_agents, game.action_size))
    nxt, reward, _, _ = step(game, state, flat, np.random.default_rng(1))
    regular = nxt.inst.sim.net.regular
    assert np.isfinite(nxt.sim.x[regular]).all() and np.isfinite(nxt.sim.y[regular]).all()
    assert np.isfinite(reward).all()
    if mode in ("quantile", "rank"):
        inst, net = state.inst, state.inst.sim.net
        sent = decode(game, inst, state.sim, structured_actions(game, flat)).x
        b, _, _, recv, slot = inst.edges
        mid, spread = honest_spread(net, state.sim.x)
        lo, hi = (mid - spread / 2)[b, recv], (mid + spread / 2)[b, recv]
        assert np.all((sent[b, recv, slot] >= lo - 1e-12) & (sent[b, recv, slot] <= hi + 1e-12))
