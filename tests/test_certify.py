"""The certified bound (``redgraf_env.certify``): by hand on a tiny instance, never exceeded by any attack of the
library at any step, never below the exact worst case of small networks, and exact where the system is monotone."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from redgraf_env.agents import ATTACKS, FOUND, LESSONS, make_attack
from redgraf_env.certify import certify, guarantee
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.instance import from_arrays
from redgraf_env.scenario import make_scenario
from redgraf_env.train.cli import main

ROOT = Path(__file__).resolve().parents[1]
PLAYED = [a for a in (*ATTACKS, *FOUND, *LESSONS) if a not in ("line_search", "cem")]
"""Every attack of the library but the two searches (each a few seconds per instance: the stress test plays them)."""


def tiny():
    """K_4, node 3 Byzantine, F = 1, d = 1, f_i(x) = (x - x_i*)^2 / 2 with x* = (0, 1, 2), alpha = 1/2."""
    xs = np.array([0.0, 1.0, 2.0, 0.0])
    return from_arrays(
        adjacency=1 - np.eye(4, dtype=int), byzantine=[3], Q=np.ones((4, 1, 1)), b=-xs[:, None], alpha=0.5, F=1
    )


def test_the_bound_by_hand_on_a_tiny_instance():
    """Every node hears every regular one, so the range is [L, H] = [min lo, max hi] for all; the fixed point of
    lo_i = L/2 + x_i*/2, hi_i = H/2 + x_i*/2 is L = 0, H = 2: boxes [0, 1], [0.5, 1.5], [1, 2] and, with x* = 1,
    the bound max |x - 1| = 1 over them."""
    cert = certify(tiny(), "cwtm")
    np.testing.assert_allclose(cert.lo[:3, 0], [0.0, 0.5, 1.0], atol=1e-9)
    np.testing.assert_allclose(cert.hi[:3, 0], [1.0, 1.5, 2.0], atol=1e-9)
    assert cert.bound == pytest.approx(1.0, abs=1e-9) and cert.converged and cert.kind == "every weight draw"
    assert np.isnan(cert.lo[3]).all()  # the Byzantine node has no box


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scenario", "seed", "algorithm", "weights"),
    [
        ("small", 1, "cwtm", "uniform"),
        ("small", 2, "cwtm", "random"),
        ("small", 1, "rvo", "random"),
        ("small", 1, "sdmmfd", "uniform"),
        ("small", 1, "sdfd", "random"),
        ("tight", 44, "cwtm", "uniform"),
        ("tight", 44, "cwtm", "random"),
        ("tight", 44, "rvo", "random"),
        ("tight", 44, "sdmmfd", "uniform"),
        ("paper", 44, "cwtm", "uniform"),
        ("paper", 44, "sdmmfd", "uniform"),
        ("small", 3, "rvo", "uniform"),
    ],
)
def test_no_attack_of_the_library_ever_exceeds_the_bound(scenario, seed, algorithm, weights):
    """At every step of every episode, from starts in the recipe's initial range (the certificate's start box)."""
    sc = make_scenario(scenario, seed=seed)
    steps = 60
    cert = certify(sc, algorithm, steps=steps, weights=weights)
    for name in PLAYED:
        run = evaluate(sc, algorithm, make_attack(name), 2, steps, seed=1, weights=weights).run
        worst = run.metrics["max_dist"].max(axis=1)  # per step, over the episodes
        assert (worst <= cert.per_step[: worst.size]).all(), (name, float((worst - cert.per_step).max()))


OPTIMA = [
    run
    for path in sorted((ROOT / "docs" / "results").glob("worstcase_optimality*.json"))
    for run in json.loads(path.read_text())["result"]["runs"]
]


@pytest.mark.parametrize("run", OPTIMA, ids=lambda r: f"{r['algorithm']}-n{r['n']}-T{r['horizon']}-seed{r['seed']}")
def test_the_bound_is_never_below_the_exact_worst_case(run):
    """Against every exact optimum of the committed optimality results (docs/results/worstcase_optimality*.md), from
    the same x[0] and horizon: certified at step T >= optimum; within 1.2x of it (the issue's aim) where the bound
    has the filter's own rule (CWTM's count, RVO's d = 1 rule; SDFD's distance ball is a bound only)."""
    sc = make_scenario("small", seed=run["seed"], n=run["n"])
    x0 = np.array(run["x0"]).reshape(sc.n, 1)
    cert = certify(sc, run["algorithm"], x0=x0, steps=run["horizon"], weights="uniform").per_step[-1]
    assert run["optimum"] <= cert
    if run["algorithm"] in ("cwtm", "rvo"):
        assert cert <= 1.2 * run["optimum"]


@pytest.mark.parametrize(("algorithm", "attack"), [("cwtm", "mimic"), ("rvo", "line_search")])
def test_where_the_system_is_monotone_an_attack_reaches_the_bound(algorithm, attack):
    """d = 1, uniform weights, K_n (the small scenario): an attack of the library reaches CWTM's count and RVO's
    safe-point rule at the limit: the bracket is 1."""
    sc = make_scenario("small", seed=1)
    bound = certify(sc, algorithm, weights="uniform").bound
    reached = evaluate(sc, algorithm, make_attack(attack), 2, 300, seed=0, weights="uniform").mean("max_dist")
    assert bound >= reached >= 0.999 * bound


def test_filters_without_a_guarantee_are_refused_and_the_command_writes_its_json(tmp_path):
    assert guarantee("krum") is None and guarantee("dgd") is None and guarantee("cwtm") == "range"
    with pytest.raises(ConfigurationError, match="no certified bound"):
        certify(make_scenario("paper", seed=44), "krum")
    out = tmp_path / "cert.json"
    assert (
        main(
            [
                "certify",
                "--scenario",
                "small",
                "--seed",
                "1",
                "--algorithms",
                "cwtm,krum",
                "--weights",
                "uniform",
                "--json",
                str(out),
                "--plot",
                str(tmp_path / "cert.png"),
            ]
        )
        == 0
    )
    payload = json.loads(out.read_text())
    assert payload["certificates"]["krum"]["certified"] is None
    assert payload["certificates"]["cwtm"]["kind"] == "uniform weights"
    assert payload["certificates"]["cwtm"]["certified"] > 0 and (tmp_path / "cert.png").stat().st_size > 0


def test_a_diverging_certificate_stops_early_and_the_stress_check_reads_it_so():
    """SDFD's boxes diverge on ``paper``: the per-step bound stops before the horizon (the states passed the limit),
    and the stress test's per-step check treats the steps after it as unbounded instead of failing on the shapes
    (``redgraf stress --budget quick`` did)."""
    from redgraf_env.train.stress import _above_certificate, _certified

    sc = make_scenario("paper", seed=44)
    steps = 150
    per_step = certify(sc, "sdfd", steps=steps).per_step
    assert len(per_step) < steps + 1 and not np.isfinite(certify(sc, "sdfd").bound)
    ev = evaluate(sc, "sdfd", make_attack("stealth"), 2, steps, 0, record=True)
    certified = _certified(sc, "sdfd", {"stealth": ev}, steps, "random")
    assert certified["certified"] is None
    assert not _above_certificate(ev, certified).any()
