"""A training run's model and environment, and their persistence: the model folders (``final``, ``best``,
``cloned``), the checkpoints (model, VecNormalize statistics, replay buffer, RNG states, the game's states) written
and published atomically with their checksums, and the restore that makes a resumed run continue the interrupted one
(the module docstring of ``redgraf_env.train.train``)."""

from __future__ import annotations

import json
import random
import re
import shutil
from pathlib import Path

import numpy as np
from rich.console import Console

from redgraf_env.agents.envs import make_vec_env
from redgraf_env.agents.policy import (
    REPLAY,
    load_model,
    load_normalizer,
    load_replay,
    make_model,
    replay_arrays,
    save_normalizer,
)
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import EnvOptions, GameState
from redgraf_env.io import (
    atomic_write,
    bad_file,
    inside,
    load_npz,
    npz_bytes,
    publish_folder,
    staging,
    to_json,
    write_checksums,
)
from redgraf_env.simulator import State
from redgraf_env.train.clone import set_constant, unwrapped


def build_env(config: dict):
    from dataclasses import asdict

    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    options = asdict(EnvOptions.from_config(config))
    venv = make_vec_env(config["n_envs"], mode=config["mode"], seed=config["seed"], **options)
    norm = config.get("normalize") or {}
    return VecNormalize(VecMonitor(venv), **norm) if norm else VecMonitor(venv)


def build_model(config: dict, env, tb: Path):
    """A new model of the run (``make_model``) with its actor initialised as ``hyperparams.actor_init`` says."""
    model = make_model(config, env, str(tb))
    if (config.get("hyperparams") or {}).get("actor_init", "sb3") == "zero":
        set_constant(model, np.zeros(env.action_space.shape))
    return model


