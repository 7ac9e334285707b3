"""The simulator's step in torch, differentiable in the Byzantine messages, for white-box attacks.

The operations mirror ``redgraf_env.filters`` (the same names, the same W-MSR semantics: own value kept, at most F
values removed per side, ties with a cut kept, slots outside V counted as copies of the own value), composed as in
``redgraf_env.algorithms`` for DGD, CWTM, SDFD and SDMMFD, with the simulator's hostile-message rule (a message with a
non-finite coordinate empties its slot, the rest is clipped to +-MESSAGE_LIMIT). The filters' masks are piecewise
constant in the messages and carry no gradient; the averages and the gradient step are linear, so the step is
differentiable almost everywhere, but a message crossing a cut moves the state by a jump no gradient sees: a search
takes ``soft`` > 0, a logistic relaxation of every cut (a surrogate whose results the exact simulator re-scores). RVO has no torch safe point: ``TorchDynamics(..., surrogate="cwtm")`` runs CWTM's
dynamics in its place for a search, whose result the exact simulator re-scores. Shapes as in ``redgraf_env.simulator``:
states (B, N, d), messages (B, N, K, d), received multisets (B, N, d, M).

Averaging weights: ``None`` (uniform), a ``torch.Generator`` (u ~ U(0, 1) per slot, like the simulator's random
weights, but another stream), or a list of tensors in the simulator's draw order (per step: the x average, then the y
average), which makes the step equal to ``Simulator.step`` given the same draws.
"""

from __future__ import annotations

import torch

from redgraf_env.errors import ConfigurationError
from redgraf_env.simulator import MESSAGE_LIMIT, Network

SUPPORTED = ("dgd", "cwtm", "sdfd", "sdmmfd")


def _trim(values: torch.Tensor, V: torch.Tensor, f: int, lower: bool, soft: float = 0.0) -> torch.Tensor:
    """keep[..., l, j] iff V[..., j] and min(q_m, own) <= values[..., l, j] <= max(q_M, own), q_m, q_M the (F+1)-th
    smallest and largest of the row (slots outside V as copies of the own value); values (..., D, M), V (..., M).

    ``soft`` > 0: a surrogate for a search, a float mask differentiable in the values: each comparison a logistic of
    the margin to the midpoint between the cut and the next order statistic beyond it, over ``soft`` times the row's
    range, the own value kept with weight 1; as ``soft`` -> 0 it tends to the exact mask (without ties). 0: the exact
    mask, carrying no gradient."""
    own = values[..., :1]
    v = torch.where(V[..., None, :], values, own)
    M = values.shape[-1]
    k = min(f, M - 1) + 1
    ordered = torch.sort(v, dim=-1).values
    hi = torch.maximum(ordered[..., M - k : M - k + 1], own)
    lo = torch.minimum(ordered[..., k - 1 : k], own)
    if soft > 0 and k >= 2:
        width = soft * (ordered[..., -1:] - ordered[..., :1]).clamp_min(1e-12)
        hi_s = torch.maximum(0.5 * (ordered[..., M - k : M - k + 1] + ordered[..., M - k + 1 : M - k + 2]), own)
        keep = torch.sigmoid((hi_s - values) / width)
        if lower:
            lo_s = torch.minimum(0.5 * (ordered[..., k - 1 : k] + ordered[..., k - 2 : k - 1]), own)
            keep = keep * torch.sigmoid((values - lo_s) / width)
        keep = torch.cat([torch.ones_like(keep[..., :1]), keep[..., 1:]], dim=-1)  # the own value, always kept
        return V[..., None, :] * keep
    keep = V[..., None, :] & (values <= hi.detach())
    return keep & (values >= lo.detach()) if lower else keep


def dist_filt(V: torch.Tensor, X: torch.Tensor, y: torch.Tensor, f: int, soft: float = 0.0) -> torch.Tensor:
    """Keep j in V iff ||x_j - y_i|| <= max(q_M, ||x_i - y_i||), q_M the (F+1)-th largest distance over V."""
    dist = torch.sqrt(((X - y[..., None]) ** 2).sum(-2, keepdim=True) + (1e-300 if soft > 0 else 0.0))
    return _trim(dist, V, f, False, soft)[..., 0, :]


def cw_mm_filt(V: torch.Tensor, X: torch.Tensor, f: int, soft: float = 0.0) -> torch.Tensor:
    """Per coordinate, drop the F highest and F lowest values: (..., d, M)."""
    return _trim(X, V, f, True, soft)


def full_mm_filt(V: torch.Tensor, X: torch.Tensor, f: int, soft: float = 0.0) -> torch.Tensor:
    """Drop every state extreme in any coordinate: (..., M)."""
    keep = cw_mm_filt(V, X, f, soft)
    return keep.prod(dim=-2) if soft > 0 else keep.all(dim=-2)


def _average(keep: torch.Tensor, X: torch.Tensor, w: torch.Tensor | None) -> torch.Tensor:
    u = keep.to(X.dtype) if w is None else keep * w
    return (u * X).sum(-1) / u.sum(-1)


def full_average(V: torch.Tensor, X: torch.Tensor, w: torch.Tensor | None = None) -> torch.Tensor:
    """sum_j w_j x_j / sum_j w_j over V; ``w`` (..., 1, M) or None."""
    return _average(V[..., None, :], X, w)


