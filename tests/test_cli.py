"""The command line refuses bad numbers and unwritable outputs before computing, and writes strict, atomic JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from redgraf_env.io import atomic_write, check_writable, to_json
from redgraf_env.train.cli import main


@pytest.mark.parametrize(
    "argv",
    [
        ["attack", "--steps", "0"],
        ["attack", "--episodes", "-5"],
        ["reproduce", "--steps", "-5"],
        ["reproduce", "--rounds", "0"],
        ["reproduce", "--alpha", "inf"],
        ["reproduce", "--alpha", ""],
        ["reproduce", "--algorithms", ","],
        ["train", "--timesteps", "-5"],
        ["train", "--n-envs", "2.5"],
        ["graph", "--time-limit", "-1"],
        ["bench", "--batch", "0"],
        ["attack", "--seed", "1.5"],
    ],
)
def test_bad_numbers_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2 and "error: argument" in capsys.readouterr().err


def test_outputs_are_checked_first(tmp_path):
    with pytest.raises(SystemExit, match="is a folder"):
        main(["attack", "--json", str(tmp_path)])
    (tmp_path / "file").write_text("x")
    with pytest.raises(SystemExit, match="is a file"):
        main(["reproduce", "--out", str(tmp_path / "file")])
    with pytest.raises(SystemExit, match="names no attack"):
        main(["attack", "--attack", ","])


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and "redgraf" in capsys.readouterr().out


def test_strict_atomic_json(tmp_path):
    text = to_json({"a": float("nan"), "b": [np.float32(1.5), -np.inf], "c": np.arange(2), "d": tmp_path})
    assert json.loads(text) == {"a": None, "b": [1.5, None], "c": [0, 1], "d": str(tmp_path)}
    path = atomic_write(tmp_path / "sub" / "out.json", text)
    assert path.read_text() == text and [p.name for p in path.parent.iterdir()] == ["out.json"]
    from redgraf_env.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="is a file, not a folder"):
        check_writable(path / "inner.json", "--json")


@pytest.mark.parametrize(
    ("text", "set_", "match"),
    [
        ("a: [1\n", None, "not valid YAML"),
        ("- 1\n", None, "must hold a mapping"),
        (None, "bogus=1", r"unknown configuration keys \['bogus'\]"),
        (None, "hyperparams.bogus=1", r"unknown configuration keys \['hyperparams.bogus'\]"),
        (None, "eval.bogus=1", r"unknown configuration keys \['eval.bogus'\]"),
    ],
)
def test_bad_configurations_are_explained(tmp_path, text, set_, match):
    from redgraf_env.errors import ConfigurationError
    from redgraf_env.train.config import load_config

    config = None
    if text is not None:
        config = tmp_path / "c.yaml"
        config.write_text(text)
    with pytest.raises(ConfigurationError, match=match):
        load_config("ppo", config, [set_] if set_ else [])
    with pytest.raises(ConfigurationError, match="No such file"):
        load_config("ppo", tmp_path / "missing.yaml")


def test_bad_scenario_sizes_are_explained():
    from redgraf_env.errors import ConfigurationError
    from redgraf_env.scenario import make_scenario

    with pytest.raises(ConfigurationError, match="d >= 1"):
        make_scenario("paper", seed=1, d=0)
    with pytest.raises(ConfigurationError, match="init_low < init_high"):
        make_scenario("paper", seed=1, init_low=5.0, init_high=1.0)


def test_bench_env_times_views_ppo_and_building(tmp_path):
    """``redgraf bench --env`` at a tiny size: every view, PPO and the build of a batch are timed (positive rates and
    seconds) and the speed page renders them."""
    from redgraf_env.train.report.bench import env_markdown

    out = tmp_path / "env.json"
    args = ["bench", "--env", "--batch", "4", "--ppo-steps", "512", "--repeats", "1", "--build-envs", "8"]
    assert main([*args, "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    assert [r["view"] for r in payload["env"]] == ["pettingzoo", "vec"] and payload["ppo"]["native"] > 0
    assert all(t["build_s"] > 0 and t["reset_s"] > 0 for t in payload["build"]["8"].values())
    page = env_markdown(payload)
    assert page.count("\n| 8 |") == len(payload["build"]["8"]) and "PPO native" in page
