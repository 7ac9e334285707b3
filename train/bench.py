"""``redgraf bench``: steps per second of ``Simulator.step``, messages prepared outside the timed loop."""

from __future__ import annotations

import time

import numpy as np
from rich.console import Console
from rich.progress import Progress

from redgraf_env.scenario import make_scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator, random_messages
from redgraf_env.train import baseline
from redgraf_env.train.output import provenance, quiet_console

REFERENCE_MS = {"sdmmfd": 5.6, "sdfd": 4.7, "cwtm": 2.0, "rvo": 267.0}
"""The reference code's time per iteration of one N = 40 network (REFERENCE 1: numba column; RVO pure Python)."""


def _seconds(step, repeats: int, min_time: float) -> list[float]:
    """Mean time of one ``step()`` in each of ``repeats`` runs of at least ``min_time`` seconds (after a warm-up)."""
    step()
    samples = []
    for _ in range(repeats):
        n, start = 0, time.perf_counter()
        while True:
            step()
            n += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        samples.append(elapsed / n)
    return samples


def time_step(sim: Simulator, rng: np.random.Generator, repeats: int, min_time: float) -> float:
    """Median over ``repeats`` of the mean time of one ``step`` (each repeat runs at least ``min_time`` seconds)."""
    state = sim.init(rng)
    messages = random_messages(sim, state, rng)
    return float(np.median(_seconds(lambda: sim.step(state, messages, rng), repeats, min_time)))


def _contenders(scenario, alg: str, batch: int, weights: str, rng: np.random.Generator) -> dict:
    """The step of ``alg`` three ways on the same state and messages: the default (fused where there is a fused
    kernel), the composition of the standard operations (``fused=False``), and the plain numpy baseline
    (``train/baseline.py``; CWTM's for RVO, which has none)."""
    sim = Simulator([scenario] * batch, alg, weights=weights)
    ref = Simulator([scenario] * batch, alg, weights=weights, fused=False)
    plain = Simulator([scenario] * batch, alg if alg in baseline.ALGORITHMS else "cwtm", weights=weights)
    state, plain_state = sim.init(rng), plain.init(rng)
    msgs, plain_msgs = random_messages(sim, state, rng), random_messages(plain, plain_state, rng)
    random = rng if weights == "random" else None
    return {
        "default": lambda: sim.step(state, msgs, rng),
        "composition": lambda: ref.step(state, msgs, rng),
        "numpy": lambda: baseline.step(plain, plain_state, plain_msgs.x, plain_msgs.y, random),
    }


def bench(
    algorithms: list[str],
    batches: list[int],
    weights: str = "random",
    repeats: int = 7,
    min_time: float = 0.2,
    seed: int = 0,
    console: Console | None = None,
) -> dict:
    """Env-steps/s of ``Simulator.step`` and, measured alternately in the same run, its ratio to the composition of
    the standard operations and to the plain numpy baseline (``redgraf_env.train.report.bench`` renders it)."""
    import torch

    torch.set_num_threads(1)
    console = console or quiet_console()
    scenario = make_scenario("paper", seed=44)
    rows = []
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("timing", total=len(algorithms) * len(batches))
        for alg in algorithms:
            for batch in batches:
                steps = _contenders(scenario, alg, batch, weights, derive_rng(seed, alg, batch))
                samples = {name: [] for name in steps}
                for _ in range(repeats):  # alternated, so every contender sees the same machine state
                    for name, step in steps.items():
                        samples[name] += _seconds(step, 1, min_time)
                seconds = {name: float(np.median(v)) for name, v in samples.items()}
                rate = batch / seconds["default"]
                rows.append(
                    {
                        "algorithm": alg,
                        "batch": batch,
                        "env_steps_per_s": rate,
                        "ms_per_step": seconds["default"] * 1e3,
                        "composition_env_steps_per_s": batch / seconds["composition"],
                        "numpy_env_steps_per_s": batch / seconds["numpy"],
                        "numpy_baseline": alg if alg in baseline.ALGORITHMS else "cwtm",
                        "ratio_to_numpy": seconds["numpy"] / seconds["default"],
                        "ratio_to_composition": seconds["composition"] / seconds["default"],
                        "ratio_to_reference": rate * REFERENCE_MS[alg] / 1e3 if alg in REFERENCE_MS else None,
                    }
                )
                progress.advance(task)
    return {"weights": weights, "repeats": repeats, "results": rows, "provenance": provenance()}


def _rate(step, n_envs: int, steps: int, repeats: int) -> float:
    """Median env-steps per second of ``steps`` calls of ``step`` (each advancing ``n_envs`` envs), after one
    untimed call (compilation, first allocations)."""
    step()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            step()
        samples.append(n_envs * steps / (time.perf_counter() - start))
    return float(np.median(samples))