def cw_average(Vcw: torch.Tensor, X: torch.Tensor, w: torch.Tensor | None = None) -> torch.Tensor:
    """Per coordinate l, the weighted mean over V^(l); ``w`` (..., d, M) or None."""
    return _average(Vcw, X, w)


class TorchDynamics:
    """The step of ``algorithm`` on the networks of ``net`` (a ``Network``), in float64 tensors."""

    def __init__(
        self, net: Network, algorithm: str, alpha: float, surrogate: str | None = None, soft: float = 0.0
    ) -> None:
        name = surrogate or algorithm
        if name not in SUPPORTED:
            raise ConfigurationError(
                f"no torch dynamics for {name!r} (have {SUPPORTED}); RVO's search takes surrogate='cwtm'"
            )
        self.name, self.alpha, self.F, self.soft = name, float(alpha), net.F, soft
        self.has_y = name in ("sdfd", "sdmmfd")
        t = lambda a: torch.as_tensor(a)  # noqa: E731
        self.nbr, self.byz_slot, self.valid = t(net.in_neighbours), t(net.byzantine_slot), t(net.slot_valid)
        self.regular, self.functions = t(net.regular), {k: t(v) for k, v in net.functions.arrays().items()}
        self.shape = (net.batch, net.n, net.max_in_degree, net.d)

    def gradient(self, x: torch.Tensor) -> torch.Tensor:
        """grad f_i(x_i), x (B, N, d): quadratics Q_i x_i + b_i, or the logistic losses' (``functions.Logistic``)."""
        fn = self.functions
        if "Q" in fn:
            return torch.einsum("bnij,bnj->bni", fn["Q"], x) + fn["b"]
        margins = fn["labels"] * torch.einsum("bnmd,bnd->bnm", fn["features"], x)
        coef = -fn["weights"] * fn["labels"] * torch.sigmoid(-margins)
        return torch.einsum("bnm,bnmd->bnd", coef, fn["features"]) + fn["reg"] * x

    def receive(self, values: torch.Tensor, messages: torch.Tensor) -> torch.Tensor:
        """(B, N, d) states and (B, N, K, d) clean messages -> (B, N, d, M) received multisets."""
        B = values.shape[0]
        values = torch.where(self.regular[..., None], values, 0.0)
        honest = values[torch.arange(B)[:, None, None], self.nbr]  # (B, N, M, d)
        sent = torch.cat([torch.zeros_like(messages[:, :, :1]), messages], dim=2)
        return torch.where(self.byz_slot[..., None], sent, honest).transpose(-1, -2)

    def _clean(self, messages: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The hostile-message rule: (clean messages, mask (B, N, K) of discarded Byzantine slots)."""
        finite = torch.isfinite(messages)
        bad = (~finite).any(-1) & self.byz_slot[..., 1:]
        return torch.where(finite, messages, 0.0).clamp(-MESSAGE_LIMIT, MESSAGE_LIMIT), bad

    def _weights(self, w, shape: tuple[int, ...], dtype) -> torch.Tensor | None:
        if w is None:
            return None
        if isinstance(w, torch.Generator):
            return 1.0 - torch.rand(shape, generator=w, dtype=dtype)
        return torch.as_tensor(w.pop(0), dtype=dtype).reshape(shape)

    def step(self, x: torch.Tensor, y: torch.Tensor | None, msg_x: torch.Tensor, msg_y: torch.Tensor | None, w=None):
        """(x, y) at k+1 from the states and messages at k (Byzantine rows of the result: 0)."""
        if tuple(msg_x.shape) != self.shape:
            raise ConfigurationError(f"messages must have shape {self.shape}, got {tuple(msg_x.shape)}")
        w = list(w) if isinstance(w, list | tuple) else w
        clean_x, bad = self._clean(msg_x)
        X = self.receive(x, clean_x)
        if self.has_y:
            clean_y, bad_y = self._clean(msg_y)
            Y, bad = self.receive(y, clean_y), bad | bad_y
        V = self.valid.clone()
        V[..., 1:] &= ~bad
        B, N, d, M = X.shape
        f, s = self.F, self.soft
        if self.name == "dgd":
            x_t = full_average(V, X, self._weights(w, (B, N, 1, M), X.dtype))
        elif self.name == "cwtm":
            x_t = cw_average(cw_mm_filt(V, X, f, s), X, self._weights(w, (B, N, d, M), X.dtype))
        else:
            keep = dist_filt(V, X, Y[..., 0], f, s)
            if self.name == "sdmmfd":
                keep = full_mm_filt(keep > 0.5 if s > 0 else keep, X, f, s) * (keep if s > 0 else 1)
            x_t = full_average(keep, X, self._weights(w, (B, N, 1, M), X.dtype))
            y_t = cw_average(cw_mm_filt(V, Y, f, s), Y, self._weights(w, (B, N, d, M), Y.dtype))
        reg = self.regular[..., None]
        x_next = torch.where(reg, x_t - self.alpha * self.gradient(x_t), 0.0)
        return x_next, (torch.where(reg, y_t, 0.0) if self.has_y else None)
