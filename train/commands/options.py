"""What the commands' options share: argparse types that explain a bad value, and the options every command that
runs an instance has."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from redgraf_env.errors import ConfigurationError

ALGORITHM_HELP = "the filter: dgd, cwtm, sdfd, sdmmfd, rvo, an aggregator (redgraf graph lists them) or a plug-in's"


def count(low: int):
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {value}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def floats(text: str) -> list[float]:
    values = [positive(t) for t in text.split(",") if t.strip()]
    if not values:
        raise argparse.ArgumentTypeError("give at least one value")
    return values


def scenario_names(text: str) -> list[str]:
    from redgraf_env.scenario import SCENARIOS

    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [n for n in names if n not in SCENARIOS]
    if not names or unknown or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"give distinct named scenarios from {sorted(SCENARIOS)}, got {text!r}")
    return names


def task_names(text: str) -> list[str]:
    """Task ids, names or globs (``redgraf_env.tasks.select``), checked here."""
    from redgraf_env.tasks import select

    names = [t.strip() for t in text.split(",") if t.strip()]
    try:
        return select(names or ["?"])
    except ConfigurationError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def algos(text: str) -> list[str]:
    from redgraf_env.agents.policy import ALGOS

    names = [t.strip().lower() for t in text.split(",") if t.strip()]
    if not names or set(names) - set(ALGOS) or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"give distinct SB3 algorithms from {list(ALGOS)}, got {text!r}")
    return names


def filter_name(text: str) -> str:
    """An argparse type: a registered filter's name (imported when given, so that ``--help`` stays light)."""
    names = filter_names(text)
    if len(names) != 1:
        raise argparse.ArgumentTypeError(f"give one algorithm, got {text!r}")
    return names[0]


def filter_names(text: str) -> list[str]:
    from redgraf_env.algorithms import ALGORITHMS

    names = [t.strip().lower() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError("give at least one algorithm")
    unknown = [n for n in names if n not in ALGORITHMS]
    if unknown:
        raise argparse.ArgumentTypeError(f"unknown algorithm(s) {unknown}; choose from {sorted(ALGORITHMS)}")
    return names


def seeds(text: str) -> list[int]:
    """Distinct seeds >= 0: "0,1,2", "0-4" or a mix ("0-2,7")."""
    values = []
    for part in (t.strip() for t in text.split(",") if t.strip()):
        lo, sep, hi = part.partition("-")
        values += list(range(count(0)(lo), count(0)(hi) + 1)) if sep else [count(0)(part)]
    if not values or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"give distinct seeds >= 0, got {text!r}")
    return values


def ints(text: str) -> list[int]:
    values = [count(1)(t) for t in text.split(",") if t.strip()]
    if not values:
        raise argparse.ArgumentTypeError("give at least one value")
    return values


def add_allow_weak_graph(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--allow-weak-graph",
        action="store_const",
        const="warn",
        default="strict",
        dest="robustness_check",
        help="run even when the graph is certified less robust than the theory assumes (a warning, not an error)",
    )


def add_overrides(parser: argparse.ArgumentParser, help: str) -> None:
    """``--set KEY=VALUE`` (repeatable): overrides of a training configuration (``TrainConfig.with_overrides``)."""
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=help)


def scenario_option(text: str) -> tuple[str, object]:
    """KEY=VALUE, the value an int, a float or a string."""
    key, sep, value = text.partition("=")
    if not (sep and key):
        raise argparse.ArgumentTypeError(f"give KEY=VALUE (e.g. heterogeneity=1), got {text!r}")
    for cast in (int, float):
        try:
            return key, cast(value)
        except ValueError:
            pass
    return key, value


def add_scenario(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper", help="a named scenario")
    add_scenario_options(parser)


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario-option",
        type=scenario_option,
        action="append",
        default=[],
        dest="scenario_options",
        metavar="KEY=VALUE",
        help="a scenario option (redgraf_env.scenario.ScenarioSpec), e.g. heterogeneity=1 or d=3; repeatable",
    )


def add_instance(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--instance",
        type=Path,
        default=None,
        metavar="FILE.npz",
        help="an instance file (graph, Byzantine set, functions, alpha, F, optional x0/y0; see redgraf_env.instance) "
        "in place of --scenario and the instance seed",
    )
