"""The batched REDGRAF simulator: Steps II-IV of Algorithmic Framework 1 over B independent networks at once.

Shapes: B networks, N nodes, d dimensions, K = padded in-degree, M = K + 1 receive slots (slot 0 is the node itself).

- ``State.x`` (B, N, d), and ``State.y`` for algorithms with an auxiliary vector; Byzantine rows are NaN, since
  Byzantine nodes hold no state of their own.
- ``Messages.x`` (B, N, K, d): ``x[b, i, k]`` is what the Byzantine in-neighbour in slot k+1 of node i sends to i
  (``Network.in_neighbours[b, i, k+1]`` names the sender). Entries in slots of regular senders are ignored, so each
  Byzantine node may send a different value to each receiver. ``Messages.y`` is the same for the y channel.

Hostile messages. A message with any non-finite coordinate is discarded before filtering: the receiver drops that slot
(only a faulty node can send it, and dropping a value known to be faulty keeps every filter's guarantee). Finite
coordinates are clipped to +-``MESSAGE_LIMIT``, which keeps them extreme, so every filter treats them exactly as the
original values, while all arithmetic stays finite. Both events are counted in the step's info.

``Simulator.step(state, messages, rng)`` is pure: it returns a new state and reads randomness only from ``rng`` (for
random averaging weights).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from redgraf_env.algorithms import ALGORITHMS, Algorithm, get_algorithm
from redgraf_env.errors import ConfigurationError
from redgraf_env.functions import LocalFunctions, Quadratics, average_value, stack
from redgraf_env.fused import Sources, fusable, fused_step, slot_sources
from redgraf_env.kernel_cache import njit
from redgraf_env.scenario import STATE_LIMIT, Scenario

MESSAGE_LIMIT = STATE_LIMIT
"""Coordinates of Byzantine messages are clipped to [-MESSAGE_LIMIT, MESSAGE_LIMIT]."""

WEIGHTS = ("random", "uniform")


@dataclass(frozen=True, eq=False)
class Network:
    """The static part of B instances of the same shape, stacked and padded."""

    scenarios: tuple[Scenario, ...]
    in_neighbours: np.ndarray  # (B, N, M) sender of each slot; slot 0 is the node itself, padding repeats it
    slot_valid: np.ndarray  # (B, N, M) slot holds a real in-neighbour (or self)
    byzantine_slot: np.ndarray  # (B, N, M) slot's sender is Byzantine and the receiver regular
    regular: np.ndarray  # (B, N)
    functions: LocalFunctions  # the B instances' local functions, stacked (leading axis B)
    x_star: np.ndarray  # (B, d)
    f_star: np.ndarray  # (B,)
    local_minimisers: np.ndarray  # (B, N, d)
    c_star: np.ndarray  # (B, d) centre of the minimum enclosing ball of the regular x_i*

    @classmethod
    def stack(cls, scenarios: list[Scenario] | tuple[Scenario, ...], pad_in_degree: int | None = None) -> Network:
        """Stack instances of one shape; ``pad_in_degree`` fixes K (at least the largest in-degree)."""
        shapes = {(s.n, s.d, s.F) for s in scenarios}
        if len(shapes) != 1:
            raise ConfigurationError(f"a batch needs instances of one shape (N, d, F), got {sorted(shapes)}")
        n = scenarios[0].n
        k = max(max(int(s.graph.in_degree.max()) for s in scenarios), pad_in_degree or 0)
        nbr = np.tile(np.arange(n)[None, :, None], (len(scenarios), 1, k + 1))
        valid = np.zeros(nbr.shape, dtype=bool)
        valid[..., 0] = True
        for bi, s in enumerate(scenarios):
            for i in range(n):
                senders = s.graph.in_neighbours(i)
                nbr[bi, i, 1 : senders.size + 1] = senders
                valid[bi, i, 1 : senders.size + 1] = True
        byz = np.stack([s.byzantine for s in scenarios])
        regular = ~byz
        sender_byz = np.take_along_axis(byz[:, None, :], nbr.reshape(len(scenarios), 1, -1), axis=2).reshape(nbr.shape)
        return cls(
            scenarios=tuple(scenarios),
            in_neighbours=nbr,
            slot_valid=valid,
            byzantine_slot=valid & sender_byz & regular[..., None],
            regular=regular,
            functions=stack([s.functions for s in scenarios]),
            x_star=np.stack([s.x_star for s in scenarios]),
            f_star=np.array([s.f_star for s in scenarios]),
            local_minimisers=np.stack([s.local_minimisers for s in scenarios]),
            c_star=np.stack([s.c_star for s in scenarios]),
        )

    @property
    def batch(self) -> int:
        return self.in_neighbours.shape[0]

    @property
    def n(self) -> int:
        return self.in_neighbours.shape[1]

    @property
    def d(self) -> int:
        return self.functions.d

    @property
    def max_in_degree(self) -> int:
        return self.in_neighbours.shape[2] - 1

    @property
    def F(self) -> int:
        return self.scenarios[0].F

    @cached_property
    def honest_slot(self) -> np.ndarray:
        """(B, N, M): slots holding a regular node's value (self included)."""
        return self.slot_valid & ~self.byzantine_slot

    @cached_property
    def honest_senders(self) -> tuple[np.ndarray, np.ndarray]:
        """The members of S_i (the node first, then its regular in-neighbours), padded: (B, N, M) senders and
        (B, N) counts."""
        order = np.argsort(~self.honest_slot, axis=-1, kind="stable")  # honest slots first, the own slot 0 leading
        return np.take_along_axis(self.in_neighbours, order, axis=-1), self.honest_slot.sum(-1)

    @cached_property
    def byzantine_slot_index(self) -> np.ndarray:
        """Flat indices over (B, N, K) of the message slots the filters read (Byzantine sender, regular receiver)."""
        return np.flatnonzero(self.byzantine_slot[..., 1:])

    @cached_property
    def slot_offsets(self) -> np.ndarray:
        """(B, N, M) where each slot's value starts: (b N + sender) d in the flat (B, N, d) states, or, for a
        Byzantine slot k + 1, ~(((b N + i) K + k) d) in the flat (B, N, K, d) messages."""
        b, n, d, k = self.batch, self.n, self.d, self.max_in_degree
        rows = np.arange(b)[:, None, None] * n
        from_state = (rows + self.in_neighbours) * d
        from_message = ~(((rows + np.arange(n)[None, :, None]) * k + np.maximum(np.arange(k + 1) - 1, 0)) * d)
        return np.where(self.byzantine_slot, from_message, from_state)

    @cached_property
    def _gather_index(self) -> np.ndarray:
        """(B, N, d, M) flat indices of the received multisets (``slot_offsets`` plus the coordinate)."""
        off = self.slot_offsets[:, :, None, :]
        coord = np.arange(self.d)[None, None, :, None]
        return np.where(off >= 0, off + coord, ~(~off + coord))

    def receive(self, values: np.ndarray, messages: np.ndarray | None = None) -> np.ndarray:
        """Step II: (B, N, d) states and (B, N, K, d) Byzantine messages -> (B, N, d, M) received multisets
        (slot 0 = own value): honest slots read the sender's state, Byzantine slots the message sent to that slot.
        Without messages, Byzantine slots read 0."""
        if messages is None:
            messages = np.zeros((self.batch, self.n, self.max_in_degree, self.d))
        return _gather(np.asarray(values, dtype=float), np.asarray(messages, dtype=float), self._gather_index)

    @property
    def quadratic(self) -> bool:
        """Whether the local functions are quadratics (the fused kernels run on them only)."""
        return isinstance(self.functions, Quadratics)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """grad f_i(x_i) for every node, x of shape (B, N, d)."""
        return self.functions.gradient(x)

    def average_value(self, xbar: np.ndarray) -> np.ndarray:
        """f(xbar_b) for each network, xbar of shape (B, d)."""
        return average_value(self.functions, xbar, self.regular)


