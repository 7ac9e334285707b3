"""What each main command costs: CPU seconds (user + system, the command and its children) and wall seconds, each
command run once in a scratch folder. Writes ``docs/results/costs.json`` (with its provenance) for the README's
expected-cost table, which ``scripts/render_results.py`` renders.

Run: ``.venv/bin/python scripts/costs.py [--only NAME ...]`` (about 25 CPU-minutes for all of them).
"""

from __future__ import annotations

import argparse
import os
import resource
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
    "benchmark": [REDGRAF, "benchmark", "--quick"],
    "tests (not slow)": [sys.executable, "-m", "pytest", "-q", "-m", "not slow", str(ROOT / "tests")],
}
"""Each measured command, as the README gives it (its defaults: ``redgraf train`` trains PPO for 100,000 steps)."""


def measure(argv: list[str]) -> dict:
    """Run ``argv`` in a fresh scratch folder; its CPU (children's user + system) and wall seconds."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        done = subprocess.run(
            argv, cwd=scratch, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"}
        )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"cpu_s": round(cpu, 1), "wall_s": round(wall, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="measure these commands again, keep the others")
    parser.add_argument("--json", type=Path, default=ROOT / "docs" / "results" / "costs.json")
    args = parser.parse_args()
    names = args.only or list(COMMANDS)
    unknown = sorted(set(names) - set(COMMANDS))
    if unknown:
        raise SystemExit(f"unknown commands {unknown}; choose from {list(COMMANDS)}")
    old = read_json(args.json, "costs")["result"]["commands"] if args.only and args.json.exists() else {}
    rows = dict(old)
    for name in names:
        print(f"{name}: {' '.join(Path(a).name if i == 0 else a for i, a in enumerate(COMMANDS[name]))}", flush=True)
        rows[name] = {
            "command": " ".join(["redgraf", *COMMANDS[name][1:]])
            if COMMANDS[name][0] == REDGRAF
            else "python -m pytest -m 'not slow'",
            **measure(COMMANDS[name]),
        }
        print(f"  {rows[name]['cpu_s']} CPU s, {rows[name]['wall_s']} wall s", flush=True)
    payload = {
        "provenance": {
            **provenance(),
            "command": "python scripts/costs.py" + (" --only " + " ".join(names) if args.only else ""),
            "date": time.strftime("%Y-%m-%d", time.gmtime()),
            "cores": os.cpu_count(),
        },
        "result": {"commands": {n: rows[n] for n in COMMANDS if n in rows}},
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.json, to_json(payload))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
