"""The white-box attack's cost per step: the torch step (forward; forward + backward; exact and the soft surrogate)
against ``Simulator.step`` on the paper instance, CPU, one thread, medians of 9.

    .venv/bin/python scripts/bench_torch.py
"""

from __future__ import annotations

import time

import numpy as np
import torch

from redgraf_env.allocator import tune_allocator
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Simulator, random_messages
from redgraf_env.torch_dynamics import TorchDynamics


def median_seconds(f, n: int = 9) -> float:
    f()
    times = []
    for _ in range(n):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def bench(algorithm: str, batch: int) -> None:
    sim = Simulator([make_scenario("paper", seed=44)] * batch, algorithm)
    rng = np.random.default_rng(0)
    state = sim.init(rng)
    msgs = random_messages(sim, state, rng)
    numpy_s = median_seconds(lambda: sim.step(state, msgs, rng))
    x = torch.as_tensor(np.nan_to_num(state.x))
    y = None if state.y is None else torch.as_tensor(np.nan_to_num(state.y))
    mx = torch.as_tensor(msgs.x).requires_grad_(True)
    my = None if msgs.y is None else torch.as_tensor(msgs.y)
    gen = torch.Generator().manual_seed(0)
    for soft in (0.0, 0.05):
        dyn = TorchDynamics(sim.net, algorithm, sim.alpha, soft=soft)
        forward = median_seconds(lambda dyn=dyn: dyn.step(x, y, mx, my, gen))
        both = median_seconds(lambda dyn=dyn: dyn.step(x, y, mx, my, gen)[0].sum().backward())
        print(
            f"{algorithm} B={batch} soft={soft}: Simulator.step {numpy_s * 1e3:.2f} ms, torch forward "
            f"{forward * 1e3:.2f} ms ({forward / numpy_s:.1f}x), forward + backward {both * 1e3:.2f} ms "
            f"({both / numpy_s:.1f}x)"
        )


if __name__ == "__main__":
    torch.set_num_threads(1)
    tune_allocator()
    for algorithm in ("cwtm", "sdmmfd"):
        for batch in (64, 1024):
            bench(algorithm, batch)
