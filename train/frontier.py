"""``redgraf frontier``: how loose is R*, and where can an attacker actually use it?

A sweep over the conditioning kappa (eigenvalues of Q_i in [1, kappa], the ``isotropic`` family) and the step size as a
fraction of 1/L~, on the ``paper`` graph and Byzantine set of one seed. At each point every attack of the library and
``box_corner`` (``FOUND``), and with ``--learned`` a PPO attacker trained within the budget, runs on every filter; the
stress test's verdict (``evaluation.verdict``) is kept: best achieved / R*, best / C, the attack-free floor, the attack
effect (best - floor) / (C - floor), and which attack won. Writes JSON, a markdown table and a figure.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console

from redgraf_env.evaluation import Evaluation
from redgraf_env.io import atomic_write, to_json
from redgraf_env.train.output import fresh_folder, one_writer, quiet_console
from redgraf_env.train.specs import InstanceRef, StressSpec
from redgraf_env.train.stress import stress_one

FIELDS = (
    "strongest",
    "achieved",
    "R_star",
    "cap",
    "floor",
    "tightness",
    "cap_tightness",
    "attack_effect",
    "over_floor",
    "certified",
    "certified_kind",
    "bracket",
)


@dataclass(frozen=True)
class FrontierResult:
    """``redgraf frontier``'s results: ``payload`` (``frontier.json``) and, per point's folder name and filter, every
    attack's ``evaluations`` (for the figures)."""

    payload: dict
    evaluations: dict[str, dict[str, dict[str, Evaluation]]]


def point_folder(kappa: float, fraction: float) -> str:
    """The folder of one (kappa, alpha fraction) point inside the run folder."""
    return f"kappa{kappa:g}_alpha{fraction:g}"


@one_writer("redgraf frontier")
def frontier(
    kappas: list[float],
    fractions: list[float],
    algorithms: list[str],
    budget: str = "quick",
    seed: int = 44,
    out: Path = Path("runs/frontier"),
    *,
    learned: bool = False,
    robustness_check: str = "strict",
    overwrite: bool = False,
    console: Console | None = None,
    weights: str = "random",
    show: Callable[[str, dict[str, Evaluation]], None] | None = None,
) -> FrontierResult:
    """Run the sweep into ``out`` (a fresh folder, as ``redgraf stress``; ``out/frontier.json``) with ``weights``
    averaging weights; ``show(algorithm, evaluations)`` is called after each filter of each point;
    ``redgraf_env.train.report.frontier.write_report`` renders its table, markdown and figures. Silent without a
    ``console``."""
    import torch

    torch.set_num_threads(1)
    console = console or quiet_console()
    spec = StressSpec(tuple(algorithms), (), budget, seed, (0,) if learned else (), weights)
    fresh_folder(out, overwrite, "frontier run")
    points, evaluations = [], {}
    for kappa in kappas:
        for frac in fractions:
            where = InstanceRef("isotropic", seed, None, {"kappa": kappa, "alpha_fraction": frac}, robustness_check)
            name = point_folder(kappa, frac)
            folder = out / name
            folder.mkdir()
            alpha = where.resolve().alpha
            point = {"kappa": kappa, "alpha_fraction": frac, "alpha": alpha, "filters": {}}
            evaluations[name] = {}
            for alg in algorithms:
                console.rule(f"kappa = {kappa:g}, alpha = {frac:g} / L~ = {alpha:.4g}: {alg}")
                r, evaluations[name][alg] = stress_one(where, alg, spec, folder, console)
                if show is not None:
                    show(alg, evaluations[name][alg])
                point["filters"][alg] = {
                    **{k: r[k] for k in FIELDS},
                    "R_star_bound": r["R_star_bound"],
                    "assumptions_hold": r["assumptions_hold"],
                    "anytime_violation": r["anytime_violation"],
                    "violation": r["violation"],
                    "attacks": {n: e["max_dist_xc"] for n, e in {**r["attacks"], **r["found"]}.items()},
                    **({"learned": r["learned"]["max_dist_xc"]["iqm"]} if learned else {}),
                }
            points.append(point)
    payload = {"budget": budget, "seed": seed, "weights": weights, "learned": learned, "points": points}
    atomic_write(out / "frontier.json", to_json(payload))  # the results first: a figure cannot lose them
    return FrontierResult(payload, evaluations)
