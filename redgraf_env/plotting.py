"""Figures: convergence curves like the paper's Figure 3 (mean +- 1 std bands, reference lines), game frames and
network renders."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.collections
import matplotlib.pyplot as plt
import numpy as np

PANELS = (
    ("dist", r"$\|\bar{x}[k] - x^*\|$"),
    ("gap", r"$f(\bar{x}[k]) - f^*$"),
    ("diameter", r"$\max_{i,j} \|x_i[k] - x_j[k]\|$"),
)


def convergence_figure(
    curves: dict[str, dict[str, np.ndarray]],
    title: str,
    path: Path,
    reference: dict[str, float] | None = None,
    hlines: dict[str, dict[str, float]] | None = None,
    overlay: dict[str, dict[str, np.ndarray]] | None = None,
    overlay_name: str = "other",
) -> Path:
    """Three panels (distance, optimality gap, diameter), one curve per label over (T+1, rounds) arrays.

    ``reference`` draws a dotted ``min_local`` line per panel; ``hlines[label][panel]`` adds dashed lines (e.g. R*);
    ``overlay[label]`` draws another run's mean of the same label dashed in the same colour, named ``overlay_name``.
    """
    fig, axes = plt.subplots(1, len(PANELS), figsize=(15, 4.2))
    for ax, (key, ylabel) in zip(axes, PANELS, strict=True):
        for idx, (label, metrics) in enumerate(curves.items()):
            values = metrics[key]
            mean, std = values.mean(axis=1), values.std(axis=1)
            low = np.maximum(mean - std, values.min(axis=1))  # keeps the band visible on a log axis
            steps = np.arange(len(mean))
            colour = f"C{idx}"
            ax.plot(steps, mean, color=colour, label=label)
            ax.fill_between(steps, low, mean + std, color=colour, alpha=0.2)
            if label in (overlay or {}):
                other = overlay[label][key].mean(axis=1)
                ax.plot(np.arange(len(other)), other, color=colour, ls="--", lw=1.2, label=f"{label} ({overlay_name})")
            for name, value in (hlines or {}).get(label, {}).items():
                if name.startswith(key + ":"):
                    ax.axhline(value, color=colour, ls="--", lw=1, label=f"{label} {name.split(':', 1)[1]}")
        if reference and key in reference:
            ax.axhline(reference[key], color="k", ls=":", label="min_local")
        ax.set_yscale("log")
        ax.set_xlabel("step k")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def save_figure(fig, path: Path, dpi: int = 110, bbox_inches: str | None = None) -> Path:
    """Write ``fig`` as a PNG atomically (``redgraf_env.io.atomic_write``) and close it."""
    import io

    import matplotlib.pyplot as plt

    from redgraf_env.io import atomic_write

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches=bbox_inches)
    plt.close(fig)
    return atomic_write(path, buf.getvalue())


def render_game(game, state, b: int = 0) -> np.ndarray:
    """An RGB frame of network ``b`` of a game state (``redgraf_env.game``): regular states, the messages in flight,
    x*, x_c and the R* ball (first two coordinates for d > 2)."""
    sim = state.inst.sim
    net, s = sim.net, state.sim
    fig, ax = plt.subplots(figsize=(5, 5), dpi=80)
    reg = net.regular[b]
    ax.scatter(*s.x[b, reg, :2].T, s=14, c="C0", label="regular x_i")
    if sim.has_y:
        ax.scatter(*s.y[b, reg, :2].T, s=8, c="C2", marker="x", label="regular y_i")
    centre = sim.contraction_centre(s)[b]
    ax.scatter(*net.x_star[b, :2], c="k", marker="*", s=120, label="x*")
    ax.scatter(*centre[:2], c="C3", marker="+", s=120, label="x_c")
    r_c = np.linalg.norm(net.local_minimisers[b, reg] - centre, axis=-1).max()
    R = state.inst.radius_factor[b] * r_c
    if np.isfinite(R):
        ax.add_patch(plt.Circle(centre[:2], R, fill=False, ls="--", color="C3", label="R* ball"))
    if state.sent is not None:
        pts = state.sent[net.byzantine_slot_index // (net.n * net.max_in_degree) == b]
        ax.scatter(*pts[:, :2].T, s=10, c="C1", alpha=0.6, label="Byzantine messages")
    span = np.abs(s.x[b, reg, :2] - net.x_star[b, :2]).max() * 1.5 + 1e-9
    ax.set_xlim(net.x_star[b, 0] - span, net.x_star[b, 0] + span)
    ax.set_ylim(net.x_star[b, 1] - span, net.x_star[b, 1] + span)
    ax.set_title(f"{game.options.algorithm}, step {int(state.t[b])}")
    ax.legend(fontsize=7, loc="upper right")
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return frame


def show_frame(frame: np.ndarray) -> None:
    """Show a frame in a matplotlib window (``render_mode="human"``); a no-op without a display."""
    if matplotlib.get_backend().lower() == "agg":
        return
    plt.figure("redgraf", clear=True)
    plt.imshow(frame)
    plt.axis("off")
    plt.pause(0.001)


def network_figure(scenario, title: str = ""):
    """The communication graph on a circle, Byzantine nodes in red, regular nodes shaded by in-degree."""
    g = scenario.graph
    angle = 2 * np.pi * np.arange(g.n) / g.n
    pos = np.c_[np.cos(angle), np.sin(angle)]
    fig, ax = plt.subplots(figsize=(6, 6))
    dst, src = np.nonzero(g.adjacency)
    byz_edge = scenario.byzantine[src]
    for mask, colour, alpha in ((~byz_edge, "0.6", 0.15), (byz_edge, "C3", 0.5)):
        segments = np.stack([pos[src[mask]], pos[dst[mask]]], axis=1)
        ax.add_collection(matplotlib.collections.LineCollection(segments, colors=colour, alpha=alpha, lw=0.6))
    reg = scenario.regular
    dots = ax.scatter(*pos[reg].T, c=g.in_degree[reg], cmap="viridis", s=60, zorder=3, label="regular")
    ax.scatter(*pos[~reg].T, c="C3", s=90, marker="s", zorder=3, label="Byzantine")
    for i in range(g.n):
        ax.annotate(str(i), pos[i] * 1.08, ha="center", va="center", fontsize=7)
    fig.colorbar(dots, ax=ax, shrink=0.7, label="in-degree")
    ax.set_aspect("equal")
    ax.axis("off")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def certificate_figure(scenario, certificates: dict, title: str = ""):
    """One panel per filter: the box that holds each regular node's state (``redgraf_env.certify``; 1-D: an interval
    per node, else the first two coordinates), the regular minimisers x_i* and x*, and the certified radius."""
    reg = np.flatnonzero(scenario.regular)
    fig, axes = plt.subplots(1, len(certificates), figsize=(4.2 * len(certificates), 3.8), squeeze=False)
    x_star, xs = scenario.x_star, scenario.local_minimisers
    for ax, (name, cert) in zip(axes[0], certificates.items(), strict=True):
        lo, hi = cert.lo[reg], cert.hi[reg]
        if not np.isfinite(cert.bound):  # a diverging iteration: nothing to draw but the minimisers
            lo = hi = np.full_like(lo, np.nan)
        if scenario.d == 1:
            ax.hlines(np.arange(reg.size), lo[:, 0], hi[:, 0], color="tab:blue", lw=3, label="box of x_i")
            ax.plot(xs[reg, 0], np.arange(reg.size), "k|", ms=10, label="x_i*")
            ax.axvline(x_star[0], color="tab:red", lw=1, label="x*")
            for side in (-1, 1):
                ax.axvline(x_star[0] + side * cert.bound, color="tab:red", ls="--", lw=1)
            ax.set_ylabel("regular node")
            ax.set_xlabel("x")
        else:
            for a, b in zip(lo, hi, strict=True):
                ax.add_patch(plt.Rectangle((a[0], a[1]), b[0] - a[0], b[1] - a[1], fill=False, ec="tab:blue", lw=0.8))
            ax.plot(xs[reg, 0], xs[reg, 1], "k.", ms=4, label="x_i*")
            ax.plot(*x_star[:2], "r*", ms=10, label="x*")
            if np.isfinite(cert.bound):
                ax.add_patch(plt.Circle(x_star[:2], cert.bound, fill=False, ec="tab:red", ls="--", label="certified"))
            ax.set_aspect("equal")
            ax.autoscale_view()
        bound = "diverges" if not np.isfinite(cert.bound) else f"{cert.bound:.3g}"
        ax.set_title(f"{name}: certified {bound} ({cert.kind})", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
