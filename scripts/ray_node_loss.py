"""A benchmark sweep on a two-node Ray cluster that loses its worker node mid-run.

    .venv-ray/bin/python scripts/ray_node_loss.py --out runs/ray_node_loss [--timesteps 30000] [--json F]

Ray's ``cluster_utils.Cluster`` starts a head and a worker node (one CPU each, separate raylets and object stores)
on this machine; two PPO runs of ``CWTM-paper-v1`` go through ``redgraf_env.train.ray_engine.sweep`` with the
benchmark's own run function, one per node. When the run on the worker node has taken its first checkpoint, the node is removed without warning (its raylet and workers killed); Tune retries that trial on the head, and the run
function resumes it from the run folder's checkpoint. Prints where each attempt ran, the lost run's resume step and
both scores; exit status 1 if the node was not lost mid-run or a run did not finish.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from pathlib import Path

import ray
from ray.cluster_utils import Cluster

from redgraf_env.train.benchmark import run_job
from redgraf_env.train.output import atomic_write, to_json
from redgraf_env.train.ray_engine import sweep

TASK = "CWTM-paper-v1"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("runs/ray_node_loss"))
    parser.add_argument("--timesteps", type=int, default=30_000)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    out = args.out.resolve()
    if out.exists():
        raise SystemExit(f"{out} exists: choose a fresh --out")
    attempts = out / "attempts"
    attempts.mkdir(parents=True)

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    worker = cluster.add_node(num_cpus=1)
    ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    worker_id = worker.node_id

    def run(job: dict) -> dict:
        """The benchmark's run function, recording which node each attempt ran on."""
        node = ray.get_runtime_context().get_node_id()
        tag = f"seed-{job['seed']}-{time.time():.3f}"
        (attempts / tag).write_text(json.dumps({"seed": job["seed"], "node": node, "worker_node": node == worker_id}))
        return run_job(job)

    jobs = [
        {
            "task": TASK,
            "algo": "ppo",
            "seed": s,
            "timesteps": args.timesteps,
            "folder": str(out / f"seed-{s}"),
            "tuned": False,
        }
        for s in (0, 1)
    ]
    lost: dict = {}

    def kill_worker_node() -> None:
        """Remove the worker node once the run on it has taken its first checkpoint (and trained on past it)."""
        while not lost:
            for path in attempts.iterdir():
                info = json.loads(path.read_text())
                folder = out / f"seed-{info['seed']}"
                if info["worker_node"] and (folder / "checkpoints" / "latest").exists():
                    time.sleep(2.0)
                    cluster.remove_node(worker, allow_graceful=False)
                    steps = json.loads((folder / "status.json").read_text())["timesteps"]
                    lost.update(seed=info["seed"], status_steps=steps, time=time.time())
                    return
            time.sleep(0.5)

    killer = threading.Thread(target=kill_worker_node, daemon=True)
    killer.start()
    started = time.time()
    sweep(jobs, run, out, cluster.address, concurrent=2)
    ray.shutdown()
    cluster.shutdown()

    runs = []
    for s in (0, 1):
        folder = out / f"seed-{s}"
        score = json.loads((folder / "score.json").read_text())
        summary = json.loads((folder / "summary.json").read_text())
        tries = sorted(
            json.loads(p.read_text())["worker_node"] for p in attempts.iterdir() if p.name.startswith(f"seed-{s}-")
        )
        runs.append(
            {
                "seed": s,
                "attempts_on_worker_node": tries.count(True),
                "attempts_on_head": tries.count(False),
                "resumed_from": summary.get("resumed_from"),
                "raw": score["raw"],
                "normalized": score["normalized"],
            }
        )
    payload = {
        "task": TASK,
        "timesteps": args.timesteps,
        "lost": lost,
        "seconds": round(time.time() - started, 1),
        "runs": runs,
    }
    print(json.dumps(payload, indent=2))
    if args.json:
        atomic_write(args.json, to_json(payload))
    lost_run = next((r for r in runs if r["seed"] == lost.get("seed")), None)
    ok = lost_run is not None and (lost_run["resumed_from"] or 0) > 0
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