@dataclass(frozen=True)
class State:
    """Regular nodes' states at step k (Byzantine rows NaN). ``y`` is None for algorithms without y."""

    x: np.ndarray
    y: np.ndarray | None
    k: int = 0


@dataclass(frozen=True)
class Messages:
    """Byzantine messages per receiver slot, (B, N, K, d) for each channel (see the module docstring)."""

    x: np.ndarray
    y: np.ndarray | None = None


@njit(cache=True)
def _gather(values: np.ndarray, messages: np.ndarray, index: np.ndarray) -> np.ndarray:
    """out.flat[q] = values.flat[index[q]] where index[q] >= 0, else messages.flat[~index[q]]."""
    src_v, src_m = values.ravel(), messages.ravel()
    out = np.empty(index.shape)
    flat = out.reshape(-1)
    for q, at in enumerate(index.ravel()):
        flat[q] = src_v[at] if at >= 0 else src_m[~at]
    return out


def _any_coordinate(mask: np.ndarray) -> np.ndarray:
    """mask.any(axis=-1) for a short last axis (numpy reduces short axes slowly)."""
    out = mask[..., 0].copy()
    for coord in range(1, mask.shape[-1]):
        out |= mask[..., coord]
    return out


@njit(cache=True)
def _within_limit(rows: np.ndarray, index: np.ndarray) -> bool:
    """Whether every coordinate of the rows ``index`` of (S, d) ``rows`` lies in [-MESSAGE_LIMIT, MESSAGE_LIMIT]
    (False for NaN)."""
    for s in index:
        for c in range(rows.shape[1]):
            v = rows[s, c]
            if not (-MESSAGE_LIMIT <= v <= MESSAGE_LIMIT):
                return False
    return True


