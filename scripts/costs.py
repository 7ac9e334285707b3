"""What each main command costs: CPU seconds (user + system, the command and its children) and wall seconds, each
command run once in a scratch folder. Writes ``docs/results/costs.json`` (with its provenance) for the README's
expected-cost table, and the JSON results of the commands that the results pages show (``RESULTS``: reproduce, the
quick stress test, the quick benchmark, the tasks, the simulator's speed) as ``docs/results/<name>.json`` with the same provenance;
``scripts/render_results.py`` renders them.

Run: ``.venv/bin/python scripts/costs.py [--only NAME ...]`` (about 25 CPU-minutes for all of them
but ``benchmark-ppo``, ``benchmark-offpolicy`` and ``benchmark-small``, which take about 45, 80 and 100 more).
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from redgraf_env.io import atomic_write, read_json, to_json
from redgraf_env.train.output import provenance

ROOT = Path(__file__).resolve().parents[1]
REDGRAF = str(Path(sys.executable).with_name("redgraf"))
COMMANDS = {
    "help": [REDGRAF, "--help"],
    "reproduce": [REDGRAF, "reproduce"],
    "graph": [REDGRAF, "graph", "--scenario", "paper", "--seed", "44"],
    "attack": [REDGRAF, "attack", "--algorithm", "cwtm", "--attack", "all"],
    "compare": [REDGRAF, "compare", "--scenario", "two_cliques"],
    "certify": [REDGRAF, "certify", "--scenario", "tight"],
    "worstcase": [REDGRAF, "worstcase", "--algorithm", "cwtm", "--scenario", "small", "--seed", "1"],
    "train": [REDGRAF, "train", "--algorithm", "cwtm", "--no-progress"],
    "stress": [REDGRAF, "stress", "--budget", "quick"],
    "stress-seeds": [REDGRAF, "stress", "--budget", "quick", "--seeds", "0,1,2,3,4"],
    "frontier": [REDGRAF, "frontier", "--kappa", "1.2,2,5,20,143", "--alpha-fraction", "0.1,1"],
    "frontier-steps": [REDGRAF, "frontier", "--alpha-fraction", "0.03,0.3"],
    "benchmark": [REDGRAF, "benchmark", "--quick"],
    "benchmark-ppo": [
        REDGRAF,
        "benchmark",
        "--algos",
        "ppo",
        "--tasks",
        "*-paper-v2,*-tight-v2,*-fresh-v2",
        "--concurrent",
        "2",
    ],
    "benchmark-small": [REDGRAF, "benchmark", "--algos", "ppo,sac,td3", "--tasks", "*-small-v2", "--concurrent", "2"],
    "benchmark-small-tuned": [REDGRAF, "benchmark", "--algos", "ppo", "--tasks", "*-small-v2", "--tuned"],
    "benchmark-offpolicy": [
        REDGRAF,
        "benchmark",
        "--algos",
        "sac,td3",
        "--tasks",
        "*-paper-v2",
        "--seeds",
        "0-2",
        "--concurrent",
        "2",
    ],
    "tasks": [REDGRAF, "tasks"],
    "bench": [REDGRAF, "bench", "--algorithms", "cwtm,sdfd,sdmmfd,dgd,rvo"],
    "bench-env": [REDGRAF, "bench", "--env"],
    "tests (not slow)": [sys.executable, "-m", "pytest", "-q", "-m", "not slow", str(ROOT / "tests")],
}
"""Each measured command, as the README gives it (its defaults: ``redgraf train`` trains PPO for 100,000 steps)."""
RESULTS = {
    "reproduce": "reproduce",
    "stress": "stress_quick",
    "stress-seeds": "stress_quick_seeds",
    "frontier": "frontier",
    "frontier-steps": "frontier_steps",
    "benchmark": "benchmark_quick",
    "benchmark-ppo": "benchmark_ppo",
    "benchmark-offpolicy": "benchmark_offpolicy",
    "benchmark-small": "benchmark_small",
    "benchmark-small-tuned": "benchmark_small_tuned",
    "tasks": "tasks",
    "bench": "speed",
    "bench-env": "speed_env",
}
"""The commands whose ``--json`` result is kept, and the result file's name in ``docs/results``."""


def measure(argv: list[str], keep: bool) -> tuple[dict, dict | None]:
    """Run ``argv`` in a fresh scratch folder (with ``keep``, given ``--json`` into it): its CPU (children's user +
    system) and wall seconds, and the JSON it wrote (None without ``keep``)."""
    with tempfile.TemporaryDirectory() as scratch:
        result = Path(scratch) / "result.json"
        full = [*argv, "--json", str(result)] if keep else argv
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        done = subprocess.run(full, cwd=scratch, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode != 0:
            raise SystemExit(f"{' '.join(full)} failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
        payload = read_json(result, "result") if keep else None
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"cpu_s": round(cpu, 1), "wall_s": round(wall, 1)}, payload


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="measure these commands again, keep the others")
    parser.add_argument("--json", type=Path, default=ROOT / "docs" / "results" / "costs.json")
    args = parser.parse_args()
    names = args.only or list(COMMANDS)
    unknown = sorted(set(names) - set(COMMANDS))
    if unknown:
        raise SystemExit(f"unknown commands {unknown}; choose from {list(COMMANDS)}")
    rows = read_json(args.json, "costs")["result"]["commands"] if args.only and args.json.exists() else {}
    where = {**provenance(), "date": time.strftime("%Y-%m-%d", time.gmtime()), "cores": os.cpu_count()}
    this = "python scripts/costs.py" + (
        " --only " + " ".join(f"'{n}'" if " " in n else n for n in names) if args.only else ""
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    for name in names:
        argv = COMMANDS[name]
        command = shlex.join(["redgraf", *argv[1:]]) if argv[0] == REDGRAF else "python -m pytest -m 'not slow'"
        print(f"{name}: {command}", flush=True)
        cost, result = measure(argv, name in RESULTS)
        rows[name] = {"command": command, **cost}
        print(f"  {cost['cpu_s']} CPU s, {cost['wall_s']} wall s", flush=True)
        if name in RESULTS:
            path = args.json.parent / f"{RESULTS[name]}.json"
            atomic_write(path, to_json({"provenance": {**where, "command": command}, "result": result}))
            print(f"  wrote {path}", flush=True)
        costs = {"commands": {n: rows[n] for n in COMMANDS if n in rows}}  # after each command: a failure keeps them
        atomic_write(args.json, to_json({"provenance": {**where, "command": this}, "result": costs}))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