def build_times(algorithm: str, n_envs: int, repeats: int) -> dict:
    """Median seconds to build a batch of ``n_envs`` networks and to reset it once (the default warm start: 100
    steps of the paper's random attack) through ``make_vec_env`` and ``gymnasium.make_vec``."""
    import gymnasium

    import redgraf_env

    makers = {
        "make_vec_env": lambda: redgraf_env.make_vec_env(n_envs, algorithm, mode="shared", seed=None),
        "gymnasium.make_vec": lambda: gymnasium.make_vec(
            "redgraf_env/REDGRAF-v1", num_envs=n_envs, vectorization_mode="vector_entry_point", algorithm=algorithm
        ),
    }
    out = {}
    for view, make in makers.items():
        built, reset = [], []
        for r in range(repeats):
            start = time.perf_counter()
            env = make()
            built.append(time.perf_counter() - start)
            start = time.perf_counter()
            env.reset(seed=r) if view == "gymnasium.make_vec" else (env.seed(r), env.reset())
            reset.append(time.perf_counter() - start)
        out[view] = {"build_s": float(np.median(built)), "reset_s": float(np.median(reset))}
    return out


def bench_env(
    algorithm: str = "cwtm",
    n_envs: list[int] | None = None,
    ppo_steps: int = 16_384,
    repeats: int = 3,
    build_envs: list[int] | None = None,
    console: Console | None = None,
) -> dict:
    """Env-only steps/s of the PettingZoo env and the native VecEnv beside the bare simulator's in the same run
    (``vec_over_simulator``: the VecEnv's env-steps/s over ``Simulator.step``'s at the same batch, the environment's
    cost in one number; warm start off, so the figure is the step's), SB3 PPO training steps/s (64 networks,
    MlpPolicy, one torch thread) for the native VecEnv against SuperSuit's conversion of the PettingZoo env, and the
    seconds to build and reset batches of ``build_envs`` networks (``build_times``). Silent without a console
    (``redgraf_env.train.report.bench.env_table`` renders it)."""
    import torch
    from stable_baselines3 import PPO

    import redgraf_env

    torch.set_num_threads(1)
    console = console or quiet_console()
    n_envs = n_envs or [1, 64, 1024]
    rows = []
    with console.status("the PettingZoo env"):
        env = redgraf_env.parallel_env(algorithm, warm_start=0)
        env.reset(seed=0)
        acts = {a: env.action_space(a).sample() for a in env.agents}

        def pz_step() -> None:
            if not env.agents:
                env.reset()
            env.step(acts)

        rows.append({"view": "pettingzoo", "n_envs": 1, "steps_per_s": _rate(pz_step, 1, 200, repeats)})
    ratio = {}
    for n in n_envs:
        with console.status(f"the VecEnv, {n} networks"):
            venv = redgraf_env.make_vec_env(n, algorithm, warm_start=0)
            venv.reset()
            action = np.stack([venv.action_space.sample() for _ in range(n)])
            steps = max(20, 2000 // n)
            vecs, sims = [], []
            for _ in range(max(repeats, 5)):  # alternated, so both see the same machine state
                vecs.append(_rate(lambda v=venv, a=action: v.step(a), n, steps, 1))
                sims.append(n / time_step(venv.game.fixed.sim, derive_rng(0, "bench-env", n), 1, 0.2))
        vec, sim = float(np.median(vecs)), float(np.median(sims))
        ratio[str(n)] = float(np.median(np.array(vecs) / np.array(sims)))
        rows.append({"view": "vec", "n_envs": n, "steps_per_s": vec, "simulator_steps_per_s": sim})

    def ppo_rate(venv) -> float:
        model = PPO("MlpPolicy", venv, n_steps=64, batch_size=512, n_epochs=4, verbose=0)
        model.learn(total_timesteps=2 * venv.num_envs * 64)  # warm-up: torch and the buffers
        start = time.perf_counter()
        model.learn(total_timesteps=ppo_steps, reset_num_timesteps=False)
        return ppo_steps / (time.perf_counter() - start)

    with console.status("PPO on the native VecEnv and on SuperSuit's"):
        native = ppo_rate(redgraf_env.make_vec_env(64, algorithm, mode="shared", warm_start=0))
        try:
            import supersuit as ss

            par = redgraf_env.parallel_env(algorithm, warm_start=0)
            ssv = ss.concat_vec_envs_v1(
                ss.pettingzoo_env_to_vec_env_v1(par), 64, num_cpus=0, base_class="stable_baselines3"
            )
            supersuit = ppo_rate(ssv)
            ssv.close()
        except ImportError:
            supersuit = None
    build = {}
    for n in build_envs if build_envs is not None else [4096]:
        with console.status(f"building and resetting {n} networks"):
            build[str(n)] = build_times(algorithm, n, repeats)
    return {
        "algorithm": algorithm,
        "repeats": repeats,
        "env": rows,
        "vec_over_simulator": ratio,
        "ppo": {"native": native, "supersuit": supersuit},
        "build": build,
        "provenance": provenance(),
    }