def real_messages(messages: np.ndarray) -> np.ndarray:
    """Messages as float64 before any rule is applied (so float16's overflow to inf cannot hide a value), or a
    ValueError for arrays that are not real numbers (complex, object, strings)."""
    m = np.asarray(messages)
    if m.dtype.kind not in "biuf":
        raise ValueError(f"messages must be real numbers, got dtype {m.dtype}")
    return m.astype(np.float64, copy=False)


def sanitize(
    messages: np.ndarray, byzantine_slot: np.ndarray, index: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Apply the hostile-message rule to (B, N, K, d) messages (converted to float64 first).

    Returns (messages with non-finite coordinates set to 0 and the rest clipped to +-MESSAGE_LIMIT, mask (B, N, K) of
    the discarded Byzantine slots, number of clipped Byzantine messages per network (B,)). Only Byzantine slots are
    read by the filters; ``index`` (their flat indices over (B, N, K)) lets the common case, every Byzantine message
    finite and within the limit, return after reading those slots alone.
    """
    messages = real_messages(messages)
    no_clip = np.zeros(messages.shape[0], dtype=int)
    if index is None:
        index = np.flatnonzero(byzantine_slot)
    if _within_limit(messages.reshape(-1, messages.shape[-1]), index):  # fast path: nothing to discard or clip
        return messages, np.zeros(byzantine_slot.shape, dtype=bool), no_clip
    finite = np.isfinite(messages)
    bad = _any_coordinate(~finite) & byzantine_slot
    clean = np.where(finite, messages, 0.0)
    n_clipped = no_clip
    if np.abs(clean).max(initial=0.0) > MESSAGE_LIMIT:
        n_clipped = (_any_coordinate(np.abs(clean) > MESSAGE_LIMIT) & byzantine_slot).sum(axis=(1, 2))
        clean = np.clip(clean, -MESSAGE_LIMIT, MESSAGE_LIMIT)
    return clean, bad, n_clipped


class Simulator:
    """An algorithm running on a batch of networks (see the module docstring for shapes and the hostile-input rule)."""

    def __init__(
        self,
        scenarios: Scenario | list[Scenario],
        algorithm: str | Algorithm,
        weights: str = "random",
        alpha: float | None = None,
        pad_in_degree: int | None = None,
        fused: bool = True,
    ) -> None:
        scenarios = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
        self.algorithm = get_algorithm(algorithm)
        for s in scenarios:
            self.algorithm.check(s)
        if weights not in WEIGHTS:
            raise ConfigurationError(f"unknown averaging weights {weights!r}; choose one of {WEIGHTS}")
        self.weights = weights
        self.alpha = float(scenarios[0].alpha if alpha is None else alpha)
        if not self.alpha > 0:
            raise ConfigurationError(f"the step size alpha must be positive, got {self.alpha}")
        self.net = Network.stack(scenarios, pad_in_degree)
        registered = ALGORITHMS.get(self.algorithm.name)
        self.fused = (
            fused
            and self.net.quadratic
            and fusable(self.algorithm.name, self.net.d)
            and registered is not None
            and self.algorithm.filt is registered.filt
        )
        """Whether ``step`` runs the fused kernel (``redgraf_env.fused``; DGD, CWTM, SDFD, SDMMFD and 2-D RVO on
        quadratics) rather than the composition of the standard operations, which it equals bit for bit. An
        ``Algorithm`` with a filter of its own (``dataclasses.replace(ALGORITHMS["sdmmfd"], filt=...)``) always runs
        its filter."""

    @cached_property
    def _sources(self) -> Sources:
        """What each slot reads in the fused step when no message is discarded (``fused.slot_sources``)."""
        return slot_sources(self.net, self.net.slot_valid)

    @property
    def has_y(self) -> bool:
        return self.algorithm.has_y

    def init(self, rng: np.random.Generator) -> State:
        """Step I: x_i[0] ~ U(init_low, init_high)^d and, for SDMMFD/SDFD, y_i[0] = x_i* (so epsilon* = 0)."""
        net, spec = self.net, self.net.scenarios[0].spec
        x = rng.uniform(spec.init_low, spec.init_high, size=(net.batch, net.n, net.d))
        return self.start(x)

    def start(self, x0: np.ndarray, y0: np.ndarray | None = None) -> State:
        """Step I from given states: ``x0`` (B, N, d), or (N, d) for every network; ``y0`` likewise, by default
        x_i* (for SDMMFD/SDFD, so epsilon* = 0). Byzantine rows become NaN; regular rows must be finite."""
        net = self.net
        shape = (net.batch, net.n, net.d)
        reg = net.regular[..., None]

        def place(name: str, values: np.ndarray) -> np.ndarray:
            v = np.asarray(values, dtype=float)
            try:
                v = np.broadcast_to(v, shape)
            except ValueError:
                raise ConfigurationError(f"{name} must have shape {shape} or {shape[1:]}, got {v.shape}") from None
            if not np.isfinite(np.where(reg, v, 0.0)).all():
                raise ConfigurationError(f"{name} holds non-finite states of regular nodes")
            return np.where(reg, v, np.nan)

        x = place("x0", x0)
        if not self.has_y:
            return State(x, None, 0)
        return State(x, place("y0", net.local_minimisers if y0 is None else y0), 0)

    def _weights(self, rng: np.random.Generator | None) -> np.random.Generator | None:
        """The averaging weights for ``filt``: the generator for random weights, None for uniform ones."""
        if self.weights == "uniform":
            return None
        if rng is None:
            raise ConfigurationError("random averaging weights need an rng: pass step(..., rng=generator)")
        return rng

    def _sanitised(self, messages: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The hostile-message rule on one channel's (B, N, K, d) messages: the clean messages, the mask of discarded
        slots (B, N, K) and the rejected / clipped counts per network."""
        net = self.net
        if np.shape(messages) != (net.batch, net.n, net.max_in_degree, net.d):
            raise ConfigurationError(
                f"messages must have shape (B, N, K, d) = {(net.batch, net.n, net.max_in_degree, net.d)}, "
                f"got {np.shape(messages)}"
            )
        clean, bad, n_clipped = sanitize(messages, net.byzantine_slot[..., 1:], net.byzantine_slot_index)
        rejected = bad.sum(axis=(1, 2)) if bad.any() else np.zeros(net.batch, dtype=int)
        return clean, bad, rejected, n_clipped

    def step(
        self, state: State, messages: Messages, rng: np.random.Generator | None = None
    ) -> tuple[State, dict[str, np.ndarray]]:
        """One iteration k -> k+1 (Steps II-IV). Returns the next state and an info dict with ``x_tilde`` (B, N, d)
        and per-network counts ``rejected`` (discarded non-finite messages), ``clipped`` and ``fallback`` (RVO nodes
        whose safe region was empty, so they kept their own value)."""
        net = self.net
        mx, bad, rejected, clipped = self._sanitised(messages.x)
        my = None
        if self.has_y:
            if messages.y is None:
                raise ConfigurationError(f"{self.algorithm.name} has a y channel: Messages.y is required")
            my, bad_y, rej_y, clip_y = self._sanitised(messages.y)
            bad, rejected, clipped = bad | bad_y, rejected + rej_y, clipped + clip_y
        V = net.slot_valid
        if rejected.any():  # a discarded message empties its slot (in both channels)
            V = V.copy()
            V[..., 1:] &= ~bad
        w = self._weights(rng)
        fallback = None
        if self.fused:
            sources = self._sources if V is net.slot_valid else slot_sources(net, V)
            x_next, x_tilde, y_next, fallback = fused_step(
                self.algorithm.name, net, sources, state.x, state.y, mx, my, self.alpha, w
            )
        else:
            reg = net.regular[..., None]
            X = net.receive(np.where(reg, state.x, 0.0), mx)
            Y = net.receive(np.where(reg, state.y, 0.0), my) if self.has_y else None
            x_tilde, y_tilde, fallback = self.algorithm.filt(X, Y, V, net.F, w)
            x_next = np.where(reg, x_tilde - self.alpha * net.gradient(x_tilde), np.nan)
            x_tilde = np.where(reg, x_tilde, np.nan)
            y_next = np.where(reg, y_tilde, np.nan) if self.has_y else None
        n_fallback = np.zeros(net.batch, dtype=int) if fallback is None else (fallback & net.regular).sum(axis=1)
        info = {"x_tilde": x_tilde, "rejected": rejected, "clipped": clipped, "fallback": n_fallback}
        return State(x_next, y_next, state.k + 1), info

    # --- metrics over regular nodes -------------------------------------------------------------------------------

    def contraction_centre(self, state: State) -> np.ndarray:
        """x_c per network (B, d): c* for CWTM/RVO/DGD; for SDMMFD/SDFD the online estimate mean_i y_i[k] of y[inf]."""
        if self.has_y:
            return _regular_mean(state.y, self.net.regular)
        return self.net.c_star

    def metrics(self, state: State, x_c: np.ndarray) -> dict[str, np.ndarray]:
        """Per-network metrics of a state: dist ||xbar - x*||, gap f(xbar) - f*, diameter max_ij ||x_i - x_j||,
        max_dist max_i ||x_i - x*||, max_dist_xc max_i ||x_i - x_c||; on a learning task with a held-out set also
        accuracy, the test accuracy of the model xbar."""
        net = self.net
        xbar = _regular_mean(state.x, net.regular)
        out = {
            "dist": np.linalg.norm(xbar - net.x_star, axis=-1),
            "gap": net.average_value(xbar) - net.f_star,
            "diameter": _diameter(np.asarray(state.x, dtype=float), net.regular),
            "max_dist": regular_max_dist(state.x, net.x_star, net.regular),
            "max_dist_xc": regular_max_dist(state.x, x_c, net.regular),
        }
        if getattr(net.functions, "test_features", None) is not None:
            out["accuracy"] = net.functions.accuracy(xbar)
        return out

    def contraction_factor(self, state: State, x_tilde: np.ndarray, x_c: np.ndarray) -> np.ndarray:
        """Empirical gamma_k = (max_i ||x~_i[k] - x_c|| / max_j ||x_j[k] - x_c||)^2 (Definition 'def: contraction')."""
        num = regular_max_dist(x_tilde, x_c, self.net.regular)
        den = regular_max_dist(state.x, x_c, self.net.regular)
        return np.square(num / np.maximum(den, np.finfo(float).tiny))


def _regular_mean(x: np.ndarray, regular: np.ndarray) -> np.ndarray:
    return np.where(regular[..., None], x, 0.0).sum(1) / regular.sum(1)[:, None]


@njit(cache=True)
def _regular_dists(x: np.ndarray, centre: np.ndarray, regular: np.ndarray) -> np.ndarray:
    """||x_i - centre_b|| for every regular node, 0 on Byzantine rows: x (B, N, d), centre (B, d) -> (B, N)."""
    B, N, d = x.shape
    out = np.zeros((B, N))
    for b in range(B):
        for i in range(N):
            if regular[b, i]:
                s = 0.0
                for c in range(d):
                    t = x[b, i, c] - centre[b, c]
                    s += t * t
                out[b, i] = np.sqrt(s)
    return out


@njit(cache=True)
def _diameter(x: np.ndarray, regular: np.ndarray) -> np.ndarray:
    """max over pairs of regular nodes of ||x_i - x_j|| per network: x (B, N, d) -> (B,)."""
    B, N, d = x.shape
    out = np.full(B, -np.inf)
    for b in range(B):
        for i in range(N):
            if regular[b, i]:
                for j in range(N):
                    if regular[b, j]:
                        s = 0.0
                        for c in range(d):
                            t = x[b, i, c] - x[b, j, c]
                            s += t * t
                        out[b] = max(out[b], np.sqrt(s))
    return out


def regular_max_dist(x: np.ndarray, centre: np.ndarray, regular: np.ndarray) -> np.ndarray:
    """max over regular i of ||x_i - centre|| per network: x (B, N, d), centre (B, d)."""
    return _regular_dists(np.asarray(x, dtype=float), np.asarray(centre, dtype=float), regular).max(axis=1)


@njit(cache=True)
def _honest_spread(
    values: np.ndarray, senders: np.ndarray, count: np.ndarray, regular: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per regular node and coordinate, midpoint and range of ``values`` over the first ``count`` of the node's
    ``senders`` (B, N, M): (B, N, d) each, 0 on Byzantine rows."""
    B, N, _ = senders.shape
    d = values.shape[2]
    mid, spread = np.zeros((B, N, d)), np.zeros((B, N, d))
    for b in range(B):
        for i in range(N):
            if regular[b, i]:
                for c in range(d):
                    low = high = values[b, senders[b, i, 0], c]
                    for j in range(1, count[b, i]):
                        v = values[b, senders[b, i, j], c]
                        low = min(low, v)
                        high = max(high, v)
                    mid[b, i, c], spread[b, i, c] = 0.5 * (low + high), high - low
    return mid, spread


def honest_spread(net: Network, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per receiver i and coordinate, (mid, range) of the values of S_i = regular in-neighbours of i plus i: (B, N, d)
    (0 on Byzantine rows: no filter reads what they receive)."""
    return _honest_spread(values, *net.honest_senders, net.regular)


def random_messages(sim: Simulator, state: State, rng: np.random.Generator, scale: float = 1.2) -> Messages:
    """The paper's attack: "a random vector that resembles the received ones".

    For every Byzantine sender, receiver i, step and channel, independently per coordinate:
    mid_i + scale * (u - 1/2) * range_i with u ~ U(0, 1), mid and range over S_i (see ``honest_spread``). The
    uniforms are drawn for every (B, N, K, d) slot, as they always were (the same stream, the same numbers), but the
    messages are made only in the slots the filters read (``Network.byzantine_slot_index``; the others hold 0).
    """
    net = sim.net
    slots = net.byzantine_slot_index
    receivers = slots // net.max_in_degree  # flat (B, N) index of each slot's receiver

    def channel(values: np.ndarray) -> np.ndarray:
        mid, spread = (a.reshape(-1, net.d) for a in honest_spread(net, values))
        u = rng.random((net.batch, net.n, net.max_in_degree, net.d))
        out = np.zeros(u.shape)  # calloc'd: only the pages the slots touch are written
        out.reshape(-1, net.d)[slots] = mid[receivers] + scale * (u.reshape(-1, net.d)[slots] - 0.5) * spread[receivers]
        return out

    return Messages(channel(state.x), channel(state.y) if sim.has_y else None)
