"""``redgraf benchmark``: train SB3 algorithms on the benchmark's tasks over several seeds, score them, and report
with rliable; ``redgraf benchmark --calibrate`` recomputes the frozen reference figures; ``redgraf tasks`` lists the
tasks (``redgraf_env.tasks``, ``redgraf_env.benchmark``)."""

from __future__ import annotations

import datetime
import subprocess
from pathlib import Path

from redgraf_env.agents import ATTACKS
from redgraf_env.train.output import make_console, write_json
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from redgraf_env import benchmark as bm
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import RESIDUAL_BASES, EnvOptions, make_game
from redgraf_env.io import atomic_write, to_json
from redgraf_env.tasks import TASKS, get_task

PACKAGE_REFERENCE = Path(__file__).resolve().parents[1] / "redgraf_env" / "data" / bm.REFERENCE_FILE


def _commit() -> str:
    """The source tree's git commit, "+dirty" when it has uncommitted changes ("unknown" outside a checkout)."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "-uno"], cwd=root, capture_output=True, text=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def calibrate(
    tasks: list[str], out: Path = PACKAGE_REFERENCE, whitebox: bool = True, console: Console | None = None
) -> dict:
    """Recompute the reference figures of ``tasks`` (every attack of the library, and the white-box attack) and write
    them into ``out``, keeping the other tasks' entries of the file; prints the ranking of the residual bases."""
    console = console or make_console()
    attacks = [*ATTACKS, *(["whitebox"] if whitebox else [])]
    data = bm.load_reference(out) if out.exists() else {"tasks": {}}
    entries = dict(data["tasks"])
    with Progress(console=console) as bar:
        overall = bar.add_task("calibrating", total=len(tasks))
        for tid in tasks:
            task = get_task(tid)
            steps = len(attacks) * task.steps * len(task.test_instances) * len(task.eval_seeds)
            row = bar.add_task(tid, total=steps)
            entries[tid] = entry = bm.calibrate_task(task, attacks, progress=lambda n, row=row: bar.advance(row, n))
            bar.remove_task(row)
            bar.advance(overall)
            figures = entry["attacks"]
            base = max(RESIDUAL_BASES, key=figures.get)
            frozen = dict(task.env)["base_attack"]
            note = "" if base == frozen else f" [yellow](the task's base is {frozen}, {figures[frozen]:.4g})[/]"
            console.print(
                f"{tid}: random {entry['random']:.4g}, reference {entry['reference']:.4g} ({entry['reference_attack']}); "
                f"strongest residual base {base} {figures[base]:.4g}{note}"
            )
    payload = {
        "format_version": bm.FORMAT_VERSION,
        "commit": _commit(),
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "protocol": "redgraf_env.benchmark: steady max_i ||x_i - x*|| (mean of the last 10% of steps), mean over "
        "each task's episodes, test instances and evaluation seeds",
        "attacks": attacks,
        "tasks": {t: entries[t] for t in sorted(entries, key=list(TASKS).index) if t in TASKS},
    }
    atomic_write(out, to_json(payload))
    console.print(f"wrote {out}")
    return payload


def tasks_table(console: Console | None = None, json_path: Path | None = None) -> list[dict]:
    """The registered tasks with their sizes and reference figures, as a table (and JSON)."""
    console = console or make_console()
    try:
        data = bm.load_reference()
    except (OSError, ConfigurationError):
        data = {"tasks": {}}
    rows = []
    table = Table(title="redgraf_env tasks: score = steady max_i ||x_i - x*||, normalised (0 = random, 1 = reference)")
    for col in ("id", "filter", "instances", "agents", "obs (agent / joint)", "act / agent", "horizon", "random", "reference", "by"):
        table.add_column(col, justify="right" if col not in ("id", "filter", "by") else "left", no_wrap=True)
    for tid, task in TASKS.items():
        game = make_game(EnvOptions(**task.options()), 1)
        ref = data["tasks"].get(tid)
        row = {
            "id": tid,
            "gym_id": task.gym_id,
            "algorithm": task.algorithm,
            "test_instances": list(task.test_instances),
            "agents": game.n_agents,
            "obs_size": game.obs_size(False),
            "joint_obs_size": game.obs_size(True),
            "action_size": game.action_size,
            "horizon": task.horizon,
            "random": None if ref is None else ref["random"],
            "reference": None if ref is None else ref["reference"],
            "reference_attack": None if ref is None else ref["reference_attack"],
        }
        rows.append(row)
        fmt = lambda v: "-" if v is None else f"{v:.4g}"  # noqa: E731
        instances = "fresh" if dict(task.env).get("fresh_instances") else str(task.instance_seed)
        table.add_row(
            tid,
            task.algorithm,
            instances if len(task.test_instances) == 1 else f"train {instances}, test {len(task.test_instances)}",
            str(game.n_agents),
            f"{game.obs_size(False)} / {game.obs_size(True)}",
            str(game.action_size),
            str(task.horizon),
            fmt(row["random"]),
            fmt(row["reference"]),
            row["reference_attack"] or "-",
        )
    console.print(table)
    write_json(json_path, {"tasks": rows}, console)
    return rows

