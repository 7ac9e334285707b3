"""Your own filter, attack and scenario: registered by name (duplicates refused), or passed as the object, and seen
by every layer, the command line (``--plugin``) and spawned workers; the examples run."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import redgraf_env
from redgraf_env.agents import make_attack, register_attack
from redgraf_env.agents.registry import PLUGGED
from redgraf_env.algorithms import ALGORITHMS, register_filter
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.scenario import SCENARIOS, ScenarioSpec, make_scenario, register_scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Simulator
from redgraf_env.theory import analyse

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
MEDIAN_CWTM = dataclasses.replace(ALGORITHMS["cwmed"], name="my_median", gamma=None, centre=None)
"""An algorithm object of one's own (the coordinate-wise median under another name), never registered here."""


def run(*args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def test_duplicates_are_refused_naming_the_part():
    with pytest.raises(ConfigurationError, match="filter named 'cwtm' is already registered"):
        register_filter(dataclasses.replace(ALGORITHMS["cwtm"], filt=ALGORITHMS["dgd"].filt))
    with pytest.raises(ConfigurationError, match="scenario named 'paper' is already registered"):
        register_scenario(ScenarioSpec(name="paper", n=12))
    with pytest.raises(ConfigurationError, match="attack named 'stealth' is already registered"):
        register_attack(lambda: None, name="stealth")
    with pytest.raises(ConfigurationError, match="needs a name"):
        register_attack(lambda: None, name="all")
    assert register_filter(ALGORITHMS["cwtm"], exist_ok=True) is ALGORITHMS["cwtm"]  # the same one again is fine


@pytest.fixture
def registries():
    """The registries as they were, restored after the test."""
    saved = [(d, dict(d)) for d in (ALGORITHMS, SCENARIOS, PLUGGED)]
    yield
    for registry, copy in saved:
        registry.clear()
        registry.update(copy)


def test_registered_parts_are_known_by_name(registries):
    spec = register_scenario(ScenarioSpec(name="ring_test", n=12, graph="circulant", graph_r=4, F=1))
    assert make_scenario("ring_test", seed=0).n == 12 and SCENARIOS["ring_test"] is spec
    register_filter(MEDIAN_CWTM)
    venv = redgraf_env.make_vec_env(2, "my_median", scenario="ring_test")
    assert venv.game.fixed.sim.algorithm is MEDIAN_CWTM

    class Nothing:
        name = "nothing_sent"

        def __call__(self, sim, state, rng):
            return make_attack("none")(sim, state, rng)

    register_attack(Nothing)
    from redgraf_env.train.attack import attack_names

    assert "nothing_sent" in attack_names("all") and make_attack("nothing_sent").name == "nothing_sent"


def test_a_filter_object_works_everywhere_a_filter_is_named_and_its_streams_are_its_name():
    sc = make_scenario("paper", seed=44)
    assert Simulator(sc, MEDIAN_CWTM).algorithm is MEDIAN_CWTM
    by_object = evaluate(sc, MEDIAN_CWTM, make_attack("stealth"), 2, 30, seed=3)
    same = evaluate(sc, MEDIAN_CWTM, make_attack("stealth"), 2, 30, seed=3)
    np.testing.assert_array_equal(by_object.per_episode["max_dist"], same.per_episode["max_dist"])
    a, b = derive_rng(3, "init", MEDIAN_CWTM), derive_rng(3, "init", "my_median")
    assert a.integers(1 << 62) == b.integers(1 << 62)  # keyed by the name, never by repr (function addresses)
    theory = analyse(sc, MEDIAN_CWTM)
    assert theory.R_star is None and theory.algorithm == "my_median"  # no R* for a filter the theorem does not cover
    env = redgraf_env.parallel_env(MEDIAN_CWTM)
    assert env.game.fixed.sim.algorithm is MEDIAN_CWTM
    venv = redgraf_env.make_vec_env(
        2, MEDIAN_CWTM, scenario=ScenarioSpec(name="ring_obj", n=12, graph="circulant", graph_r=4, F=1)
    )
    assert venv.game.fixed.sim.net.n == 12


def test_a_residual_view_needs_its_base_attack_as_a_value():
    from redgraf_env.views.sb3_vec_env import AttackVecEnv

    with pytest.raises(ConfigurationError, match="refines a base attack"):
        AttackVecEnv(2, action_mode="residual")
    venv = AttackVecEnv(2, action_mode="residual", base=make_attack("mimic"))
    assert venv.game.base.name == "mimic"


@pytest.mark.parametrize(
    ("plugin", "options", "attack"),
    [
        ("examples/my_attack.py", ["--algorithm", "cwtm"], "kept_edge"),
        ("examples/my_filter.py", ["--algorithm", "midrange"], "stealth"),
        ("examples/my_scenario.py", ["--scenario", "ring24"], "stealth"),
    ],
)
def test_the_command_line_loads_a_plugin(plugin, options, attack, tmp_path):
    """``--plugin`` anywhere on the line; without it the plug-in's part is unknown (exit 2, naming it)."""
    import json

    out = tmp_path / "out.json"
    command = [
        "-m",
        "redgraf_env.train.cli",
        "attack",
        *options,
        "--attack",
        attack,
        "--episodes",
        "2",
        "--steps",
        "20",
    ]
    done = run(*command, "--json", str(out), "--plugin", plugin)
    assert done.returncode == 0, done.stderr
    payload = json.loads(out.read_text())
    assert list(payload["attacks"]) == [attack]
    assert payload["algorithm"] == options[1] or payload["scenario"] == options[1]
    failed = run(*command)
    assert failed.returncode == 2 and "unknown" in failed.stderr.splitlines()[-1], failed.stderr


def test_spawned_workers_see_the_plugins(tmp_path):
    """A plug-in loaded in the parent is loaded again in a spawned worker (``load_plugins`` as its initializer, as
    the benchmark's workers start)."""
    script = tmp_path / "spawn.py"
    script.write_text(
        "import multiprocessing as mp\n"
        "from redgraf_env.plugins import load_plugins\n"
        "def name(_):\n"
        "    from redgraf_env.agents import make_attack\n"
        "    return make_attack('kept_edge').name\n"
        "if __name__ == '__main__':\n"
        f"    load_plugins([{str(EXAMPLES / 'my_attack.py')!r}])\n"
        "    with mp.get_context('spawn').Pool(1, initializer=load_plugins) as pool:\n"
        "        print(pool.map(name, [0])[0])\n"
    )
    done = run(str(script), timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "kept_edge", done.stderr


@pytest.mark.parametrize("example", ["my_attack", "my_scenario", "my_filter"])
def test_the_examples_run(example):
    args = {"my_filter": "main(timesteps=512, episodes=2, steps=30)"}.get(example, "main(episodes=2, steps=30)")
    done = run("-c", f"import sys; sys.path.insert(0, 'examples'); import {example}; print({example}.{args})")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()