def _rng_files(model, env) -> tuple[str, bytes]:
    """The RNG states as (JSON, npz bytes): numpy's legacy MT19937 and torch's as arrays, Python's and the game's
    PCG64 as JSON (integers as strings: PCG64's are 128-bit)."""
    import torch

    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    game = unwrapped(env).rng.bit_generator.state
    meta = {
        "numpy": {"kind": kind, "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(gauss)},
        "python": {"version": version, "gauss_next": gauss_next},
        "game": {**game, "state": {k: str(v) for k, v in game["state"].items()}},
        "num_timesteps": int(model.num_timesteps),
    }
    arrays = {"numpy_keys": keys, "python_internal": np.array(internal, dtype=np.uint64)}
    arrays["torch"] = torch.get_rng_state().numpy()
    return to_json(meta), npz_bytes(**arrays)


def _resume_arrays(model, env, drawn: bool) -> dict[str, np.ndarray]:
    """What a run in the middle of training holds besides weights and RNGs (after an update): the game's states,
    SB3's last observation and episode starts, and, when ``drawn`` (taken at a rollout's start, after SB3 drew that
    rollout's gSDE noise), the exploration matrices that the resumed run's first rollout must put back."""
    game = unwrapped(env)._state
    arrays = {
        "x": game.sim.x,
        "k": np.asarray(game.sim.k),
        "t": game.t,
        "last": game.last,
        "last_obs": np.asarray(model._last_obs),
        "last_episode_starts": np.asarray(model._last_episode_starts),
    }
    if game.sim.y is not None:
        arrays["y"] = game.sim.y
    if getattr(model, "_last_original_obs", None) is not None:
        arrays["last_original_obs"] = np.asarray(model._last_original_obs)
    arrays["drawn"] = np.asarray(drawn)
    dist = getattr(model.policy, "action_dist", None)
    if drawn and getattr(dist, "exploration_mat", None) is not None:
        arrays["exploration_mat"] = dist.exploration_mat.detach().numpy()
        arrays["exploration_matrices"] = dist.exploration_matrices.detach().numpy()
    return arrays


def _restore_run(folder: Path, model, env) -> dict[str, np.ndarray]:
    """Put the game's states and SB3's last observation back (``_resume_arrays``); returns the arrays the first
    rollout must restore after SB3 has drawn its noise (``RunCallback``)."""
    arrays = load_npz(folder / "resume.npz")
    base = unwrapped(env)
    if base.game.fixed is None:  # fresh instances: the batch's instances are not saved, so SB3 starts new episodes
        return {"drawn": np.asarray(False)}
    sim = State(arrays["x"], arrays.get("y"), int(arrays["k"]))
    base._state = GameState(base.game.fixed, sim, arrays["t"], arrays["last"])
    model._last_obs = arrays["last_obs"]
    model._last_episode_starts = arrays["last_episode_starts"]
    if "last_original_obs" in arrays:
        model._last_original_obs = arrays["last_original_obs"]
    return arrays


def _restore_rng(folder: Path, env) -> int:
    """Set the RNG states saved by ``_rng_files``; returns the step count."""
    import torch

    meta = json.loads((folder / "rng.json").read_text())
    arrays = load_npz(folder / "rng.npz")
    n = meta["numpy"]
    np.random.set_state((n["kind"], arrays["numpy_keys"], n["pos"], n["has_gauss"], n["cached_gaussian"]))
    p = meta["python"]
    random.setstate((p["version"], tuple(int(v) for v in arrays["python_internal"]), p["gauss_next"]))
    torch.set_rng_state(torch.from_numpy(arrays["torch"]))
    game = meta["game"]
    base = unwrapped(env)
    base.rng = np.random.Generator(getattr(np.random, game["bit_generator"])())
    base.rng.bit_generator.state = {**game, "state": {k: int(v) for k, v in game["state"].items()}}
    return int(meta["num_timesteps"])


BUNDLES = ("final", "best", "cloned")
"""The model folders of a run besides its checkpoints, each replaced whole (``redgraf_env.io.publish_folder``)."""


def save_bundle(
    folder: Path,
    model,
    env,
    replay_buffer: bool = False,
    rng_states: bool = False,
    drawn: bool = False,
    files: dict[str, str] | None = None,
    best: Path | None = None,
) -> None:
    """Write model (+ VecNormalize statistics, + replay buffer, + RNG states and the run's resume state, + ``files``
    {name: text}, + a copy of the folder ``best`` when it exists) and their checksums into a fresh folder, then
    publish it in place of ``folder`` (a crash leaves the old folder or the new one: ``redgraf_env.io.settle_folder``)."""
    tmp = staging(folder)
    if best is not None and best.is_dir():
        shutil.copytree(best, tmp / "best")
    model.save(tmp / "model.zip")
    if hasattr(env, "obs_rms"):
        save_normalizer(env, tmp)
    if replay_buffer:
        atomic_write(tmp / REPLAY, npz_bytes(**replay_arrays(model)))
    if rng_states:
        meta, arrays = _rng_files(model, env)
        atomic_write(tmp / "rng.json", meta)
        atomic_write(tmp / "rng.npz", arrays)
        atomic_write(tmp / "resume.npz", npz_bytes(**_resume_arrays(model, env, drawn)))
    for name, text in (files or {}).items():
        atomic_write(tmp / name, text)
    write_checksums(tmp)
    publish_folder(tmp, folder)


CHECKPOINT = re.compile(r"step-\d{10}")
"""The name of a checkpoint folder under ``checkpoints/`` (``latest`` must name one: no path leaves the run)."""


def save_checkpoint(root: Path, model, env, off_policy: bool, drawn: bool = False) -> Path:
    """A checkpoint of the run at its step count, holding a copy of ``best/`` as it is now (a resumed run puts it
    back, so what a killed run's dead timeline kept never outlives it)."""
    ckpts = root / "checkpoints"
    ckpts.mkdir(parents=True, exist_ok=True)
    name = f"step-{model.num_timesteps:010d}"
    save_bundle(ckpts / name, model, env, replay_buffer=off_policy, rng_states=True, drawn=drawn, best=root / "best")
    atomic_write(ckpts / "latest", name)
    for old in sorted(p for p in ckpts.glob("step-*") if CHECKPOINT.fullmatch(p.name))[:-2]:
        shutil.rmtree(old, ignore_errors=True)  # the newest two stay: the fallback of a damaged latest one
    return ckpts / name


def _pointer(ckpts: Path) -> str | None:
    """The checkpoint ``latest`` names, if it names one in the ``CHECKPOINT`` form."""
    try:
        name = inside(ckpts, "latest").read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return name if CHECKPOINT.fullmatch(name) else None


def _damage(folder: Path) -> str | None:
    """What is wrong with a checkpoint folder (a symbolic link, a file that differs from its checksums, a damaged
    copy of ``best/``), or None."""
    best = folder / "best"
    if folder.is_symlink() or best.is_symlink():
        return "a symbolic link: only the run's own files are read"
    if not folder.is_dir():
        return "not a folder"
    bad = bad_file(folder)
    if bad is None and best.exists():
        inner = bad_file(best)
        bad = None if inner is None else f"best/{inner}"
    return bad


def good_checkpoint(root: Path, console: Console | None = None) -> Path:
    """The newest intact checkpoint: the one ``latest`` names when its files match their checksums, else the newest
    other that does (each bad one named on ``console``). Symbolic links are refused (no path leaves the run).
    ConfigurationError when there is none."""
    ckpts = inside(root, "checkpoints")
    latest = _pointer(ckpts)
    others = sorted((p.name for p in ckpts.glob("step-*") if CHECKPOINT.fullmatch(p.name)), reverse=True)
    candidates = ([latest] if latest else []) + [n for n in others if n != latest]
    if not candidates:
        raise ConfigurationError(f"--resume: no checkpoint in {ckpts} yet; start without --resume")
    for name in candidates:
        bad = _damage(ckpts / name)
        if bad is None:
            return ckpts / name
        if console is not None:
            console.print(f"[yellow]checkpoint {ckpts / name} is damaged ({bad}); trying the previous one[/]")
    raise ConfigurationError(f"--resume: every checkpoint in {ckpts} is damaged; start again with --overwrite")


def _rewind(root: Path, folder: Path, step: int) -> None:
    """Make the run folder what it was at the checkpoint ``folder`` (step ``step``): ``best/`` as the checkpoint kept
    it (or none), and ``evaluations.jsonl`` without the rows written after it (a killed run's dead timeline)."""
    if (folder / "best").is_dir():
        tmp = staging(root / "best")
        shutil.rmtree(tmp)
        shutil.copytree(folder / "best", tmp)
        publish_folder(tmp, root / "best")
    else:
        shutil.rmtree(root / "best", ignore_errors=True)
    log = root / "evaluations.jsonl"
    if log.exists():
        kept = []
        for line in log.read_text().splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a row the kill cut short
            if isinstance(row, dict) and isinstance(row.get("timesteps"), int) and row["timesteps"] <= step:
                kept.append(line + "\n")
        atomic_write(log, "".join(kept))


def load_checkpoint(root: Path, config: dict, tb: Path, console: Console | None = None):
    """Model and env restored from the newest intact checkpoint (``good_checkpoint``), with buffers, RNG states, the
    game's states and SB3's last observation, and the run folder rewound to it (``_rewind``): (model, env, step,
    what the first rollout restores)."""
    folder = good_checkpoint(root, console)
    env = build_env(config)
    if hasattr(env, "obs_rms"):
        env = load_normalizer(folder, env.venv)
    model = load_model(config, folder / "model.zip", env=env, tensorboard_log=str(tb))
    if (folder / REPLAY).exists():
        load_replay(model, folder / REPLAY)
    start = _restore_rng(folder, env)
    _rewind(root, folder, start)
    pending = _restore_run(folder, model, env)
    if not bool(pending.pop("drawn")):
        return model, env, start, None  # taken at the end of a run: the next rollout draws its noise as usual
    pending["torch_rng"] = load_npz(folder / "rng.npz")["torch"]
    return model, env, start, pending
