"""The fused step equals the composition of the standard operations bit for bit; the plain numpy baseline equals it."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra.numpy import arrays
from test_hostile import SCENARIO, D, K, N, crafted, message_arrays, state_arrays

from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Messages, Simulator, State, random_messages
from redgraf_env.train import baseline

FUSED = ["dgd", "cwtm", "sdfd", "sdmmfd", "rvo"]


def both(scenarios, algorithm, weights="random"):
    return (Simulator(scenarios, algorithm, weights=weights, fused=f) for f in (True, False))


def assert_same_step(fused, ref, state, msgs, seed):
    """One step of each from the same state, messages and rng: identical outputs, identical rng consumed."""
    r_f, r_r = np.random.default_rng(seed), np.random.default_rng(seed)
    (a, ia), (b, ib) = fused.step(state, msgs, r_f), ref.step(state, msgs, r_r)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(ia["x_tilde"], ib["x_tilde"])
    if ref.has_y:
        np.testing.assert_array_equal(a.y, b.y)
    for key in ("rejected", "clipped", "fallback"):
        np.testing.assert_array_equal(ia[key], ib[key])
    assert r_f.integers(2**62) == r_r.integers(2**62)
    return b, ib


def hostile(msgs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A third of the coordinates replaced by NaN, inf, 1e300 or copies of regular values (on the cut points)."""
    pool = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e15, 0.0])
    out = msgs.copy()
    pick = rng.random(out.shape) < 0.3
    out[pick] = rng.choice(pool, size=pick.sum())
    return out


@pytest.mark.parametrize("algorithm", FUSED)
@pytest.mark.parametrize("weights", ["random", "uniform"])
def test_fused_equals_reference_on_mixed_instances(algorithm, weights):
    """Five instances with different graphs (so different in-degrees within a block; 200 receivers in blocks of 64),
    three steps of random messages, then hostile ones (discarded slots: the dynamic-V path)."""
    scenarios = [make_scenario("paper", seed=s) for s in range(5)]
    fused, ref = both(scenarios, algorithm, weights)
    rng = np.random.default_rng(2)
    state = ref.init(rng)
    for k in range(5):
        msgs = random_messages(ref, state, rng)
        if k >= 3:
            msgs = Messages(hostile(msgs.x, rng), None if msgs.y is None else hostile(msgs.y, rng))
        state, info = assert_same_step(fused, ref, state, msgs, seed=10 + k)
        assert (info["rejected"].sum() > 0) == (k >= 3)


@pytest.mark.parametrize("algorithm", FUSED)
@settings(max_examples=40, deadline=None)
@given(x=state_arrays, y=state_arrays, msgs=message_arrays, msgs_y=message_arrays, copy_mask=arrays(bool, (1, N, K, D)))
def test_fused_equals_reference_on_adversarial_messages(algorithm, x, y, msgs, msgs_y, copy_mask):
    fused, ref = both(SCENARIO, algorithm)
    reg = SCENARIO.regular[None, :, None]
    state = State(np.where(reg, x, np.nan), np.where(reg, y, np.nan) if ref.has_y else None)
    assert_same_step(fused, ref, state, Messages(crafted(x, msgs, copy_mask), msgs_y if ref.has_y else None), seed=1)


@pytest.mark.parametrize("algorithm", baseline.ALGORITHMS)
def test_numpy_baseline_equals_the_simulator(paper44, algorithm):
    """train/baseline.py (sort, mask, average; the bench's baseline) is an independent implementation of the step."""
    sim = Simulator([paper44] * 3, algorithm, weights="uniform")
    rng = np.random.default_rng(3)
    state = sim.init(rng)
    msgs = random_messages(sim, state, rng)
    nxt, _ = sim.step(state, msgs)
    x, y = baseline.step(sim, state, msgs.x, msgs.y, None)
    reg = sim.net.regular
    np.testing.assert_allclose(x[reg], nxt.x[reg], rtol=1e-12, atol=1e-12)
    if sim.has_y:
        np.testing.assert_allclose(y[reg], nxt.y[reg], rtol=1e-12, atol=1e-12)


def test_an_algorithm_with_its_own_filter_is_not_fused(paper44):
    """A variant of a registered algorithm (same name, another filt) runs its own filter, never the fused kernel."""
    import dataclasses

    from redgraf_env.algorithms import ALGORITHMS, Filtered

    def keep_own(X, Y, V, f, w):
        return Filtered(X[..., 0], Y[..., 0] if Y is not None else None)

    variant = dataclasses.replace(ALGORITHMS["cwtm"], filt=keep_own)
    sim = Simulator([paper44], variant)
    assert not sim.fused and Simulator([paper44], "cwtm").fused
    rng = np.random.default_rng(0)
    state = sim.init(rng)
    _, info = sim.step(state, random_messages(sim, state, rng), rng)
    np.testing.assert_array_equal(info["x_tilde"][0, paper44.regular], state.x[0, paper44.regular])


@pytest.mark.parametrize("d", [1, 3])
@pytest.mark.parametrize("algorithm", FUSED)
def test_fused_equals_reference_in_other_dimensions(algorithm, d):
    """The gradient's products and the distances' squares are summed in coordinate order on both paths."""
    sc = make_scenario("paper", seed=3, n=30, F=1, d=d, graph="complete", byzantine=(0,))
    fused, ref = both([sc] * 3, algorithm)
    rng = np.random.default_rng(1)
    state = ref.init(rng)
    for k in range(3):
        state, _ = assert_same_step(fused, ref, state, random_messages(ref, state, rng), seed=k)
