"""``redgraf bench``: steps per second of ``Simulator.step``, messages prepared outside the timed loop."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from redgraf_env.scenario import make_scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator, random_messages

REFERENCE_MS = {"sdmmfd": 5.6, "sdfd": 4.7, "cwtm": 2.0, "rvo": 267.0}
"""The reference code's time per iteration of one N = 40 network (REFERENCE 1: numba column; RVO pure Python)."""


def time_step(sim: Simulator, rng: np.random.Generator, repeats: int, min_time: float) -> float:
    """Median over ``repeats`` of the mean time of one ``step`` (each repeat runs at least ``min_time`` seconds)."""
    state = sim.init(rng)
    messages = random_messages(sim, state, rng)
    sim.step(state, messages, rng)  # warm-up
    samples = []
    for _ in range(repeats):
        n, start = 0, time.perf_counter()
        while True:
            sim.step(state, messages, rng)
            n += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        samples.append(elapsed / n)
    return float(np.median(samples))


def bench(
    algorithms: list[str],
    batches: list[int],
    weights: str = "random",
    repeats: int = 7,
    min_time: float = 0.2,
    seed: int = 0,
    json_path: Path | None = None,
    console: Console | None = None,
) -> dict:
    import torch

    torch.set_num_threads(1)
    console = console or Console()
    scenario = make_scenario("paper", seed=44)
    rows = []
    table = Table(title=f"Simulator.step on the paper scenario (N = 40, d = 2), {weights} weights, median of {repeats}")
    for col in ("algorithm", "batch", "ms / step", "env-steps/s", "x reference (numba)"):
        table.add_column(col, justify="right")
    for alg in algorithms:
        for batch in batches:
            sim = Simulator([scenario] * batch, alg, weights=weights)
            seconds = time_step(sim, derive_rng(seed, alg, batch), repeats, min_time)
            rate = batch / seconds
            ratio = rate * REFERENCE_MS[alg] / 1e3 if alg in REFERENCE_MS else None
            rows.append(
                {
                    "algorithm": alg,
                    "batch": batch,
                    "env_steps_per_s": rate,
                    "ms_per_step": seconds * 1e3,
                    "ratio_to_reference": ratio,
                }
            )
            table.add_row(
                alg, str(batch), f"{seconds * 1e3:.3f}", f"{rate:,.0f}", "-" if ratio is None else f"{ratio:.0f}x"
            )
    console.print(table)
    payload = {"weights": weights, "results": rows}
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(payload, indent=2))
        console.print(f"wrote {json_path}")
    return payload
